"""The two phases of a virtual test's set-up, as the exit-code convention (``rthm_mj.exitcodes``) reads them.

Before computing, ``check_compensator`` refuses bad compensator parameters (bad input, exit 2): it builds the
compensator with every parameter of the configuration but no identification record, and a compensator that
asks for its record has passed every check of its parameters (``_RecordAsked``). Once the identification has
run on the rig, computing has started: a compensator that cannot be built from that record (e.g. a fitted
loading model that is unstable) is a runtime failure (exit 4), and ``setup_failed`` returns the result that
keeps what was computed (the identification records, written as ``identification.npz`` with ``--out``) and the
reason, in place of a test that never started.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from rthm_mj.atomic import atomic_path
from rthm_mj.compensation import make_compensator as build_compensator
from rthm_mj.compensation.registry import NEEDS_BROADBAND
from rthm_mj.config import TestConfig
from rthm_mj.errors import ConfigError
from rthm_mj.result import CHANNELS, HybridTestResult, RunRecord


class _RecordAsked(Exception):
    """A compensator under ``check_compensator`` asked for its identification record: its parameters passed."""


class _NoRecord:
    """Stands for the broadband identification record during ``check_compensator``: any use of it (unpacking,
    indexing, conversion to an array) raises ``_RecordAsked``, which no compensator catches (it derives from
    neither TypeError nor ValueError)."""

    def _asked(self, *_args, **_kwargs):
        raise _RecordAsked

    __iter__ = __len__ = __getitem__ = __array__ = __float__ = _asked


def compensator_params(cfg: TestConfig) -> dict:
    """The compensator's keyword parameters of a configuration (its table, and the actuator's force limit)."""
    params = dict(cfg.compensator_params)
    params.setdefault("force_limit", cfg.force_limit_N)
    return params


def check_compensator(cfg: TestConfig) -> None:
    """ConfigError naming the compensator if its parameters are refused, before anything is computed (no rig,
    no identification). The delay given is 0 (the identified one is not known yet; no compensator refuses 0)."""
    params = compensator_params(cfg)
    if cfg.compensator in NEEDS_BROADBAND:
        params["broadband"] = _NoRecord()
    try:
        with warnings.catch_warnings():  # the real build warns (e.g. a poly's noise gain), not this check
            warnings.simplefilter("ignore")
            build_compensator(cfg.compensator, dt=cfg.dt_exchange_s, tau=0.0, identification=None, **params)
    except _RecordAsked:
        return
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"[compensator] {cfg.compensator}: {exc}") from None


class SetupFailedResult(HybridTestResult):
    """A test that failed after the identification and before its first exchange: empty test and reference
    records, the failure as the status, and the identification records written beside them."""

    def _write_extra(self, out: Path) -> list[str]:
        ident = self.parts.get("identification")
        if ident is None:
            return []
        arrays = {
            "sine_command_N": ident.sine_command,
            "sine_measured_N": ident.sine_measured,
            "command_N": ident.command,
            "measured_N": ident.measured,
            "dt_s": ident.dt_s,
            "offset_N": ident.offset_N,
        }
        if ident.prbs_command is not None:
            arrays.update(prbs_command_N=ident.prbs_command, prbs_measured_N=ident.prbs_measured)
        with atomic_path(out / "identification.npz") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        return ["identification.npz"]


def setup_failed(cfg: TestConfig, ident, exc: BaseException, wall_s: float) -> SetupFailedResult:
    """The result of a test whose set-up failed after the identification (``exc`` says why): status ``failed
    ...`` (exit 4), no exchange recorded, the identification kept."""
    status = (
        f"failed after the identification, before the test started: building the {cfg.compensator} compensator "
        f"from the identification record: {type(exc).__name__}: {exc}"
    )
    empty = {k: np.empty(0) for k in CHANNELS}
    test = RunRecord(dict(empty), {"run": "test", "load_case": cfg.name, "compensator": cfg.compensator}, status)
    reference = RunRecord(dict(empty), {"run": "reference"}, "not run")
    metrics = {"samples": 0, "error": status}
    return SetupFailedResult(
        config=cfg.as_dict(),
        test=test,
        reference=reference,
        metrics=metrics,
        identification=ident.summary(),
        wall_s=wall_s,
        parts={"identification": ident},
    )
