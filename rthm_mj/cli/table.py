"""``rthm table``: the paper's Tables 6-7 — LC1-LC5 x {none, adaptive} — ours beside the published values, with
the rows of ``preview-inverse`` (the default compensator) and of the oracle bound of the same runs (true future
desired force + exact inverse of the loading system, ``rthm_mj.oracle``), which the paper does not have
(computed by ``rthm_mj.table``)."""

from __future__ import annotations

from rthm_mj.cli._common import in_range_arg, int_in, print_json
from rthm_mj.config import RANGES


def register(sub) -> None:
    p = sub.add_parser(
        "table",
        help="reproduce the paper's Tables 6-7 (LC1-5 x no compensation / adaptive, + preview-inverse, oracle)",
        description="Run LC1-LC5 with no compensation, the adaptive compensator (the paper's two) and "
        "preview-inverse (the default), each with the oracle bound of the preview-inverse run unless --no-oracle "
        "(one shared reference per load case), and print J1, J2, J3 in the paper's layout with the published values "
        "beside ours.",
    )
    p.add_argument(
        "--duration",
        type=in_range_arg("--duration", RANGES["duration_full_s"]),
        default=None,
        help="full-scale seconds per run (default 380)",
    )
    p.add_argument("--lc", type=int_in("--lc", 1, 5), action="append", help="only these load cases (repeatable)")
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write each run's time series, metrics.json and figures into DIR/LC<n>-<compensator>/ and the "
        "comparison figures (reference, no compensation, adaptive on one axes: Figs. 9, 11) into DIR/LC<n>/",
    )
    p.add_argument(
        "--workers",
        type=int_in("--workers", 1, 64),
        default=None,
        help="run the load cases in this many processes (default: the CPUs this process may use, at most one per "
        "load case; the results do not depend on it)",
    )
    p.add_argument(
        "--no-oracle",
        action="store_true",
        help="leave out the oracle bound (true future + exact inverse of the loading system: a pulse response and "
        "two closed-loop runs per load case, ~30 %% of the table's CPU); every other number is the same",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def write_load_case(lc: int, results: dict, out) -> None:
    """Time series, metrics.json and figures of each run of one load case into OUT/LC<n>-<compensator>/, and the
    comparison figures (Figs. 9, 11) into OUT/LC<n>/ (in the worker that ran them)."""
    from rthm_mj.viz.figures import write_comparison_figures, write_run_figures

    for comp, res in results.items():
        write_run_figures(res, res.write(out / f"LC{lc}-{comp}"))
    write_comparison_figures(results, out / f"LC{lc}")


def default_workers(asked: int | None, n_load_cases: int, n_compensators: int = 1) -> int:
    """The --workers given, else the CPUs this process may use (its affinity), at most one per test that can run
    at once (the table's task graph runs a load case's tests side by side once its reference is done)."""
    if asked is not None:
        return asked
    import os

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cpus, n_load_cases * max(1, n_compensators)))


def run(args) -> int:
    """Output folder checked first (exit 2); the exit code is the worst run's (rthm_mj.exitcodes)."""
    import sys

    from rthm_mj.atomic import check_output_dir
    from rthm_mj.errors import computing
    from rthm_mj.exitcodes import code_for_status, worst
    from rthm_mj.loadcases import TABLE5, load_case
    from rthm_mj.table_rows import STRATEGIES
    from rthm_mj.task_graph import start_pool

    check_output_dir(args.out)
    workers = default_workers(args.workers, len(args.lc or TABLE5), len(STRATEGIES))
    # the spawned workers import the simulation (~2 s: rthm_mj.table and what it imports) while this process does
    # (`rthm table --no-oracle` on 2 cores: 17.9 -> 16.8 s and 16.9 -> 16.2 s, medians of two interleaved series
    # of 4; with the oracle no change beyond the noise); compute_table shuts them down, so does a refusal below
    pool = start_pool(workers, ("rthm_mj.table",))
    try:
        from rthm_mj.table import compute_table, format_table
        from rthm_mj.virtual_test import check_duration_for_metrics, check_kaimal_duration

        for lc in args.lc or sorted(TABLE5):  # what each run would refuse, before any runs
            cfg = load_case(lc) if args.duration is None else load_case(lc, duration_full_s=args.duration)
            check_duration_for_metrics(cfg)
            check_kaimal_duration(cfg)
    except BaseException:
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    with computing():
        rows = compute_table(
            args.duration,
            args.lc,
            args.out,
            progress=lambda msg: print(msg, file=sys.stderr),
            workers=workers,
            write=write_load_case,
            oracle=not args.no_oracle,
            pool=pool,
        )
    rc = worst(code_for_status(s["status"]) for by_comp in rows.values() for s in by_comp.values())
    if args.json:
        print_json({"load_cases": {f"LC{lc}": v for lc, v in rows.items()}, "exit_code": rc})
    else:
        print(format_table(rows))
    return rc
