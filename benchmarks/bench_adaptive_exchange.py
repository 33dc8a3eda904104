"""Compute cost of the ``adaptive`` compensator per exchange: the LC2 test loop (one shared reference) with each
estimator (least squares, IV), by the compiled kernels (``compensation.rls_jit``) and by the numpy path, the runs
interleaved (ls/numpy, ls/compiled, iv/numpy, iv/compiled, then again) in one process pinned to one CPU.

    .venv/bin/python benchmarks/bench_adaptive_exchange.py [--repeats 3] [--duration 380] [--cpu 0] [--json out]

Per row: the median over repeats of each run's exchange median and p99 (``StepWall_[s]``, the loop's own timing of
one exchange: rotor, compensator, rig), and of the CPU time (``time.process_time``) and wall time of the whole
``run_test`` (identification, compensator start, test loop; the reference is computed once beforehand). Under an
interpreter whose checkout has no ``rls_jit`` (main before the kernels) only the numpy rows run: run this file
with that checkout's interpreter and with this one, alternately, to compare the two.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from rthm_mj.loadcases import load_case
from rthm_mj.virtual_test import make_wind, run_reference, run_test

try:
    from rthm_mj.compensation import rls_jit
except ImportError:  # a checkout before the compiled kernels: its numpy path only
    rls_jit = None


def _paths():
    if rls_jit is None:
        return ("numpy",)
    return ("numpy", "compiled") if rls_jit.KERNELS is not None else ("numpy",)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None, help="full-scale seconds (default: LC2's 380 s)")
    ap.add_argument("--cpu", type=int, default=0, help="CPU to pin to (-1: no pinning)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})
    kw = {} if args.duration is None else {"duration_full_s": args.duration}
    cfg = load_case(2, compensator="adaptive", **kw)
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    kernels = None if rls_jit is None else rls_jit.KERNELS
    rows = [(est, path) for est in ("ls", "iv") for path in _paths()]
    seen = {r: [] for r in rows}
    for _ in range(args.repeats + 1):  # the first round warms up (numba's cache, imports): not counted
        for est, path in rows:
            if rls_jit is not None:
                rls_jit.KERNELS = kernels if path == "compiled" else None
            c0, w0 = time.process_time(), time.perf_counter()
            r = run_test(cfg.replace(compensator_params={"estimator": est}), wind=wind, reference=ref)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            sw = np.asarray(r.test["StepWall_[s]"]) * 1e6
            seen[(est, path)].append((np.median(sw), np.percentile(sw, 99), cpu, wall))
    if rls_jit is not None:
        rls_jit.KERNELS = kernels
    out = {}
    print(f"LC2 adaptive, {cfg.duration_full_s:g} s full scale, {args.repeats} interleaved repeats, CPU {args.cpu}")
    print(f"{'estimator':>9} {'path':>8} {'exchange median us':>19} {'p99 us':>8} {'run CPU s':>10} {'run wall s':>10}")
    for (est, path), v in seen.items():
        med, p99, cpu, wall = np.median(np.array(v[1:]), axis=0)
        out[f"{est}/{path}"] = {"exchange_median_us": med, "exchange_p99_us": p99, "run_cpu_s": cpu, "run_wall_s": wall}
        print(f"{est:>9} {path:>8} {med:19.1f} {p99:8.1f} {cpu:10.3f} {wall:10.3f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
