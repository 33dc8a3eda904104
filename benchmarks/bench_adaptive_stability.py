"""Why online ``adaptive`` goes unstable below its predicted critical delay: the loop's stability with the
parameters its estimator actually reaches during a test.

The linear analysis (``rthm stability``) describes ``adaptive`` by the filter of its offline identification, held
(``adapt = false``), and the simulation confirms that prediction for the held compensator. Adapting online, the
RLS loading model and the AR predictor change the filter during the test. This script runs the online compensator
on LC2 (1 % TI, no sensor noise, the tracking interlocks opened: the slow check's configuration) at delays below
the held critical delay, freezes the filter it has reached every second (``linear_filter()`` at that instant), and
prints the spectral radius of the linearised loop through that frozen filter at the run's delay, beside what the
simulation did. The "reached" critical delay is the smallest delay of the grid at which the loop through the
filter reached at ``--at`` seconds is unstable.

    python benchmarks/bench_adaptive_stability.py [--fractions 0.7 0.75 ...] [--at 10]
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from rthm_mj.hybrid import run_loop
from rthm_mj.loadcases import load_case
from rthm_mj.stability import SCALE, _Loop, aero_damping, analyse, sample_rig, spectral_radius
from rthm_mj.stability_loop import feedback_path, loop_matrix
from rthm_mj.virtual_test import (
    _limits,
    identify,
    make_compensator,
    make_physical,
    make_rotor,
    make_tower,
    make_wind,
    n_exchanges,
)


class _Snapshots:
    """A sink that freezes the compensator's linear filter every ``every`` exchanges."""

    def __init__(self, comp, dt: float):
        self.comp, self.dt, self.filters = comp, dt, []

    def chunk(self, run, record, start, stop) -> None:
        self.filters.append((stop * self.dt, self.comp.linear_filter()))


def run_online(cfg, every: int = 100):
    """The test as ``run_test`` runs it, with the compensator at hand: (record, [(t_s, (b, a)), ...])."""
    wind = make_wind(cfg)
    rotor = make_rotor(cfg, wind)
    f0 = rotor.initial_thrust_N / SCALE.factor("force")
    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)
    ident = identify(cfg, phys, f0)
    comp = make_compensator(cfg, ident)
    phys.reset(preload_N=f0)
    comp.reset()
    snaps = _Snapshots(comp, cfg.dt_exchange_s)
    rec = run_loop(
        phys,
        rotor,
        n_exchanges(cfg),
        scale=SCALE,
        compensator=comp,
        sink=snaps,
        sink_every=every,
        initial_force_N=f0,
        limits=_limits(cfg),
    )
    return rec, snaps.filters


def _band_growth(x: np.ndarray, dt: float, lo: float, hi: float) -> float:
    """RMS of x's band [lo, hi] Hz over the last quarter / over the second quarter (as the slow check)."""
    spec = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(x.size, dt)
    spec[(f < lo) | (f > hi)] = 0.0
    b = np.fft.irfft(spec, x.size)
    q = x.size // 4
    return float(np.std(b[3 * q :]) / np.std(b[q : 2 * q]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.7, 0.8, 0.85, 0.9, 0.95, 1.0, 1.1])
    ap.add_argument("--at", type=float, default=10.0, help="model-scale s at which the reached filter is frozen")
    args = ap.parse_args()
    base = load_case(
        2,
        ti_percent=1.0,
        force_noise_N=0.0,
        disp_noise_m=0.0,
        compensator="adaptive",
        tracking_limit_N=5.0,
        error_rms_limit_N=1000.0,
        oscillation_limit_N=1000.0,
    )
    held = base.replace(compensator_params={"adapt": False})
    rep = analyse(held, ["adaptive"]).compensators["adaptive"]
    crit, f1 = rep.critical_delay_s, rep.tower_mode_hz
    print(f"LC2, adaptive: predicted critical delay with the offline parameters held: {crit * 1e3:.1f} ms")
    aero = aero_damping(base)
    c = aero.dT_dV_N_per_mps / SCALE.factor("damping")
    loop = _Loop(base, c, aero.thrust_N / SCALE.factor("force"))
    dt = base.dt_exchange_s
    print(f"{'delay':>8} {'x crit':>7} {'held |z|':>9} {'|z| reached at t = 1, 2, 5, 10, 20, 30 s':>44}  simulation")
    reached_crit = None
    for frac in args.fractions:
        tau = round(frac * crit / 0.0005) * 0.0005
        cfg = base.replace(transport_delay_s=tau)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            rec, filters = run_online(cfg)
            rho_held = spectral_radius(loop.matrix("adaptive", tau))
        sampled = sample_rig(loop.rig, dt, tau)

        by_t = {
            round(t, 6): spectral_radius(loop_matrix(sampled, feedback_path(f, c, loop.sensors, dt)))
            for t, f in filters
        }
        shown = [by_t.get(float(t)) for t in (1, 2, 5, 10, 20, 30)]
        cells = " ".join("     -" if r is None else f"{r:.4f}" for r in shown)
        at = by_t.get(float(args.at))
        if reached_crit is None and at is not None and at >= 1.0:
            reached_crit = tau
        growth = _band_growth(rec["MdlTTDspFA_[m]"], dt, 0.85 * f1, 1.15 * f1) if rec.n > 400 else float("nan")
        status = rec.status if not rec.completed else f"completed, tower-mode growth {growth:.2f}"
        print(f"{tau * 1e3:6.1f}ms {frac:7.2f} {rho_held:9.4f} {cells:>44}  {status}")
    if reached_crit is None:
        print(f"the filter reached at {args.at:g} s keeps the loop stable at every delay of the grid")
    else:
        print(f"critical delay with the filter reached at {args.at:g} s: {reached_crit * 1e3:.1f} ms (grid)")


if __name__ == "__main__":
    main()
