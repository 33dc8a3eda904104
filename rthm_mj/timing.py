"""Where the time of a run's loop goes: the per-exchange compute times a run records, summarised.

``StepWall_[s]`` (channel) is one exchange of the loop from the rotor step to the recorded sensors;
``arrays["aero_wall_s"]`` the rotor step alone, ``arrays["physics_wall_s"]`` the rig's exchange alone (MuJoCo's
substeps and the sensor read-out). Wall-clock seconds of this machine, not model or full-scale time.
"""

from __future__ import annotations

import numpy as np


def loop_timing(record) -> dict:
    """{exchange_median_ms, exchange_p99_ms, exchange_max_ms, aero_step_median_us, physics_exchange_median_us,
    loop_s, real_time_factor} of one run record (``None`` for what it did not record). The maximum is the one
    exchange a hard real-time link must also fit (a lab loop misses its deadline on it, not on the p99)."""
    step = np.asarray(record.channels.get("StepWall_[s]", ()), dtype=float)
    step = step[np.isfinite(step)]

    def med(key, scale):
        x = np.asarray(record.arrays.get(key, ()), dtype=float)
        x = x[np.isfinite(x)]
        return float(np.median(x) * scale) if x.size else None

    out = {
        "exchange_median_ms": float(np.median(step) * 1e3) if step.size else None,
        "exchange_p99_ms": float(np.percentile(step, 99) * 1e3) if step.size else None,
        "exchange_max_ms": float(np.max(step) * 1e3) if step.size else None,
        "aero_step_median_us": med("aero_wall_s", 1e6),
        "physics_exchange_median_us": med("physics_wall_s", 1e6),
        "loop_s": float(np.sum(step)) if step.size else None,
        "real_time_factor": None,
    }
    t = record.channels.get("Time_[s]")
    if step.size and t is not None and len(t) and np.sum(step) > 0:
        out["real_time_factor"] = float(t[-1] / np.sum(step))  # model time / wall time of the loop
    return out
