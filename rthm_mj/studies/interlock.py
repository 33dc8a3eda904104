"""Calibration of the safety monitor's force-tracking interlocks (``rthm_mj.hybrid.SafetyMonitor``): how often
the configured thresholds stop a test that tracks (false trips), how soon they stop one that does not
(detection time), and by how much each threshold clears both (margins). ``rthm study interlock`` runs it.

Method. Every case runs once with the three interlocks off (their thresholds at the range maximum, 1000 N), the
hard limits kept (actuator force clip, 1.5 x force limit on the load cell, stroke, non-finite values): the
"free run". The interlocks do not act on the loop before they trip, so replaying ``SafetyMonitor`` over the free
run's (measured, desired) force sequence gives exactly where and why the configured monitor would have stopped
the test (the replay is the monitor's own code, fed the same numbers).

Ground truth, from the free run alone, independent of the interlocks. A test **runs away** (and must be
stopped) if it hit a hard limit, or its command reached the actuator's force limit (a desired force of a few N
against a 10 N actuator: only a runaway loop gets there), or its tower-top motion is more than twice the
reference's (a loop that adds energy). It **tracks poorly** if its force error over the run (after the start-up
transient, ``metrics_skip_full_s``) has an RMS above twice the desired force's own variation (std): the loading
system is then not applying the force the rotor asks for (a delay beyond what the compensator handles, a
compensator that fails on the rig); such a test is worth stopping but not dangerous. Otherwise it **tracks**
(possibly poorly: poly3 at LC3 has an error RMS of 1.1-1.3 x the desired force's std).

Statistics per interlock, each the smallest threshold that would *not* have tripped on the run (so a threshold
above the largest value over the tracking runs never trips on them, and one below the value of a run that does
not track stops it):

- sustained error: the largest level L such that |error| > L held for ``tracking_window_s`` (sliding minimum);
- error RMS (energy): the largest RMS of the error over ``error_window_s`` (sliding mean of error^2);
- oscillation: the largest amplitude A such that ``oscillation_count`` sign changes beyond +-A fall within
  ``error_window_s`` (bisection on A with the monitor itself; the count cannot grow as A grows).
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from multiprocessing import get_context

import numpy as np

from rthm_mj.config import RANGES, TestConfig
from rthm_mj.hybrid import SafetyLimits, SafetyMonitor
from rthm_mj.loadcases import load_case
from rthm_mj.shared_reference import ReferenceStore
from rthm_mj.virtual_test import _limits as limits_of
from rthm_mj.virtual_test import dt_full

#: Interlock thresholds of the free run: the largest each field accepts, far above any force the rig can make
#: (10 N actuator): the interlocks never act.
OFF_N = RANGES["tracking_limit_N"].hi

#: Compensators of the calibration (``poly`` is poly2 / poly3 with its order given: not repeated).
COMPENSATORS = ("none", "poly2", "poly3", "adaptive", "adaptive-paper", "atsc", "preview-inverse")


@dataclass(frozen=True)
class Case:
    """One calibration run: a label, its configuration (with the monitor's thresholds as configured) and the
    group it belongs to (``grid``: LC x compensator x seed x noise; ``divergent``: built to fail)."""

    name: str
    cfg: TestConfig
    group: str = "grid"


#: Loading systems of the grid: the tower model's own, and a slow one at the edge of what the stress benchmark
#: draws (transport delay <= 40 ms, force lag <= 20 ms).
RIGS = {"rig": {}, "slow rig": {"transport_delay_s": 0.03, "force_lag_s": 0.015}}


def grid_cases(
    lcs=(1, 2, 3, 4, 5),
    compensators=COMPENSATORS,
    seeds=(1, 2),
    noise_factors=(1.0, 3.0),
    duration_full_s=60.0,
    rigs=tuple(RIGS),
    limits: dict | None = None,
) -> list[Case]:
    """The valid-configuration grid: load cases x compensators x seeds x sensor-noise factors (load-cell and
    displacement noise times the factor) x loading systems (``RIGS``); ``limits``: interlock thresholds (config
    fields) instead of the defaults."""
    out = []
    for lc in lcs:
        for seed in seeds:
            base = load_case(lc, duration_full_s=duration_full_s, seed=seed).replace(**(limits or {}))
            for k in noise_factors:
                noisy = base.replace(force_noise_N=base.force_noise_N * k, disp_noise_m=base.disp_noise_m * k)
                for rig in rigs:
                    for comp in compensators:
                        out.append(
                            Case(
                                f"LC{lc} {comp} seed {seed} noise x{k:g} {rig}",
                                noisy.replace(compensator=comp, **RIGS[rig]),
                            )
                        )
    return out


def divergent_cases(duration_full_s=60.0, seed=2, limits: dict | None = None) -> list[Case]:
    """Tests built to go wrong (LC2): the issue's ``[compensator] q = 100`` (``adaptive``, which completed with
    thrust J1 289 % before the windowed interlocks), ``none`` far beyond its critical delay (86 ms predicted by
    ``rthm stability``; 200 ms, the largest transport delay accepted: a slow aeroelastic growth with a small
    force error), poly3 at 40 ms, and the literal ``adaptive-paper`` (documented to diverge)."""
    base = load_case(2, duration_full_s=duration_full_s, seed=seed).replace(**(limits or {}))
    return [
        Case("LC2 adaptive q = 100", base.replace(compensator="adaptive", compensator_params={"q": 100}), "divergent"),
        Case("LC2 none, 200 ms delay", base.replace(compensator="none", transport_delay_s=0.2), "divergent"),
        Case("LC2 poly3, 40 ms delay", base.replace(compensator="poly3", transport_delay_s=0.04), "divergent"),
        Case("LC2 adaptive-paper", base.replace(compensator="adaptive-paper"), "divergent"),
    ]


def free_config(cfg: TestConfig) -> TestConfig:
    """``cfg`` with the three force-tracking interlocks off (hard limits kept)."""
    return cfg.replace(tracking_limit_N=OFF_N, error_rms_limit_N=OFF_N, oscillation_limit_N=OFF_N)


# ------------------------------------------------------------------------------------------------ statistics
def replay(f_meas, f_des, limits: SafetyLimits, dt: float) -> tuple[int, str] | None:
    """(index, reason) of the first exchange at which ``SafetyMonitor(limits)`` stops the sequence, or None."""
    mon = SafetyMonitor(limits, dt)
    for k, (m, d) in enumerate(zip(np.asarray(f_meas, float), np.asarray(f_des, float), strict=True)):
        why = mon.update(float(m), float(d))
        if why:
            return k, why
    return None


def sustained_level(err, n: int) -> float:
    """Largest L with |err| > L over n consecutive samples (0 if the record is shorter than n)."""
    a = np.abs(np.asarray(err, float))
    if a.size < n:
        return 0.0
    return float(np.max(np.lib.stride_tricks.sliding_window_view(a, n).min(axis=1)))


def windowed_rms(err, n: int) -> float:
    """Largest RMS of err over n consecutive samples (the monitor's error-RMS interlock; 0 if shorter)."""
    e2 = np.square(np.asarray(err, float))
    if e2.size < n:
        return 0.0
    c = np.concatenate(([0.0], np.cumsum(e2)))
    return float(math.sqrt(max(float(np.max(c[n:] - c[:-n])), 0.0) / n))


def oscillation_level(f_meas, f_des, limits: SafetyLimits, dt: float, rel_tol: float = 1e-3) -> float:
    """Largest amplitude A at which the oscillation interlock (``oscillation_count`` sign changes beyond +-A
    within ``error_window_s``) trips on the sequence: bisection with the monitor, to ``rel_tol``."""
    off = dict(tracking_limit_N=math.inf, error_rms_limit_N=math.inf)
    err = np.abs(np.asarray(f_meas, float) - np.asarray(f_des, float))

    def trips(a: float) -> bool:
        return replay(f_meas, f_des, replace(limits, oscillation_limit_N=a, **off), dt) is not None

    lo, hi = 0.0, float(err.max()) if err.size else 0.0
    if hi == 0.0 or not trips(1e-12):
        return 0.0
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if trips(mid) else (lo, mid)
    return lo


def statistics(f_meas, f_des, limits: SafetyLimits, dt: float) -> dict:
    """The three interlock statistics of a force sequence (see the module docstring), N."""
    err = np.asarray(f_meas, float) - np.asarray(f_des, float)
    return {
        "sustained_N": sustained_level(err, max(1, int(round(limits.tracking_window_s / dt)))),
        "rms_N": windowed_rms(err, max(1, int(round(limits.error_window_s / dt)))),
        "oscillation_N": oscillation_level(f_meas, f_des, limits, dt),
    }


#: statistic -> the SafetyLimits field it is compared with
THRESHOLD_OF = {"sustained_N": "tracking_limit_N", "rms_N": "error_rms_limit_N", "oscillation_N": "oscillation_limit_N"}


def _amplitude(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x - np.median(x)))) if x.size else 0.0


def ground_truth(test, cfg: TestConfig, reference=None) -> tuple[str, str]:
    """(kind, why) of a free run (see the module docstring): kind ``tracks``, ``runaway`` (a hard limit, the
    command at the actuator's limit, or, with its ``reference``, a tower-top motion more than twice the
    reference's: a loop that adds energy, e.g. a delay beyond the critical one, even while the force error stays
    small) or ``poor tracking`` (the error RMS above twice the desired force's std)."""
    if not test.completed:
        return "runaway", f"free run {test.status}"
    cmd = np.abs(test["FCmd_[N]"])
    if cmd.size and float(cmd.max()) >= cfg.force_limit_N * (1 - 1e-9):
        return "runaway", f"command at the actuator force limit {cfg.force_limit_N:g} N"
    k0 = int(round(min(cfg.metrics_skip_full_s, 0.25 * cfg.duration_full_s) / dt_full(cfg)))
    err = test["FMeas_[N]"][k0:] - test["FDes_[N]"][k0:]
    rms, std = float(np.sqrt(np.mean(err**2))), float(np.std(test["FDes_[N]"][k0:]))
    if reference is not None and reference.n:
        a, b = _amplitude(test["TTDspFA_[m]"][k0:]), _amplitude(reference["TTDspFA_[m]"][k0 : test.n])
        if a > 2.0 * b:
            return "runaway", f"tower-top motion {a:.3g} m above twice the reference's {b:.3g} m (full scale)"
    if rms > 2.0 * std:
        return "poor tracking", f"force error RMS {rms:.3f} N above twice the desired force's std {std:.3f} N"
    return "tracks", f"force error RMS {rms:.3f} N, desired force std {std:.3f} N"


def run_case(case: Case, store: ReferenceStore | None = None) -> dict:
    """The free run of ``case`` and what the configured monitor (``case.cfg``'s thresholds) makes of it: name,
    group, tracks (ground truth) and why, the statistics, trip_t_s / trip_reason (model-scale time and reason
    of the configured monitor's stop; None: never), hard_stop_t_s (the free run's own stop; None: none),
    duration_s."""
    store = store or ReferenceStore(max_items=1)
    limits = limits_of(case.cfg)
    res = store.run_test(free_config(case.cfg))
    test = res.test
    dt = case.cfg.dt_exchange_s
    f_meas, f_des = test["FMeas_[N]"], test["FDes_[N]"]
    finite = np.isfinite(f_meas) & np.isfinite(f_des)
    n = int(np.argmin(finite)) if not finite.all() else test.n  # the monitor sees the finite prefix
    f_meas, f_des = f_meas[:n], f_des[:n]
    kind, why = ground_truth(test, case.cfg, res.reference)
    trip = replay(f_meas, f_des, limits, dt)
    t = test["Time_[s]"]
    return {
        "name": case.name,
        "group": case.group,
        "tracks": kind == "tracks",
        "kind": kind,
        "why": why,
        "stats": statistics(f_meas, f_des, limits, dt),
        "trip_t_s": None if trip is None else float(t[trip[0]]),
        "trip_reason": None if trip is None else trip[1],
        "hard_stop_t_s": None if test.completed else (float(t[test.n - 1]) if test.n else 0.0),
        "duration_s": float(t[test.n - 1]) if test.n else 0.0,
    }


def _run_group(cases: list[Case]) -> list[dict]:
    """Cases sharing a reference (same load case, seed, duration), in one process."""
    store = ReferenceStore(max_items=1)
    return [run_case(c, store) for c in cases]


def run_study(cases: list[Case], workers: int = 1, progress=None) -> list[dict]:
    """Every case's row (dicts), cases with one reference run together; ``workers`` processes."""
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        groups.setdefault((c.cfg.name, c.cfg.seed, c.cfg.duration_full_s, c.cfg.wind_mps), []).append(c)
    rows = []
    if workers == 1:
        for g in groups.values():
            rows += _run_group(g)
            if progress:
                progress(f"{len(rows)}/{len(cases)} runs")
        return rows
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as ex:
        for part in ex.map(_run_group, groups.values()):
            rows += part
            if progress:
                progress(f"{len(rows)}/{len(cases)} runs")
    return rows


# --------------------------------------------------------------------------------------------------- summary
def summarise(rows: list[dict], limits: SafetyLimits) -> dict:
    """False trips, missed stops, detection times and the margins of the thresholds ``limits``."""
    tracking = [r for r in rows if r["tracks"]]
    failing = [r for r in rows if not r["tracks"]]
    false_trips = [r for r in tracking if r["trip_t_s"] is not None]
    missed = [r for r in failing if r["trip_t_s"] is None and r["hard_stop_t_s"] is None]
    margins = {}
    for stat, fld in THRESHOLD_OF.items():
        thr = getattr(limits, fld)
        worst_ok = max(tracking, key=lambda r: r["stats"][stat], default=None)
        vmax = worst_ok["stats"][stat] if worst_ok else None
        margins[fld] = {
            "threshold_N": thr,
            "max_on_tracking_runs_N": vmax,
            "worst_tracking_run": worst_ok["name"] if worst_ok else None,
            # > 1: the threshold lies above every tracking run's value (no false trip from this interlock)
            "false_trip_margin": (thr / vmax) if vmax else None,
            # the failing runs this interlock alone would stop
            "stops_failing_runs": sum(r["stats"][stat] > thr for r in failing),
        }
    detect = []
    for r in failing:
        t = r["trip_t_s"]
        hs = r["hard_stop_t_s"]
        detect.append(
            {
                "name": r["name"],
                "why": r["why"],
                "trip_t_s": t,
                "trip_reason": r["trip_reason"],
                "hard_stop_t_s": hs,
                # how much sooner the interlock stops it than the hard limit would (None: no hard stop)
                "lead_over_hard_stop_s": (hs - t) if (t is not None and hs is not None) else None,
                # the run's largest statistic relative to its threshold: > 1 means this run trips
                "detection_margin": max(r["stats"][s] / getattr(limits, f) for s, f in THRESHOLD_OF.items()),
            }
        )
    times = [d["trip_t_s"] for d in detect if d["trip_t_s"] is not None]
    run_away = [r for r in failing if r["kind"] == "runaway"]
    ra_times = [r["trip_t_s"] for r in run_away if r["trip_t_s"] is not None]
    leads = [d["lead_over_hard_stop_s"] for d in detect if d["lead_over_hard_stop_s"] is not None]
    return {
        "runs": len(rows),
        "tracking_runs": len(tracking),
        "failing_runs": len(failing),
        "false_trips": len(false_trips),
        "false_trip_rate": len(false_trips) / len(tracking) if tracking else None,
        "false_trip_runs": [f"{r['name']}: {r['trip_reason']}" for r in false_trips],
        "missed": len(missed),
        "missed_runs": [f"{r['name']}: {r['why']}" for r in missed],
        "runaway_runs": len(run_away),
        "runaway_stopped_by_interlock": len(ra_times),
        "runaway_detection_max_s": float(np.max(ra_times)) if ra_times else None,
        # of the runs whose free run hit a hard limit: how much sooner the interlocks stop them (smallest)
        "min_lead_over_hard_stop_s": float(np.min(leads)) if leads else None,
        "detection_median_s": float(np.median(times)) if times else None,
        "detection_max_s": float(np.max(times)) if times else None,
        "detection": detect,
        "margins": margins,
        "limits": {f: getattr(limits, f) for f in ("tracking_window_s", "error_window_s", "oscillation_count")},
    }


def format_summary(s: dict) -> str:
    lines = [
        f"interlock calibration: {s['runs']} runs, {s['tracking_runs']} track, {s['failing_runs']} do not "
        f"({s['runaway_runs']} run away, the others track poorly; free runs, interlocks off)",
        f"false trips on tracking runs: {s['false_trips']} of {s['tracking_runs']}"
        + (f" ({100 * s['false_trip_rate']:.1f} %)" if s["false_trip_rate"] is not None else ""),
    ]
    lines += [f"  {x}" for x in s["false_trip_runs"]]
    lines.append(f"failing runs not stopped (by an interlock or a hard limit): {s['missed']}")
    lines += [f"  {x}" for x in s["missed_runs"]]
    lines.append(
        f"runaways (hard limit, command at the actuator limit, tower motion > 2 x the reference's): "
        f"{s['runaway_runs']}, stopped by an interlock {s['runaway_stopped_by_interlock']}"
        + (f", at the latest {s['runaway_detection_max_s']:.2f} s" if s["runaway_detection_max_s"] is not None else "")
        + (
            f"; before the free run's hard limit by at least {s['min_lead_over_hard_stop_s']:.2f} s"
            if s["min_lead_over_hard_stop_s"] is not None
            else ""
        )
    )
    if s["detection_median_s"] is not None:
        lines.append(
            f"detection time of failing runs (model s from the start): median {s['detection_median_s']:.2f}, "
            f"max {s['detection_max_s']:.2f}"
        )
    lines.append(
        f"{'threshold':<22}{'default':>9}{'max tracking':>14}{'margin':>8}{'stops failing':>15}  worst tracking run"
    )
    for fld, m in s["margins"].items():
        vmax = "-" if m["max_on_tracking_runs_N"] is None else f"{m['max_on_tracking_runs_N']:.3f}"
        mar = "-" if m["false_trip_margin"] is None else f"{m['false_trip_margin']:.2f}x"
        lines.append(
            f"{fld:<22}{m['threshold_N']:>9.3g}{vmax:>14}{mar:>8}{m['stops_failing_runs']:>9}/{s['failing_runs']:<5}"
            f"  {m['worst_tracking_run'] or ''}"
        )
    lines.append("failing runs: trip time (model s), reason; hard-limit stop of the free run; detection margin")
    for d in s["detection"]:
        t = "never" if d["trip_t_s"] is None else f"{d['trip_t_s']:.2f} s"
        hs = "none" if d["hard_stop_t_s"] is None else f"{d['hard_stop_t_s']:.2f} s"
        lines.append(
            f"  {d['name']}: {t} ({(d['trip_reason'] or '-')[:60]}); hard stop {hs}; "
            f"{d['detection_margin']:.2f}x; {d['why'][:70]}"
        )
    return "\n".join(lines)
