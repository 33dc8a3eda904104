"""The linear reference tower against MuJoCo's step: accuracy and cost (rthm_mj.linear_reference).

For each load case: the reference run with ``reference_solver = "linear"`` and ``"mujoco"`` (same wind; CPU time
of each, interleaved), the largest difference of the recorded readings over their standard deviation, and the
change of J1-J3 (thrust and tower-top displacement) of a test judged against either reference.

    python benchmarks/bench_linear_reference.py [--lc 1 2 3 4 5] [--compensator none preview-inverse] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

CHANNELS = ("RotThrust_[kN]", "TTDspFA_[m]", "TTVelFA_[m/s]", "TwrBsMyt_[kN-m]", "RotSpeed_[rpm]")
J_KEYS = ("J1_percent", "J2_percent", "J3_percent")


def compare(lc: int, compensators) -> dict:
    from rthm_mj.loadcases import load_case
    from rthm_mj.virtual_test import compute_metrics, make_wind, run_reference, run_test

    cfg = load_case(lc)
    wind = make_wind(cfg)
    refs, cpu = {}, {}
    for solver in ("mujoco", "linear"):
        c0 = time.process_time()
        refs[solver] = run_reference(cfg.replace(reference_solver=solver), wind)
        cpu[solver] = time.process_time() - c0
    a, b = refs["mujoco"], refs["linear"]
    dev = {ch: float(np.max(np.abs(a[ch] - b[ch])) / np.std(a[ch])) for ch in CHANNELS if ch in a.channels}
    dj = {}
    for comp in compensators:
        c = cfg.replace(compensator=comp)
        test = run_test(c, wind=wind).test
        mm, ml = compute_metrics(test, a, c), compute_metrics(test, b, c)
        dj[comp] = {q: {k: ml[q][k] - mm[q][k] for k in J_KEYS} for q in ("rot_thrust", "tower_top_displacement")}
    worst = max(abs(v) for d in dj.values() for q in d.values() for v in q.values())
    return {
        "lc": lc,
        "reference_cpu_s": cpu,
        "time_identical": bool(np.array_equal(a["Time_[s]"], b["Time_[s]"])),
        "max_dev_over_std": dev,
        "dJ_pp": dj,
        "worst_dJ_pp": worst,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lc", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--compensator", nargs="+", default=["none", "preview-inverse"])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = [compare(lc, args.compensator) for lc in args.lc]
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print("LC  reference CPU mujoco -> linear (s)  time equal  max |dev|/std of readings   worst |dJ| (pp)")
    for r in rows:
        c = r["reference_cpu_s"]
        print(
            f"{r['lc']:<3} {c['mujoco']:6.3f} -> {c['linear']:6.3f}"
            f"                {str(r['time_identical']):5}       {max(r['max_dev_over_std'].values()):.2e}"
            f"                  {r['worst_dJ_pp']:.5f}"
        )
    print(f"worst |dJ| over all: {max(r['worst_dJ_pp'] for r in rows):.5f} pp (bound: 0.05 pp, issue 12)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
