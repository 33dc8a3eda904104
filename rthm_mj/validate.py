"""Validation shared by every rthm_mj configuration object: range checks and TOML reading with errors that name
the field (or file) and the allowed range."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from rthm_mj.errors import ConfigError


def range_text(lo=None, hi=None, lo_open: bool = False, hi_open: bool = False) -> str:
    """The interval as text, e.g. ``(0, 100]``."""
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def in_range(v: float, lo=None, hi=None, lo_open: bool = False, hi_open: bool = False) -> bool:
    """True if ``v`` is finite and inside the interval."""
    if not math.isfinite(v):
        return False
    if lo is not None and (v <= lo if lo_open else v < lo):
        return False
    if hi is not None and (v >= hi if hi_open else v > hi):
        return False
    return True


def check_range(name: str, value, lo=None, hi=None, lo_open: bool = False, hi_open: bool = False) -> float:
    """``value`` as a float if it is a finite number in the interval, else ConfigError naming ``name``."""
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not in_range(v, lo, hi, lo_open, hi_open):
        raise ConfigError(f"{name} must be in {range_text(lo, hi, lo_open, hi_open)}, got {value!r}")
    return v


def read_toml(path: str | Path, what: str = "config") -> dict:
    """Parse a TOML file; ConfigError if it is missing or not valid TOML."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} file not found: {path}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
