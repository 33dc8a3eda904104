"""How well ``rthm table``'s tasks fill 2 idle cores, from their measured CPU times (a load-independent figure).

Runs the table's tasks (``rthm_mj.table.load_case_tasks``: per load case wind + reference + identification, three
tests, the oracle) one after another in this process, pinned to one CPU, and times each with
``time.process_time()`` (the CPU an idle core needs). From those times it lays out the two schedules on
``--cores`` idle cores: the old one (one task per load case, handed out in order: 5 load cases on 2 workers
take 3 rounds) and the task graph's (``rthm_mj.task_graph``: longest remaining chain first), with the
start-up of a spawned process (its imports, measured in a fresh interpreter; the old layout starts ``cores``
of them in parallel, the task graph ``cores - 1`` while this process, one of its workers, begins at once). On a
shared machine the wall time of a real run is this plus what other jobs take; CPU times vary with the load too.

    python benchmarks/bench_table_schedule.py [--cores 2] [--duration 380] [--json]
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import subprocess
import sys
import time


def _start_up_s() -> float:
    """CPU seconds of a fresh interpreter importing the table (what a spawned worker does first)."""
    code = "import time; import rthm_mj.table; print(time.process_time())"
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def _task_times(duration, lcs) -> tuple[list, dict]:
    from rthm_mj.table import load_case_tasks
    from rthm_mj.task_graph import Stash

    stash = Stash(shared=False)
    tasks, cpu, results = [], {}, {}
    try:
        for lc in lcs:
            for t in load_case_tasks(lc, duration, stash, None, None):
                c0 = time.process_time()
                results[t.key] = t.fn(*t.args, *(results[d] for d in t.deps))
                cpu[t.key] = time.process_time() - c0
                tasks.append(t)
    finally:
        stash.close()
    return tasks, cpu


def _old_makespan(tasks, cpu, cores: int) -> float:
    """One task per load case (its tasks' sum), handed out in load-case order to the first free worker."""
    per_lc: dict = {}
    for t in tasks:
        per_lc[t.key[1]] = per_lc.get(t.key[1], 0.0) + cpu[t.key]
    free = [0.0] * cores
    for s in per_lc.values():
        heapq.heappush(free, heapq.heappop(free) + s)
    return max(free)


def _graph_makespan(tasks, cpu, cores: int, start_up: float) -> float:
    """List scheduling in the task graph's order (``task_graph._State.take``), with the measured times: this
    process at once, the ``cores - 1`` spawned ones after their start-up."""
    from rthm_mj.task_graph import _State

    state = _State(tasks, None)
    running: list = [(start_up, "start-up", None)] * (cores - 1)  # (end, tie-break, key)
    now, idle = 0.0, 1
    while state.waiting or running:
        while idle and (t := state.take()) is not None:
            heapq.heappush(running, (now + cpu[t.key], str(t.key), t.key))
            idle -= 1
        now, _, key = heapq.heappop(running)
        if key is not None:
            state.results[key] = None
            state.taken -= 1
        idle += 1
    return now


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cores", type=int, default=2)
    p.add_argument("--duration", type=float, default=None, help="full-scale seconds per run (default 380)")
    p.add_argument("--cpu", type=int, default=0, help="the CPU to pin to")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    load0 = os.getloadavg()[0]
    start_up = _start_up_s()
    os.sched_setaffinity(0, {args.cpu})
    from rthm_mj.table import load_case_tasks  # noqa: F401  (imports before the timing)

    tasks, cpu = _task_times(args.duration, [1, 2, 3, 4, 5])
    total = sum(cpu.values())
    old = _old_makespan(tasks, cpu, args.cores) + start_up  # the workers start in parallel
    new = _graph_makespan(tasks, cpu, args.cores, start_up)
    out = {
        "cores": args.cores,
        "tasks_cpu_s": total,
        "by_kind_cpu_s": {
            k: sum(v for key, v in cpu.items() if key[0] == k or key[2:] == (k,))
            for k in ("prepare", "none", "adaptive", "preview-inverse", "oracle")
        },
        "process_start_up_cpu_s": start_up,
        "ideal_s": total / args.cores,
        "one_task_per_load_case_s": old,
        "task_graph_s": new,
        "old_cpu_s": total + args.cores * start_up,
        "new_cpu_s": total + (args.cores - 1) * start_up,
        "load_average_1min": [load0, os.getloadavg()[0]],
    }
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    print(f"table tasks: {total:.1f} s of CPU in all ({args.cores} idle cores: >= {out['ideal_s']:.1f} s)")
    for k, v in out["by_kind_cpu_s"].items():
        print(f"  {k:<16}{v:7.1f} s")
    print(f"process start-up {start_up:.2f} s of CPU each")
    print(f"on {args.cores} idle cores: one task per load case {old:.1f} s, task graph {new:.1f} s")
    print(f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
