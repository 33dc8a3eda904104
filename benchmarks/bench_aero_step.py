"""Benchmark: median wall time of one ``AeroSubstructure.step`` (NREL 5 MW, 3 blades x 19 nodes, full-scale step
0.01 s x sqrt(90)), in steady sheared wind and, when ``aero.wind`` is available, in a 13 x 13 Kaimal field.

    python benchmarks/bench_aero_step.py [--steps N] [--wind U]

Prints one JSON object: median and 90th percentile per step (ms), residual evaluations per step.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from aero.substructure import AeroSubstructure
from aero.turbine import load_turbine


def _time(sub, n):
    dts = np.empty(n)
    v = 0.0
    for k in range(n):
        v = 0.02 * math.sin(0.05 * k)          # a small moving tower top, as in the hybrid loop
        t0 = time.perf_counter()
        sub.step(v)
        dts[k] = time.perf_counter() - t0
    return dts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--wind", type=float, default=11.4)
    args = ap.parse_args()
    turbine = load_turbine()
    dt = 0.01 * math.sqrt(90.0)
    out = {"elements": turbine.n_blades * turbine.n_nodes, "dt_s": dt, "steps": args.steps, "wind_mps": args.wind}
    try:
        from aero.wind import SteadyWind, kaimal_field
    except ImportError:  # pragma: no cover
        SteadyWind = kaimal_field = None
    cases = {}
    if SteadyWind is not None:
        cases["steady_shear0.2"] = SteadyWind(args.wind, shear_exponent=0.2)
        cases["kaimal_13x13_ti10"] = kaimal_field(args.wind, 10.0, math.ceil(args.steps * dt / 0.05 + 10) * 0.05,
                                                  0.05, seed=1)
    for name, wind in cases.items():
        sub = AeroSubstructure(turbine, wind, dt)
        _time(sub, 50)                          # warm-up
        sub.reset()
        evals0 = sub.rotor.n_residual_evals
        dts = _time(sub, args.steps)
        out[name] = {"median_ms": float(np.median(dts) * 1e3), "p90_ms": float(np.percentile(dts, 90) * 1e3),
                     "residual_evals_per_step": (sub.rotor.n_residual_evals - evals0) / args.steps}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
