"""The least a full LC2 test + reference can cost on this machine with today's numerics, from its irreducible parts.

Issue 12's one-core targets (LC2 <= 1.5 s, real-time factor >= 50, one exchange p99 <= 0.5 ms) are held against
what the run cannot avoid while its results stay those of the MuJoCo rig at its 0.5 ms step (a 1 ms step moves J
by up to 1.1 pp: ``bench_physics_step.py``) and of the BEM at its tolerance:

- the rig's physics: MuJoCo's own C step of the test rig, ``mj_step(m, d, 20)`` per exchange with the sensor and
  constraint stages skipped and MuJoCo's stage timers paused as the loop does, and no Python around it, times the
  exchanges the rig runs (the test, and the identification records the default compensator needs: sine,
  multisine, PRBS);
- the rotor: the compiled warm BEM step alone (``aero.step_jit``'s kernel, called with the arguments a real LC2
  step passes it, no Python wrapper) times the solves the run needs (the test's rotor, the reference's rotor and
  the default compensator's look-ahead: one each an exchange);
- the wind field (``make_wind``, already compiled).

Their sum is a lower bound on the run (everything else — the compensator, the recording, the metrics, the
reference's linear tower, the Python around each call — only adds), and physics + 2 solves (test rotor +
look-ahead) a lower bound on one exchange of the default's test loop. One core (pinned), medians. Last, what the
two halves of an exchange cost each other when they alternate on one core (``interleaving_us``).

    python benchmarks/bench_floor.py [--cpu 0] [--repeats 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time


def physics_exchange_s(cfg, repeats: int, n: int = 2000) -> float:
    """Median (over ``repeats`` blocks of ``n``) of one exchange of MuJoCo's C step on the test rig."""
    import mujoco

    from rthm_mj.tower import mj_timers
    from rthm_mj.virtual_test import make_physical, make_tower

    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=False)
    phys.reset(preload_N=1.0)
    m, d = phys.model, phys.data
    m.opt.disableflags |= phys.substep_disableflags  # as PhysicalSubstructure.advance does over the substeps
    blocks = []
    clock = mj_timers.pause()  # and with MuJoCo's stage timers paused, as it pauses them
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            for k in range(n):
                d.ctrl[0] = 1.0 + 0.1 * math.sin(0.05 * k)
                mujoco.mj_step(m, d, phys.n_substeps)
            blocks.append((time.perf_counter() - t0) / n)
    finally:
        mj_timers.resume(clock)
    return statistics.median(blocks)


def bem_solve_s(cfg, wind, repeats: int) -> float:
    """Median time of the compiled rotor step's kernel alone, on the arguments of successive real LC2 steps."""
    import numpy as np

    from rthm_mj.aero import step_jit
    from rthm_mj.virtual_test import make_rotor

    sub = make_rotor(cfg, wind)
    if sub._compiled is None:
        raise SystemExit("the compiled rotor step is off (numba missing or RTHM_MJ_NUMBA=0): no floor to measure")
    calls = []
    kernel = step_jit.step_loads

    def own(a):  # the per-step inputs and the warm start copied; the wind's data and the constants shared
        return a.copy() if isinstance(a, np.ndarray) and a.flags.writeable and a.size < 10_000 else a

    def capture(*args):
        calls.append(tuple(own(a) for a in args))
        return kernel(*args)

    step_jit.step_loads = capture
    try:
        for i in range(400):
            sub.step(0.05 * math.sin(0.3 * i))
    finally:
        step_jit.step_loads = kernel
    calls = calls[100:]  # past the start-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for args in calls:
            kernel(*args)
        times.append((time.perf_counter() - t0) / len(calls))
    return statistics.median(times)


def interleaving_us(cfg, wind, n: int = 3000) -> dict:
    """What sharing the core costs: the rig's exchange (``advance``, through Python) and the rotor's step
    (``AeroSubstructure.step``), each in a loop of its own and then alternating as the hybrid loop runs them
    (medians, us). The difference is what each loses to the other's use of the caches and branch predictors,
    with no other Python between them."""
    from rthm_mj.virtual_test import make_physical, make_rotor, make_tower

    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)
    phys.reset(preload_N=1.0)
    sub = make_rotor(cfg, wind)

    def run(rig: bool, rotor: bool) -> tuple[float, float]:
        tp, ta = [], []
        for k in range(n):
            if rotor:
                t0 = time.perf_counter()
                sub.step(0.01 * math.sin(0.1 * k))
                ta.append(time.perf_counter() - t0)
            if rig:
                phys.set_command(1.0 + 0.1 * math.sin(0.05 * k))
                t0 = time.perf_counter()
                phys.advance()
                tp.append(time.perf_counter() - t0)
        return (statistics.median(tp) * 1e6 if tp else math.nan), (statistics.median(ta) * 1e6 if ta else math.nan)

    alone_p, _ = run(True, False)
    _, alone_a = run(False, True)
    both_p, both_a = run(True, True)
    return {
        "rig_alone_us": alone_p,
        "rotor_alone_us": alone_a,
        "rig_interleaved_us": both_p,
        "rotor_interleaved_us": both_a,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cpu", type=int, default=0)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    os.sched_setaffinity(0, {args.cpu})
    from rthm_mj.loadcases import load_case
    from rthm_mj.virtual_test import identify_test_rig, make_wind, n_exchanges

    cfg = load_case(2)
    make_wind(load_case(2, duration_full_s=20.0))  # compile / load the kernels
    winds = []
    for _ in range(args.repeats):
        c0 = time.process_time()
        wind = make_wind(cfg)
        winds.append(time.process_time() - c0)
    ident = identify_test_rig(cfg, wind, broadband=True)
    n_test = n_exchanges(cfg)
    n_ident = sum(x.size for x in (ident.sine_command, ident.command, ident.prbs_command) if x is not None)
    phys = physics_exchange_s(cfg, args.repeats)
    bem = bem_solve_s(cfg, wind, args.repeats)
    wind_s = statistics.median(winds)
    shared = interleaving_us(cfg, wind)
    out = {
        "physics_exchange_us": phys * 1e6,
        "bem_solve_us": bem * 1e6,
        "wind_field_s": wind_s,
        "test_exchanges": n_test,
        "identification_exchanges": n_ident,
        "rotor_solves": 3 * n_test,
        "lc2_floor_s": phys * (n_test + n_ident) + bem * 3 * n_test + wind_s,
        "exchange_floor_ms": (phys + 2 * bem) * 1e3,
        **shared,
    }
    model_s = n_test * cfg.dt_exchange_s
    out["real_time_factor_ceiling"] = model_s / (n_test * (phys + 2 * bem))
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(
        f"physics (MuJoCo's C step, 20 substeps) {out['physics_exchange_us']:.1f} us an exchange x "
        f"({n_test} test + {n_ident} identification) = {phys * (n_test + n_ident):.2f} s"
    )
    print(
        f"rotor (compiled BEM step alone) {out['bem_solve_us']:.1f} us a solve x {3 * n_test} = "
        f"{bem * 3 * n_test:.2f} s"
    )
    print(f"wind field {wind_s:.2f} s CPU")
    print(f"LC2 test + reference floor {out['lc2_floor_s']:.2f} s (target 1.5 s)")
    print(
        f"one exchange of the default's test loop >= {out['exchange_floor_ms']:.3f} ms (physics + 2 solves): "
        f"real-time factor <= {out['real_time_factor_ceiling']:.0f} (target 50)"
    )
    print(
        f"sharing the core: the rig's exchange {shared['rig_alone_us']:.1f} us alone, "
        f"{shared['rig_interleaved_us']:.1f} us alternating with the rotor's step; the rotor's step "
        f"{shared['rotor_alone_us']:.1f} us alone, {shared['rotor_interleaved_us']:.1f} us alternating"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
