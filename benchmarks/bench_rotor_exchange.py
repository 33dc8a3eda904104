"""The rotor's cost per exchange of a load case, split as the hybrid loop spends it: the test loop's rotor step,
its look-ahead preview (``AeroSubstructure.preview``, the default compensator's lead) and the reference loop's
rotor step, each timed per call (CPU time, ``time.process_time``; one CPU, ``os.sched_setaffinity``), medians.

The rotors are the load case's (``virtual_test.make_rotor``, its Kaimal field); the tower top moves as the first
tower mode does (0.32 Hz full scale, 0.3 m/s), the test and reference rotors side by side, as in a run.

    python benchmarks/bench_rotor_exchange.py [--lc 2] [--duration 380] [--leads 1] [--repeats 3] [--cpu 0]
    python benchmarks/bench_rotor_exchange.py --against /work/main/.venv/bin/python   # before/after, interleaved

``--against PY``: runs this benchmark alternately under ``PY`` (another checkout's interpreter: its own rthm_mj)
and under this interpreter, ``--repeats`` times each, and prints both medians: a before/after in one run. Only
public calls are used (``make_rotor``, ``step``, ``preview``), so it runs against older checkouts too.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time


def measure(lc: int, duration: float, leads: tuple[int, ...], cpu: int) -> dict:
    from rthm_mj.loadcases import load_case
    from rthm_mj.virtual_test import make_rotor, make_wind

    os.sched_setaffinity(0, {cpu})
    cfg = load_case(lc, duration_full_s=duration)
    wind = make_wind(cfg)
    test, ref = make_rotor(cfg, wind), make_rotor(cfg, wind)
    n = int(round(duration / test.dt_s)) - max(leads) - 1
    w = 2.0 * math.pi * 0.32
    clock = time.process_time
    t_step, t_prev, t_ref = [], [], []
    thrust_sum = 0.0
    for k in range(n):
        t = k * test.dt_s
        v, a = 0.3 * math.sin(w * t), 0.3 * w * math.cos(w * t)
        c0 = clock()
        s = test.step(v)
        c1 = clock()
        p = test.preview(leads, v, a, mode_hz=0.32)
        c2 = clock()
        r = ref.step(v)
        c3 = clock()
        t_step.append(c1 - c0)
        t_prev.append(c2 - c1)
        t_ref.append(c3 - c2)
        thrust_sum += s.thrust_N + float(p[-1]) + r.thrust_N
    us = 1e6
    return {
        "exchanges": n,
        "step_median_us": statistics.median(t_step) * us,
        "preview_median_us": statistics.median(t_prev) * us,
        "reference_step_median_us": statistics.median(t_ref) * us,
        "rotor_cpu_per_exchange_us": (sum(t_step) + sum(t_prev) + sum(t_ref)) / n * us,
        "rotor_cpu_total_s": sum(t_step) + sum(t_prev) + sum(t_ref),
        # the same numbers under every implementation (a check that both sides computed the same run)
        "thrust_sum_N": thrust_sum,
    }


def _child(py: str, args) -> dict:
    cmd = [py, os.path.abspath(__file__), "--lc", str(args.lc), "--duration", str(args.duration), "--repeats", "1"]
    cmd += ["--cpu", str(args.cpu), "--json", "--leads", *map(str, args.leads)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lc", type=int, default=2)
    p.add_argument("--duration", type=float, default=380.0, help="full-scale seconds")
    p.add_argument("--leads", type=int, nargs="+", default=[1])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--cpu", type=int, default=0)
    p.add_argument("--against", default=None, help="another interpreter to interleave with (before/after)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    if args.against is None:
        runs = [measure(args.lc, args.duration, tuple(args.leads), args.cpu) for _ in range(max(1, args.repeats))]
        out = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    else:
        sides = {"against": [], "this": []}
        _child(args.against, args)  # warm-up of both (numba caches)
        _child(sys.executable, args)
        for _ in range(max(1, args.repeats)):
            sides["against"].append(_child(args.against, args))
            sides["this"].append(_child(sys.executable, args))
        out = {s: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for s, rs in sides.items()}
        out["against_python"] = args.against
    print(json.dumps(out, indent=None if args.json else 2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
