"""Benchmark of the tower model: tuning and build time, cost of one exchange, loop delay computed and measured.

Run: ``python benchmarks/bench_tower.py`` (prints one JSON object; model scale, wall-clock seconds on this machine).
"""

from __future__ import annotations

import json
import time

from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.loading import loop_delay, measure_loop_delay
from rthm_mj.tower.params import LoadingParams, TowerParams
from rthm_mj.tower.tune import tune_tower


def _time(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> dict:
    out: dict = {}
    for n in (5, 10, 20):
        t = TowerParams(segments=n)

        def tune(t=t):
            tune_tower.cache_clear()
            tune_tower(t)

        out[f"tune_s_N{n}"] = _time(tune)
        out[f"build_attached_s_N{n}"] = _time(lambda t=t: build_tower(t, LoadingParams()))
        for name, loading in (("attached", LoadingParams()), ("alone", None)):
            p = PhysicalSubstructure(build_tower(t, loading), 0.01)
            step = p.set_command if loading is not None else p.apply_ideal_force
            n_ex = 2000

            def run(p=p, step=step, n_ex=n_ex):
                p.reset(preload_N=0.5)
                for _ in range(n_ex):
                    step(0.5)
                    p.advance()
                    p.read()

            out[f"exchange_ms_{name}_N{n}"] = 1e3 * _time(run, 1) / n_ex
    tm = build_tower(TowerParams(), LoadingParams())
    ld = loop_delay(tm)
    out["loop_delay_computed_ms"] = 1e3 * ld.total_s
    out["loop_gain_computed"] = ld.gain
    for dt in (None, 0.01):
        md = measure_loop_delay(tm, dt_exchange=dt)
        key = "physics_step" if dt is None else "exchange_10ms"
        out[f"loop_delay_measured_ms_{key}"] = 1e3 * md.delay_s
        out[f"loop_gain_measured_{key}"] = md.gain
    return out


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
