"""The speed targets of the project, each with its measured value, in one run.

One core (this process pinned to one CPU with ``os.sched_setaffinity``; medians of ``--repeats``):
- a full LC2 test + reference with the default compensator (wind generation, identification, test, reference,
  metrics), after one short warm-up run (numba's compiled kernels loaded from their cache);
- the test loop's real-time factor (model time / wall time of the loop), one exchange's p99, the rotor step's
  median (3 blades x 19 nodes, 13 x 13 field), from the run's own per-exchange timing;
- one ``rthm run --lc 2 --json --no-oracle`` in a fresh interpreter: start to exit, and its worst exchange;
- the README's main job, ``rthm run``, in a fresh interpreter on ``--cores`` CPUs (the oracle beside the test) and
  with ``--workers 1``;
Two cores (the pin released; ``--cores``):
- ``rthm table`` (LC1-LC5 x its compensators, one shared reference per load case) on 2 worker processes, with
  the oracle bound (the default) and without (``--no-oracle``);
- ``rthm sweep`` of 60 runs (5 wind speeds x 3 compensators x 4 seeds, 380 s) on 1 and on 2 workers, with the
  speed-up (``--sweep-duration`` shortens the runs; ``--no-sweep`` leaves it out: it takes minutes).
OpenFAST's figures beside ours (this kind of machine, idle; from the issue's measurement): full OpenFAST
(ElastoDyn + AeroDyn, dt 0.00625 s, fixed rotor speed) 68.6 s for the 380 s case; its AeroDyn driver 0.5 ms a
step; TurbSim's 13 x 13 field 5.7 s.

    python benchmarks/bench_targets.py [--repeats 3] [--no-sweep] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import tempfile
import time

OPENFAST_FULL_380S_S = 68.6  # OpenFAST v5.0.0, ElastoDyn + AeroDyn, dt 0.00625 s, 380 s (the measurement)
OPENFAST_AERODYN_STEP_US = 500.0  # its AeroDyn driver alone at dt 0.01 s: 19.1 s for 38 000 steps
TURBSIM_13X13_S = 5.7  # TurbSim's 13 x 13 x 380 s field


def _lc2_once(cfg):
    from rthm_mj.virtual_test import make_wind, run_test

    t0, c0 = time.perf_counter(), time.process_time()
    wind = make_wind(cfg)
    t_wind, c_wind = time.perf_counter() - t0, time.process_time() - c0
    res = run_test(cfg, wind=wind)
    return time.perf_counter() - t0, time.process_time() - c0, (t_wind, c_wind), res


def measure_one_core(repeats: int, cpu: int) -> dict:
    from rthm_mj.loadcases import load_case

    os.sched_setaffinity(0, {cpu})
    cfg = load_case(2)
    _lc2_once(load_case(2, duration_full_s=20.0))  # warm-up: imports, numba caches
    walls, cpus, winds, wind_cpus, timings = [], [], [], [], []
    for _ in range(repeats):
        wall, cpu_s, (t_wind, c_wind), res = _lc2_once(cfg)
        walls.append(wall)
        cpus.append(cpu_s)
        winds.append(t_wind)
        wind_cpus.append(c_wind)
        timings.append(res.summary()["timing"])
    med = {k: statistics.median(t[k] for t in timings) for k in timings[0]}
    return {
        "compensator": cfg.compensator,
        "status": res.status,
        "lc2_wall_s": statistics.median(walls),
        "lc2_wall_all_s": walls,
        # CPU time of this process: what the wall time is on an idle core (on a shared machine wall > CPU)
        "lc2_cpu_s": statistics.median(cpus),
        "wind_generation_s": statistics.median(winds),
        "wind_generation_cpu_s": statistics.median(wind_cpus),
        **{f"test_loop_{k}": v for k, v in med.items()},
    }


def measure_fresh_process(cpu: int) -> dict:
    """One ``rthm run --lc 2 --json --no-oracle`` in a new interpreter pinned to ``cpu``: what a user's command
    takes from start to exit, and its worst exchange (the first exchanges of a process are where compiled code
    would load from numba's cache; ``rthm_mj.hybrid.prime_pieces`` loads it before the loop)."""
    import subprocess

    code = "import sys; from rthm_mj.cli import main; sys.exit(main())"
    argv = [sys.executable, "-c", code, "run", "--lc", "2", "--json", "--no-oracle"]
    t0 = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, text=True, preexec_fn=lambda: os.sched_setaffinity(0, {cpu}))
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"rthm run failed ({out.returncode}): {out.stderr[-500:]}")
    d = json.loads(out.stdout)
    return {
        "fresh_process_s": wall,
        "fresh_process_run_wall_s": d["wall_s"],
        "fresh_process_exchange_max_ms": d["timing"]["exchange_max_ms"],
    }


def measure_main_job(cores: int) -> dict:
    """The README's main job, ``rthm run`` (LC2, the oracle included), in a new interpreter on ``cores`` CPUs (its
    default ``--workers``: the oracle beside the test where there are two) and with ``--workers 1``: start to exit."""
    import subprocess

    code = "import sys; from rthm_mj.cli import main; sys.exit(main())"
    cpus = set(range(os.cpu_count() or 1)[:cores])  # the machine's, whatever this process is pinned to
    out = {}
    for key, extra in (("main_job_s", []), ("main_job_one_process_s", ["--workers", "1"])):
        t0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-c", code, "run", "--json", *extra],
            capture_output=True,
            text=True,
            preexec_fn=lambda: os.sched_setaffinity(0, cpus),
        )
        out[key] = time.perf_counter() - t0
        if r.returncode != 0:
            raise RuntimeError(f"rthm run failed ({r.returncode}): {r.stderr[-500:]}")
    return out


def measure_table(cores: int, oracle: bool = True) -> dict:
    """``rthm table`` (``oracle=False``: ``--no-oracle``, keys ``table_no_oracle_*``) on ``cores`` workers."""
    from rthm_mj.table import compute_table

    t0, c0 = time.perf_counter(), time.process_time()
    kids0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    rows = compute_table(workers=cores, oracle=oracle)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)  # the worker processes, ended and waited for
    cpu = time.process_time() - c0 + (kids.ru_utime - kids0.ru_utime) + (kids.ru_stime - kids0.ru_stime)
    key = "table" if oracle else "table_no_oracle"
    return {
        f"{key}_wall_s": time.perf_counter() - t0,
        # CPU of this process and its workers: idle cores need at least this over the number of cores
        f"{key}_cpu_s": cpu,
        f"{key}_runs": sum(len(v) for v in rows.values()),
    }


def measure_sweep(cores: int, duration: float) -> dict:
    from rthm_mj import sweep as sw
    from rthm_mj.config import TestConfig

    spec = sw.SweepSpec(
        wind_mps=(8.0, 10.0, 11.4, 14.0, 18.0),
        compensators=("none", "poly2", "adaptive"),
        seeds=(1, 2, 3, 4),
        base=TestConfig(duration_full_s=duration),
    )
    out = {"sweep_runs": len(spec.runs()), "sweep_duration_full_s": duration}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, cores):
            t0, c0 = time.perf_counter(), time.process_time()
            kids0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            rep = sw.run_sweep(spec, f"{tmp}/w{w}", workers=w, progress=False)
            out[f"sweep_{w}_workers_s"] = time.perf_counter() - t0
            kids = resource.getrusage(resource.RUSAGE_CHILDREN)
            # CPU of this process and the worker processes (ended and waited for): the work, whatever the load
            out[f"sweep_{w}_workers_cpu_s"] = (
                time.process_time() - c0 + (kids.ru_utime - kids0.ru_utime) + (kids.ru_stime - kids0.ru_stime)
            )
            out[f"sweep_{w}_workers_failed"] = rep.failed
    out["sweep_speedup"] = out["sweep_1_workers_s"] / out[f"sweep_{cores}_workers_s"]
    return out


def targets(m: dict, cores: int) -> list[tuple[str, str, float | None, bool | None]]:
    """(target, measured as text, value, met) rows."""
    rows = [
        ("LC2 test + reference, one core <= 1.5 s", "lc2_wall_s", 1.5, "<="),
        ("test-loop real-time factor >= 50", "test_loop_real_time_factor", 50.0, ">="),
        ("one exchange p99 <= 0.5 ms", "test_loop_exchange_p99_ms", 0.5, "<="),
        ("aero step median <= 100 us", "test_loop_aero_step_median_us", 100.0, "<="),
        (f"rthm table on {cores} cores <= 15 s", "table_wall_s", 15.0, "<="),
        ("  the same --no-oracle <= 15 s", "table_no_oracle_wall_s", 15.0, "<="),
        (f"rthm sweep of 60 runs on {cores} workers <= 120 s", f"sweep_{cores}_workers_s", 120.0, "<="),
        (f"sweep speed-up {cores} vs 1 worker >= 1.8", "sweep_speedup", 1.8, ">="),
    ]
    out = []
    for text, key, lim, op in rows:
        v = m.get(key)
        met = None if v is None else (v <= lim if op == "<=" else v >= lim)
        out.append((text, key, v, met))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--cpu", type=int, default=0, help="the CPU of the one-core measurements")
    p.add_argument("--cores", type=int, default=2)
    p.add_argument("--no-table", action="store_true")
    p.add_argument("--no-sweep", action="store_true")
    p.add_argument("--sweep-duration", type=float, default=380.0, help="full-scale seconds per sweep run")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    all_cpus = os.sched_getaffinity(0)
    m = {"cpu_count": os.cpu_count(), "load_average_1min_at_start": os.getloadavg()[0]}
    m.update(measure_one_core(args.repeats, args.cpu))
    m.update(measure_fresh_process(args.cpu))
    m.update(measure_main_job(args.cores))
    os.sched_setaffinity(0, all_cpus)
    if not args.no_table:
        m.update(measure_table(args.cores))
        m.update(measure_table(args.cores, oracle=False))
    if not args.no_sweep:
        m.update(measure_sweep(args.cores, args.sweep_duration))
    m["load_average_1min_at_end"] = os.getloadavg()[0]
    m["openfast_full_380s_s"] = OPENFAST_FULL_380S_S
    m["lc2_speedup_over_openfast"] = OPENFAST_FULL_380S_S / m["lc2_wall_s"]
    m["aero_step_speedup_over_aerodyn_driver"] = OPENFAST_AERODYN_STEP_US / m["test_loop_aero_step_median_us"]
    m["wind_generation_speedup_over_turbsim"] = TURBSIM_13X13_S / m["wind_generation_s"]
    rows = targets(m, args.cores)
    if args.json:
        m["targets"] = [{"target": t, "key": k, "value": v, "met": met} for t, k, v, met in rows]
        json.dump(m, sys.stdout, indent=2)
        print()
        return 0
    print(f"default compensator: {m['compensator']}   load average at start {m['load_average_1min_at_start']:.1f}")
    print(f"{'target':<48}{'measured':>12}  met")
    for t, _, v, met in rows:
        shown = "-" if v is None else f"{v:.3g}"
        print(f"{t:<48}{shown:>12}  {'-' if met is None else ('yes' if met else 'NO')}")
    print(
        f"OpenFAST beside ours: full OpenFAST 380 s case {OPENFAST_FULL_380S_S} s -> ours "
        f"{m['lc2_wall_s']:.2f} s ({m['lc2_speedup_over_openfast']:.0f}x, test and reference); AeroDyn driver "
        f"{OPENFAST_AERODYN_STEP_US:.0f} us/step -> ours {m['test_loop_aero_step_median_us']:.0f} us "
        f"({m['aero_step_speedup_over_aerodyn_driver']:.0f}x); TurbSim 13x13 {TURBSIM_13X13_S} s -> ours "
        f"{m['wind_generation_s']:.2f} s ({m['wind_generation_speedup_over_turbsim']:.0f}x)"
    )
    print(f"LC2 CPU time {m['lc2_cpu_s']:.2f} s (the wall time of an idle core; wall {m['lc2_wall_s']:.2f} s)")
    print(f"wind generation CPU {m['wind_generation_cpu_s']:.2f} s")
    for key, what in (("table", ""), ("table_no_oracle", " --no-oracle")):
        if f"{key}_cpu_s" in m:
            print(
                f"rthm table{what} CPU (this process + workers) {m[f'{key}_cpu_s']:.1f} s: {args.cores} idle cores "
                f"need >= {m[f'{key}_cpu_s'] / args.cores:.1f} s"
            )
    print(f"physics exchange median {m['test_loop_physics_exchange_median_us']:.0f} us (20 MuJoCo steps)")
    print(
        f"one exchange: median {m['test_loop_exchange_median_ms']:.3f} ms, p99 {m['test_loop_exchange_p99_ms']:.3f}"
        f" ms, max {m['test_loop_exchange_max_ms']:.3f} ms (the deadline a hard real-time link must meet)"
    )
    print(
        f"a fresh `rthm run --lc 2 --json --no-oracle` (one core): {m['fresh_process_s']:.2f} s from start to exit "
        f"(the run {m['fresh_process_run_wall_s']:.2f} s of it), worst exchange "
        f"{m['fresh_process_exchange_max_ms']:.3f} ms"
    )
    print(
        f"the main job, a fresh `rthm run` (oracle included) on {args.cores} cores: {m['main_job_s']:.2f} s from start "
        f"to exit ({m['main_job_one_process_s']:.2f} s with --workers 1)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
