"""The summary figure of a sweep: J1 and J3 of the rotor thrust (and the tower-top displacement) against the mean
wind speed, one line per compensator.

Input: the rows of the sweep's index (``rthm_mj.sweep.read_index`` or ``flat_row``), i.e. dicts with
``wind_mps``, ``compensator``, ``status`` and ``<signal>.J1_percent`` / ``<signal>.J3_percent``. At each wind
speed the line goes through the mean over the other axes (TI, delay, seed) and the bar spans their min..max.
Failed runs and runs without metrics (e.g. a test stopped early by the safety interlock) are left out; the
title counts them.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from rthm_mj.objects import SYNC_QUANTITIES
from rthm_mj.viz.figures import _fitted, _run_figure, save_png

SIGNAL_TITLES = {q.key: q.label for q in SYNC_QUANTITIES}


def summary_table(
    rows: list[dict], signal: str, metric: str
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """compensator -> (wind speeds, mean, min, max) of ``signal.metric`` over the successful runs."""
    key = f"{signal}.{metric}"
    acc: dict[str, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        v = r.get(key)
        if r.get("status") != "ok" or v is None or not np.isfinite(float(v)):
            continue
        acc[r["compensator"]][float(r["wind_mps"])].append(float(v))
    out = {}
    for comp, by_wind in acc.items():
        w = np.array(sorted(by_wind))
        vals = [np.array(by_wind[x]) for x in w]
        out[comp] = (
            w,
            np.array([v.mean() for v in vals]),
            np.array([v.min() for v in vals]),
            np.array([v.max() for v in vals]),
        )
    return out


def sweep_summary_figure(rows: list[dict], signals: tuple[str, ...] = tuple(SIGNAL_TITLES)):
    """J1 (top row) and J3 (bottom row) against wind speed per compensator, one column per signal."""
    if not rows:
        raise ValueError("the sweep has no runs to plot")
    fig, ax = _run_figure(2, len(signals), size=(5.0 * len(signals), 7.0), sharex=True)
    n_metrics = sum(
        r.get("status") == "ok" and any(r.get(f"{sig}.J3_percent") is not None for sig in signals) for r in rows
    )
    n_failed = sum(r.get("status") != "ok" for r in rows)
    n_stopped = sum(r.get("status") == "ok" and r.get("test_status") not in (None, "completed") for r in rows)
    for j, sig in enumerate(signals):
        for i, (metric, label) in enumerate(
            (("J1_percent", "J1 = max sync. error [%]"), ("J3_percent", "J3 = NRMSE, eq. (19) [%]"))
        ):
            a = ax[i, j]
            for comp, (w, mean, lo, hi) in sorted(summary_table(rows, sig, metric).items()):
                a.errorbar(w, mean, yerr=[mean - lo, hi - mean], marker="o", capsize=3, label=comp)
            a.set_ylabel(label)
            a.set_title(f"{SIGNAL_TITLES.get(sig, sig)}: {metric.split('_')[0]}")
            a.grid(True, alpha=0.3)
        ax[1, j].set_xlabel("mean hub wind speed [m/s] (full scale)")
    ax[0, 0].legend(title="compensator", fontsize=8)
    fig.suptitle(
        f"sweep summary: {n_metrics} of {len(rows)} runs gave metrics ({n_stopped} tests stopped early, "
        f"{n_failed} runs failed)\nmean over TI, delay, seed; bars min-max"  # one line was wider than the figure
    )
    return _fitted(fig)


def write_sweep_summary(rows: list[dict], path: str | Path, dpi: int = 110) -> Path:
    """Write the summary figure to ``path`` (PNG)."""
    path = Path(path)
    save_png(sweep_summary_figure(rows), path, dpi)
    return path
