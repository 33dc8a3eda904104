"""The hybrid loop's own cost per exchange: ``run_loop`` with a rig, a rotor and a compensator that compute nothing
(what is left is the loop: timing, the channel writes, the energy meter, the safety checks and interlocks).

    python benchmarks/bench_loop_overhead.py [--exchanges 20000] [--repeats 5]

Prints the median CPU time per exchange (us) for the reference (ideal loading) and the test (a compensator with
three estimates). Measured (README Performance): about 7 us, 2-3 % of a real exchange (~0.25 ms).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from rthm_mj.aero.substructure import AeroSample
from rthm_mj.hybrid import run_loop
from rthm_mj.physical import Sensors
from rthm_mj.scaling import FROUDE_90


class _Rig:
    dt_exchange = 0.01
    body_names = ()

    def __init__(self):
        self.t, self.f = 0.0, 1.0
        self._s = Sensors(0.0, 1.0, 1e-4, 1e-3, 0.0, 2.0)

    def read(self):
        return self._s

    def set_command(self, force_N):
        self.f = force_N

    def apply_ideal_force(self, force_N):
        self.f = force_N

    def advance(self):
        self.t += 0.01
        self._s = Sensors(self.t, self.f, 1e-4, 1e-3, 0.0, 2.0)  # one sample per exchange, as the real rig


class _Rotor:
    _a = AeroSample(
        thrust_N=7e5,
        torque_Nm=4e6,
        power_W=5e6,
        rotor_speed_rpm=12.0,
        pitch_deg=0.0,
        hub_wind_mps=11.4,
        gen_torque_Nm=4e4,
        time_s=0.0,
    )

    def step(self, hub_velocity_mps):
        return self._a


class _Compensator:
    estimates = {"a": 1.0, "b": 2.0, "tau": 0.01}

    def command(self, desired_next, measured):
        return desired_next


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--exchanges", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    n = args.exchanges
    for label, comp in (("reference (ideal loading)", None), ("test (compensator)", _Compensator())):
        per = []
        for _ in range(args.repeats):
            c0 = time.process_time()
            rec = run_loop(_Rig(), _Rotor(), n, scale=FROUDE_90, compensator=comp)
            per.append((time.process_time() - c0) / n * 1e6)
        if rec.status != "completed":
            print(f"{label}: {rec.status}", file=sys.stderr)
            return 4
        print(f"{label}: loop overhead {statistics.median(per):.2f} us per exchange (median of {args.repeats})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
