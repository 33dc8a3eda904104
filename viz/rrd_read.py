"""Read values back from a saved rerun recording (.rrd), e.g. to check a stream against the result object.

rerun 0.41 has no ``rerun.dataframe``; its chunk reader (``rerun.chunk.RrdReader``) yields the recording's chunks
as Arrow record batches: one index column per timeline (``duration[ns]``) and one list column per component
(e.g. ``Scalars:scalars``). This module gathers the temporal rows of one entity and sorts them by time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _chunks(path: str | Path):
    import rerun.chunk as rc

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"recording not found: {path}")
    yield from rc.RrdReader(str(path)).stream()


def entity_paths(path: str | Path) -> set[str]:
    """The entity paths holding temporal (non-static) data, without the leading slash."""
    return {c.entity_path.lstrip("/") for c in _chunks(path) if not c.is_static}


def read_component(path: str | Path, entity: str, component: str, timeline: str = "t_model"):
    """(seconds on ``timeline``, list of per-row values) of one component of one entity, sorted by time."""
    want = "/" + entity.lstrip("/")
    times, values = [], []
    for c in _chunks(path):
        if c.entity_path != want or c.is_static:
            continue
        import pyarrow as pa

        rb = c.to_record_batch()
        names = rb.schema.names
        if component not in names or timeline not in names:
            continue
        ns = rb.column(names.index(timeline)).cast(pa.int64()).to_numpy(zero_copy_only=False)
        times.extend(ns / 1e9)  # duration[ns] -> seconds
        values.extend(rb.column(names.index(component)).to_pylist())
    if not times:
        raise KeyError(f"{path}: no {component} on entity {entity!r} along timeline {timeline!r}")
    order = np.argsort(np.asarray(times), kind="stable")
    return np.asarray(times)[order], [values[i] for i in order]


def read_scalars(path: str | Path, entity: str, timeline: str = "t_model") -> tuple[np.ndarray, np.ndarray]:
    """(time in seconds on ``timeline``, values of shape (n, k)) of an entity's k scalar series."""
    t, vals = read_component(path, entity, "Scalars:scalars", timeline)
    k = max((len(v) for v in vals if v), default=0)
    out = np.full((len(vals), k), np.nan)
    for i, v in enumerate(vals):
        if v:
            out[i, : len(v)] = v
    return t, out


def read_series(path: str | Path, entity: str, index: int = 0, timeline: str = "t_model"):
    """(time in seconds, values) of series ``index`` of an entity (see ``viz.rerun_sink.locate``)."""
    t, v = read_scalars(path, entity, timeline)
    if not 0 <= index < v.shape[1]:
        raise IndexError(f"{entity!r} holds {v.shape[1]} series, asked for series {index}")
    return t, v[:, index]
