"""The rotor's look-ahead on the load cases' winds: how close the cheap form is to the exact one, and what each costs.

For each load case: the reference run's tower-top velocity and acceleration (full scale) drive a rotor in the
load case's wind, and every ``--every`` steps the look-ahead (``rthm_mj.aero.preview.preview_thrust``) gives the
thrust ``L`` steps ahead for each lead of ``--leads``, in its exact form (L real rotor steps) and its cheap form
(L - 1 controller/drivetrain steps under the held torque, one BEM solve), the hub moving as the free oscillation
at the tower's first mode through the measured velocity and acceleration (what the default compensator's loop
asks). Printed per lead, as a percentage of the thrust's standard deviation over the run: the rms of cheap -
exact (the cheap form's own error), and the rms of exact - the thrust now (what looking ahead is worth); and the
time of one look-ahead of each form (medians, this process; the two forms alternate which goes first, since the
second reuses the first's wind gather).

Measured 2026-12-22 (380 s, every 5th step): cheap - exact 0.08-0.68 % of the thrust std at L = 2 and
0.22-1.71 % at L = 3 (LC3, 18 m/s with pitch control, the largest), against 20-52 % and 27-64 % for what the
lead changes; the cheap form costs one BEM solve whatever L.

At L = 1 the two forms are the same computation (no coast step), so their difference is zero by construction.

    python benchmarks/bench_preview.py [--lc 1 2 3 4 5] [--leads 1 2 3] [--every 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np


def load_case_rows(lc: int, leads, every: int) -> dict:
    from rthm_mj.loadcases import load_case
    from rthm_mj.tower.modal import modal_analysis
    from rthm_mj.virtual_test import SCALE, make_rotor, make_tower, make_wind, run_reference

    cfg = load_case(lc)
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    v = np.asarray(ref["TTVelFA_[m/s]"], float)  # full scale
    a = np.asarray(ref["MdlTTAccFA_[m/s^2]"], float) * SCALE.factor("acceleration")
    f1_model = float(modal_analysis(make_tower(cfg, cfg.reference_tower, with_loading=False).model).f_fa_hz[0])
    mode_hz = f1_model / SCALE.factor("time")  # the rotor's (full-scale) clock
    sub = make_rotor(cfg, wind)
    thrust, err, gain = [], {k: [] for k in leads}, {k: [] for k in leads}
    cost = {"exact": {k: [] for k in leads}, "cheap": {k: [] for k in leads}}
    for i in range(v.size):
        s = sub.step(v[i - 1] if i else 0.0)
        thrust.append(s.thrust_N)
        if i < 50 or i % every:
            continue
        for k in leads:
            got = {}
            # alternate which form goes first: the second reuses the first's wind gather at the lead's instant
            for form in ("exact", "cheap") if (i // every) % 2 else ("cheap", "exact"):
                t0 = time.perf_counter()
                got[form] = sub.preview([k], v[i - 1], a[i - 1], exact=form == "exact", mode_hz=mode_hz)[0]
                cost[form][k].append(time.perf_counter() - t0)
            exact, cheap = got["exact"], got["cheap"]
            err[k].append(cheap - exact)
            gain[k].append(exact - s.thrust_N)
    std = float(np.std(thrust))
    rows = {}
    for k in leads:
        rows[f"L{k}"] = {
            "cheap_minus_exact_percent_of_std": 100.0 * math.sqrt(float(np.mean(np.square(err[k])))) / std,
            "exact_minus_now_percent_of_std": 100.0 * math.sqrt(float(np.mean(np.square(gain[k])))) / std,
            "exact_us": 1e6 * statistics.median(cost["exact"][k]),
            "cheap_us": 1e6 * statistics.median(cost["cheap"][k]),
        }
    return {"thrust_std_kN": std / 1e3, "samples": len(err[leads[0]]), "leads": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lc", type=int, nargs="*", default=[1, 2, 3, 4, 5])
    p.add_argument("--leads", type=int, nargs="*", default=[1, 2, 3])
    p.add_argument("--every", type=int, default=5, help="look ahead every this many steps")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    out = {f"LC{lc}": load_case_rows(lc, args.leads, args.every) for lc in args.lc}
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    for name, row in out.items():
        print(f"{name}: thrust std {row['thrust_std_kN']:.1f} kN, {row['samples']} look-aheads a lead")
        for lead, r in row["leads"].items():
            print(
                f"  {lead}: cheap - exact {r['cheap_minus_exact_percent_of_std']:.3f} % of the std, exact - now "
                f"{r['exact_minus_now_percent_of_std']:.1f} %; one look-ahead: exact {r['exact_us']:.0f} us, "
                f"cheap {r['cheap_us']:.0f} us"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
