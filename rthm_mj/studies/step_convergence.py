"""How much of a test's metrics is MuJoCo's time step: the test (and its reference) at steps h, h/2, h/4
(``TestConfig.dt_physics_s``), J1-J3 of every synchronised quantity, the observed order of convergence and the
first-order (Richardson) estimate of the limit.

MuJoCo's semi-implicit Euler is first order, and the metrics inherit that: J(h) = J0 + c h + O(h^2). From the three
steps, p = log2((J(h) - J(h/2)) / (J(h/2) - J(h/4))) is the observed order (near 1 in the asymptotic range) and
J0 ~ 2 J(h/4) - J(h/2) the first-order limit; ``error_at_h`` = J(h) - J0 is what the step h adds to the number it
reports. Where p is far from 1 (a metric that barely moves, or an adaptive compensator whose estimates take a
noise-driven path) the estimate is not in the asymptotic range: ``change_h_to_h4`` = J(h) - J(h/4) is the measured
change. On LC2 the default 0.5 ms step adds about 0.07 percentage points to the tower-top J1 (docs/hybrid_test.md).

Pure numerics: the CLI (``rthm study step``) prints it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

from rthm_mj.config import TestConfig
from rthm_mj.errors import ConfigError
from rthm_mj.objects import SYNC_QUANTITIES
from rthm_mj.virtual_test import run_test

METRICS = ("J1_percent", "J2_percent", "J3_percent")
REFINEMENTS = (1, 2, 4)  # h, h/2, h/4


def convergence(values: Sequence[float]) -> dict:
    """Observed order, first-order limit and the error of the coarsest step, from J at h, h/2, h/4."""
    j1, j2, j3 = (float(v) for v in values)
    d1, d2 = j1 - j2, j2 - j3
    order = math.log2(d1 / d2) if d1 * d2 > 0 else math.nan
    limit = j3 - d2  # first order: J(h/4) - J0 = J(h/2) - J(h/4)
    return {
        "values": [j1, j2, j3],
        "observed_order": order,
        "limit": limit,
        "error_at_h": j1 - limit,
        "change_h_to_h4": j1 - j3,
    }


def steps_of(cfg: TestConfig, h_s: float | None = None) -> list[float]:
    """h, h/2, h/4 (s) from ``h_s`` (default: the configuration's step, else the tower model's), each checked as
    the configuration would check it (``ConfigError`` naming dt_physics_s)."""
    h = cfg.physics_step_s if h_s is None else h_s
    steps = [h / k for k in REFINEMENTS]
    for s in steps:
        cfg.replace(dt_physics_s=s)
    return steps


def step_study(
    cfg: TestConfig,
    compensators: Sequence[str],
    h_s: float | None = None,
    progress: Callable[[str], None] | None = None,
    run=None,
) -> dict:
    """The study on ``cfg`` for each compensator (see the module docstring). A test that does not complete is
    reported with its status and leaves that compensator's convergence out (``status`` per step); ``run``: the
    function that runs one configuration (default ``rthm_mj.virtual_test.run_test``)."""
    run = run_test if run is None else run
    if not compensators:
        raise ConfigError("step study: give at least one compensator")
    steps = steps_of(cfg, h_s)
    for comp in compensators:
        cfg.replace(compensator=comp)  # refused here, before any run, if unknown
    out: dict = {"config": cfg.name, "steps_ms": [s * 1e3 for s in steps], "compensators": {}}
    for comp in compensators:
        statuses, metrics, walls = [], [], []
        for s in steps:
            t0 = time.perf_counter()
            res = run(cfg.replace(compensator=comp, dt_physics_s=s))
            walls.append(time.perf_counter() - t0)
            statuses.append(res.test.status)
            metrics.append(res.metrics)
            if progress:
                progress(f"{comp} at {s * 1e3:g} ms: {res.test.status} in {walls[-1]:.1f} s")
        entry: dict = {"status": statuses, "wall_s": walls}
        if all(st == "completed" for st in statuses):
            entry["metrics"] = {
                q.key: {k: convergence([m[q.key][k] for m in metrics]) for k in METRICS} for q in SYNC_QUANTITIES
            }
        out["compensators"][comp] = entry
    return out


def format_study(r: dict) -> str:
    """The study as a text table (one row per compensator, quantity and J)."""
    steps = r["steps_ms"]
    lines = [
        f"{r['config']}: metrics at MuJoCo steps h = {', '.join(f'{h:g}' for h in steps)} ms (test rig and reference)",
        f"{'compensator':16s} {'quantity':23s} {'':3s}"
        + "".join(f"{f'{h:g} ms':>10s}" for h in steps)
        + f"{'order':>7s}{'limit':>10s}{'error at h':>12s}{'J(h)-J(h/4)':>13s}",
    ]
    for comp, c in r["compensators"].items():
        if "metrics" not in c:
            lines.append(f"{comp:16s} not every test completed: {', '.join(c['status'])}")
            continue
        for q in SYNC_QUANTITIES:
            for k in METRICS:
                v = c["metrics"][q.key][k]
                vals = "".join(f"{x:10.4f}" for x in v["values"])
                lines.append(
                    f"{comp:16s} {q.key:23s} {k[:2]:3s}{vals}{v['observed_order']:7.2f}{v['limit']:10.4f}"
                    f"{v['error_at_h']:+12.4f}{v['change_h_to_h4']:+13.4f}"
                )
    lines.append("J in %, the last three columns in percentage points; limit: first-order Richardson estimate")
    return "\n".join(lines)
