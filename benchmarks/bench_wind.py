"""Benchmark of the wind package: generating the default 13 x 13 x 380 s Kaimal field, sampling it, .bts I/O.

Prints the median (and min/max) wall time over --repeat runs of
  - kaimal_field(11.4 m/s, 17 %, 380 s, dt 0.05 s, 13 x 13 grid)  (the paper's LC2),
  - write_bts and read_bts of that field,
  - one u_at call for 3 blades x 19 elements at rotating positions (what the rotor does every ~0.095 s),
  - one hub_u call.
Pin to one core for a single-core number:  taskset -c 0 python benchmarks/bench_wind.py [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

import numpy as np


def _times(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _per_call(fn, calls: int, repeat: int) -> list[float]:
    return [t / calls for t in _times(lambda: [fn(i) for i in range(calls)], repeat)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)

    from aero.wind import kaimal_field, read_bts, write_bts

    gen = _times(lambda: kaimal_field(11.4, 17.0, 380.0, 0.05, 1), args.repeat)
    field = kaimal_field(11.4, 17.0, 380.0, 0.05, 1)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "lc2.bts")
        wr = _times(lambda: write_bts(field, path), args.repeat)
        rd = _times(lambda: read_bts(path), args.repeat)
        size = os.path.getsize(path)

    # 3 blades x 19 elements, radius 2.8..61.6 m, rotating at 12.1 rpm, sampled every 0.095 s.
    r = np.linspace(2.8, 61.6, 19)
    az0 = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])[:, None]
    omega = 12.1 * 2 * np.pi / 60

    def sample(i):
        t = 0.095 * i
        az = az0 + omega * t
        return field.u_at(t, -r * np.sin(az), 90.0 + r * np.cos(az))

    ua = _per_call(sample, 2000, args.repeat)
    hu = _per_call(lambda i: field.hub_u(0.095 * i), 2000, args.repeat)

    def stats(ts, unit, scale):
        return {f"median_{unit}": statistics.median(ts) * scale, f"min_{unit}": min(ts) * scale,
                f"max_{unit}": max(ts) * scale}

    res = {
        "kaimal_field_13x13x380s_dt0.05": stats(gen, "s", 1.0),
        "write_bts": stats(wr, "s", 1.0),
        "read_bts": stats(rd, "s", 1.0),
        "bts_size_bytes": size,
        "u_at_57_points": stats(ua, "us", 1e6),
        "hub_u": stats(hu, "us", 1e6),
        "repeat": args.repeat,
    }
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            if isinstance(v, dict):
                print(f"{k:34s} " + "  ".join(f"{a} {b:.4g}" for a, b in v.items()))
            else:
                print(f"{k:34s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
