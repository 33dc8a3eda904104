"""What the identification before a test costs, record by record, on the LC2 test rig (one core, CPU time).

The records of ``rthm_mj.identify.identify_loading_system``: the delay test's sine (``sine_s``), the multisine for
the adaptive compensators' start (``identification_s``) and, for the compensators that fit a loading-system model
(preview-inverse, the default), one period of the PRBS (``prbs_order``). Each is driven exchange by exchange on
the rig with its loading hardware (0.5 ms physics, 20 steps an exchange), as ``virtual_test.run_test`` does.

    python benchmarks/bench_identification.py [--lc 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lc", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)

    from rthm_mj.compensation.loading_fit import mls
    from rthm_mj.identify import _drive, multisine
    from rthm_mj.loadcases import load_case
    from rthm_mj.virtual_test import SCALE, make_physical, make_rotor, make_tower, make_wind

    cfg = load_case(args.lc)
    f0 = make_rotor(cfg, make_wind(cfg)).initial_thrust_N / SCALE.factor("force")  # the preload, model scale
    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)
    dt = phys.dt_exchange
    records = {
        "sine (delay test, 5 s)": f0 + 0.4 * np.sin(2 * np.pi * 2.0 * np.arange(int(round(5.0 / dt))) * dt),
        f"multisine ({cfg.identification_s:g} s)": f0
        + multisine(int(round(cfg.identification_s / dt)), dt, 0.2, 12.0, 0.2, cfg.seed),
        f"PRBS (order {cfg.prbs_order})": f0 + cfg.prbs_amplitude_N * mls(cfg.prbs_order, seed=cfg.seed + 1),
    }
    total = 0.0
    print(f"LC{args.lc} test rig: {phys.n_substeps} physics steps of {phys.dt_physics * 1e3:g} ms per exchange")
    for name, cmd in records.items():
        cpu = []
        for _ in range(args.repeats):
            phys.reset(preload_N=f0)
            c0 = time.process_time()
            _drive(phys, cmd)
            cpu.append(time.process_time() - c0)
        med = statistics.median(cpu)
        total += med
        print(f"{name:<28} {cmd.size:5d} exchanges  {med:.3f} s CPU  ({med / cmd.size * 1e6:.0f} us an exchange)")
    print(f"all three {total:.3f} s CPU (the PRBS is taken only for compensators that fit a model: preview-inverse)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
