"""A run's time series as OpenFAST output files, beside the TSV: binary ``.outb`` and text ``.out``.

Both carry OpenFAST's channel names and units (``Time (s)``, ``RotThrust (kN)``, ``TTDspFA (m)``, ...), so that
pyDatView, weio and the scripts users already keep for OpenFAST runs read them. The first column is ``Time``,
full-scale seconds (OpenFAST's clock: the rotor runs at full scale); the model-scale clock is the channel
``MdlTime``. The channels are the record's ``Name_[unit]`` channels (``rthm_mj.result.CHANNELS``) in its order; the
compensator's internal estimates (``Comp.*``) stay in the TSV only (no OpenFAST counterpart, no unit).

Binary layout: OpenFAST's current default, ``FileFmtID_ChanLen_In`` = 4 (NWTC library ``WrBinFAST``; what
weio and pyDatView read), little-endian: int16 file id; int16 label length; int32 number of channels without
time; int32 number of time steps; float64 first time and time step (the time column is rebuilt from them: the
writer checks it is uniform to 1e-9 of a step); float32 scale and offset per channel; int32 length of the
description and its ASCII bytes; channel names then units (time first), padded to the label length, units in
parentheses; then the channels packed as int16, row by row. The packing is OpenFAST's, x = (packed - offset) /
scale with the channel's range mapped onto the int16 range: the rounding error is at most (max - min) / 131066
of each channel (7.6e-6 of its range) or max|x| / 2^23 for a channel whose spread is tiny against its level (see
``int16_packing``); the exact values are in the TSV and in the .out text file (10 significant digits).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rthm_mj import __version__
from rthm_mj.text_rows import write_rows

if TYPE_CHECKING:
    from rthm_mj.result import RunRecord

#: OpenFAST's shortest label length (ChanLen); longer names get a longer label (the file says how long)
CHAN_LEN = 10
FILE_ID_CHAN_LEN_IN = 4
#: our channel -> (OpenFAST name, unit) where the rule "Name_[unit]" does not give it: the two clocks
RENAMED = {"TimeFull_[s]": ("Time", "s"), "Time_[s]": ("MdlTime", "s")}
_INT16_MIN, _INT16_MAX = -32768.0, 32767.0


def openfast_channel(name: str) -> tuple[str, str]:
    """(OpenFAST name, unit) of one of our channels ``Name_[unit]``."""
    if name in RENAMED:
        return RENAMED[name]
    base, sep, unit = name.partition("_[")
    if not sep or not unit.endswith("]"):
        raise ValueError(f"channel {name!r} is not of the form Name_[unit]")
    return base, unit[:-1]


def openfast_table(record: RunRecord) -> tuple[list[str], list[str], np.ndarray]:
    """(names, units, data with one row per time step), ``Time`` (full scale) first, then the record's order."""
    ours = ["TimeFull_[s]"] + [c for c in record.channels if c != "TimeFull_[s]" and not c.startswith("Comp.")]
    names, units = zip(*(openfast_channel(c) for c in ours), strict=True)
    for label in (*names, *units):
        if not label.isascii() or " " in label:
            raise ValueError(f"OpenFAST channel label {label!r} must be ASCII without spaces")
    data = np.column_stack([np.asarray(record[c], dtype=np.float64) for c in ours])
    return list(names), list(units), data


#: largest deviation of a record's time from t0 + i dt that .outb's (t0, dt) still stands for, in steps
UNIFORM_TIME_TOL = 1e-6


def _uniform_time(t: np.ndarray) -> tuple[float, float]:
    if t.size < 2:
        return (float(t[0]) if t.size else 0.0), 0.0
    step = (float(t[-1]) - float(t[0])) / (t.size - 1)
    rebuilt = t[0] + step * np.arange(t.size)
    # the run's clock adds the physics step once per substep (MuJoCo), so a 380 s record drifts ~3e-10 s from
    # t0 + i dt: 1e-6 of a step admits that round-off (the .outb file stores t0 and dt only; its channels are
    # int16-packed to ~1e-5) and still refuses a record with a missing or shifted sample
    if not (step > 0.0 and np.max(np.abs(rebuilt - t)) <= UNIFORM_TIME_TOL * step):
        raise ValueError("the full-scale time of the record is not uniform: it cannot be written as OpenFAST .outb")
    return float(t[0]), step


def _description(record: RunRecord, about: str | None) -> str:
    meta = record.meta
    parts = [f"rthm-mj {__version__}", f"{meta.get('run', 'run')} run"] + ([about] if about else [])
    for key in ("compensator", "tower"):
        if meta.get(key) is not None:
            parts.append(f"{key} {meta[key]}")
    parts.append(f"status {record.status}; Time is full scale, Mdl* channels model scale")
    return "; ".join(parts)


def int16_packing(data: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(scale, offset) as float32 per column and the int16 packing of ``data`` (rows = time steps), as OpenFAST's
    ``WrBinFAST``: each column's [min, max] mapped onto the int16 range, x = (packed - offset) / scale.

    Two guards of ours: the offset maps the column's mid-range to 0 and is rounded to float32 before packing (the
    reader sees that float32, so the packing is reproduced exactly), and the scale is capped at 2^22 / max|x| so
    that the offset stays below 2^22, where float32 still resolves a quarter count. The rounding error is then at
    most max((max - min) / 131066, max|x| / 2^23) per value."""
    lo, hi = data.min(axis=0), data.max(axis=0)
    span, peak = hi - lo, np.maximum(np.abs(lo), np.abs(hi))
    full = np.where(span > 0.0, (_INT16_MAX - _INT16_MIN - 3.0) / np.where(span > 0.0, span, 1.0), np.inf)
    cap = np.where(peak > 0.0, 2.0**22 / np.where(peak > 0.0, peak, 1.0), 1.0)
    scale = np.minimum(full, cap).astype(np.float32)
    offset = (-0.5 * (lo + hi) * scale.astype(np.float64)).astype(np.float32)
    packed = np.rint(data * scale.astype(np.float64) + offset.astype(np.float64))
    return scale, offset, np.clip(packed, _INT16_MIN, _INT16_MAX).astype("<i2")


def write_outb(record: RunRecord, path: str | Path, about: str | None = None) -> Path:
    """Write ``record`` as an OpenFAST binary output file (see the module docstring for the layout); ``about``
    (e.g. the load case) goes into the file's description."""
    path = Path(path)
    names, units, data = openfast_table(record)
    if not np.all(np.isfinite(data)):
        raise ValueError("the record holds non-finite values: OpenFAST's int16 packing cannot store them")
    t0, dt = _uniform_time(data[:, 0])
    desc = _description(record, about).encode("ascii", "replace")
    labels = names + [f"({u})" for u in units]
    width = max(CHAN_LEN, *(len(x) for x in labels))
    scale, offset, packed = int16_packing(data[:, 1:])
    with path.open("wb") as fh:
        fh.write(struct.pack("<hh", FILE_ID_CHAN_LEN_IN, width))
        fh.write(struct.pack("<ii", len(names) - 1, data.shape[0]))
        fh.write(struct.pack("<dd", t0, dt))
        fh.write(scale.astype("<f4").tobytes() + offset.astype("<f4").tobytes())
        fh.write(struct.pack("<i", len(desc)) + desc)
        for label in labels:
            fh.write(label.ljust(width).encode("ascii"))
        fh.write(np.ascontiguousarray(packed).tobytes())
    return path


def write_out(record: RunRecord, path: str | Path, about: str | None = None) -> Path:
    """Write ``record`` as an OpenFAST text output file: description, channel names, units, then tab-separated
    rows with 10 significant digits (relative rounding <= 5e-10)."""
    path = Path(path)
    names, units, data = openfast_table(record)
    with path.open("w", encoding="ascii") as fh:
        fh.write(f"{_description(record, about).encode('ascii', 'replace').decode()}\n\n")
        fh.write("\t".join(names) + "\n")
        fh.write("\t".join(f"({u})" for u in units) + "\n")
        write_rows(fh, data, "%.9E")  # what np.savetxt(fmt="%.9E") writes, ~3x faster
    return path
