"""Where the time of one ``rthm run --lc N --out DIR`` goes: the phases the command runs, in its order, in one process.

    python benchmarks/bench_cli_run.py [--lc 2] [--no-oracle] [--figure-repeats 3] [--json]

Phases (CPU time of this process, wall beside it; pin it to one CPU with ``taskset -c 0`` for comparable numbers):
``imports`` (``rthm_mj.cli`` with its parser and what ``rthm run`` imports before computing), ``test_reference``
(``run_test``: identification, test, reference), ``diagnostics`` (``attach_diagnostics``: tracking, error split,
oracle), ``write`` (``HybridTestResult.write``: time series, .outb/.out, metrics.json, marker) and ``figures``
(the run's and the diagnostics' PNG figures; the first time includes importing matplotlib, ``figures_again`` is
the median of ``--figure-repeats`` further writes).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time


class _Clock:
    def __init__(self):
        self.phases: dict[str, dict[str, float]] = {}

    def phase(self, name: str):
        clock = self

        class _Timed:
            def __enter__(self):
                self.c, self.w = time.process_time(), time.perf_counter()

            def __exit__(self, *exc):
                clock.phases[name] = {"cpu_s": time.process_time() - self.c, "wall_s": time.perf_counter() - self.w}

        return _Timed()


def _figures(result, out: str) -> None:
    from rthm_mj.viz.diagnostics_figures import write_diagnostics_figures
    from rthm_mj.viz.figures import write_run_figures

    written = {**write_run_figures(result, out), **write_diagnostics_figures(result, out)}
    if len(written) < 7:
        raise SystemExit(f"only {len(written)} figures written: {sorted(written)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lc", type=int, default=2)
    ap.add_argument("--no-oracle", action="store_true")
    ap.add_argument("--figure-repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    clock = _Clock()
    with clock.phase("imports"):
        from rthm_mj.cli import build_parser
        from rthm_mj.oracle import attach_diagnostics
        from rthm_mj.virtual_test import run_test

        build_parser()
    from rthm_mj.loadcases import load_case

    cfg = load_case(args.lc)
    with clock.phase("test_reference"):
        result = run_test(cfg)
    with clock.phase("diagnostics"):
        attach_diagnostics(result, cfg, oracle=not args.no_oracle)
    with tempfile.TemporaryDirectory() as out:
        with clock.phase("write"):
            result.write(out)
        with clock.phase("figures"):
            _figures(result, out)
        again = []
        for _ in range(args.figure_repeats):
            c = time.process_time(), time.perf_counter()
            _figures(result, out)
            again.append((time.process_time() - c[0], time.perf_counter() - c[1]))
    if again:
        clock.phases["figures_again"] = {
            "cpu_s": statistics.median(a[0] for a in again),
            "wall_s": statistics.median(a[1] for a in again),
        }
    total = {k: sum(p[k] for n, p in clock.phases.items() if n != "figures_again") for k in ("cpu_s", "wall_s")}
    if args.json:
        print(json.dumps({"load_case": args.lc, "phases": clock.phases, "total": total}, indent=1))
    else:
        for name, p in {**clock.phases, "total": total}.items():
            print(f"{name:<16}{p['cpu_s']:8.3f} s CPU{p['wall_s']:8.3f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
