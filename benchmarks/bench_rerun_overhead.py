"""Benchmark: the cost of streaming a run to rerun, as a fraction of the run's wall time (target < 20 %).

Each repeat runs the same virtual test (test + reference, the wind field made once beforehand) twice: without a
sink and with the rerun sink saving a headless .rrd (``viz.rerun_sink.make_sink("save", ...)``); the order of the
two alternates between repeats so that warm-up favours neither. Prints one JSON object: the wall times of each
repeat, their medians and the overhead (median with sink / median without - 1), plus the recording's size.

    python benchmarks/bench_rerun_overhead.py [--lc 2] [--duration 380] [--repeats 3] [--compensator adaptive]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lc", type=int, default=2)
    p.add_argument("--duration", type=float, default=380.0, help="full-scale seconds (380: a whole load case)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--compensator", default="adaptive")
    args = p.parse_args(argv)
    os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")

    from rthm_mj.loadcases import load_case
    from rthm_mj.virtual_test import make_wind, run_test
    from viz.rerun_sink import make_sink

    cfg = load_case(args.lc, duration_full_s=args.duration, compensator=args.compensator)
    wind = make_wind(cfg)
    plain, streamed, sizes, sends = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            for with_sink in ((False, True) if k % 2 == 0 else (True, False)):
                sink = make_sink("save", str(Path(tmp) / f"r{k}.rrd")) if with_sink else None
                t0 = time.perf_counter()
                res = run_test(cfg, wind=wind, sink=sink)
                if sink is not None:
                    sink.close()  # the flush is part of the streaming cost
                wall = time.perf_counter() - t0
                if sink is not None:
                    sink.rec.disconnect()
                    sizes.append((Path(tmp) / f"r{k}.rrd").stat().st_size)
                    sends.append(sum(sink.rows_sent.values()))
                    streamed.append(wall)
                else:
                    plain.append(wall)
    med_plain, med_stream = statistics.median(plain), statistics.median(streamed)
    out = {
        "load_case": cfg.name, "compensator": cfg.compensator, "duration_full_s": cfg.duration_full_s,
        "status": res.status, "exchanges_per_run": res.test.n, "repeats": args.repeats,
        "wall_no_sink_s": plain, "wall_rerun_save_s": streamed,
        "median_no_sink_s": med_plain, "median_rerun_save_s": med_stream,
        "overhead_percent": (med_stream / med_plain - 1.0) * 100.0,
        "rows_streamed": sends[0] if sends else 0, "rrd_bytes": sizes[0] if sizes else 0,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
