"""AeroSubstructure in time: rotational sampling shows in the thrust spectrum (3P, 6P; 1P only with turbulence),
the hub velocity is subtracted, bad input is refused, runs are deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from rthm_mj.aero.substructure import AeroSubstructure

DT = 0.01 * math.sqrt(90.0)  # full-scale step of the 100 Hz model-scale exchange


def _steady(u, shear=0.2):
    from rthm_mj.aero.wind import SteadyWind

    return SteadyWind(u, shear_exponent=shear)


def _line(f, p, f0):
    """PSD at the frequency bin nearest f0."""
    return p[np.argmin(np.abs(f - f0))]


def _thrust_psd(sub, n):
    x = np.array([sub.step(0.0).thrust_N for _ in range(n)])
    return welch(x - x.mean(), fs=1.0 / DT, nperseg=1024)


def test_sheared_steady_wind_gives_3p_and_6p_but_no_1p(turbine):
    rpm = 12.1
    sub = AeroSubstructure(turbine, _steady(11.4, 0.2), DT, fixed_rpm=rpm)
    f, p = _thrust_psd(sub, 4096)
    f1 = rpm / 60.0
    p1, p3, p6 = _line(f, p, f1), _line(f, p, 3 * f1), _line(f, p, 6 * f1)
    floor = np.median(p)
    # three identical blades in a steady field: only multiples of 3P exist; shear makes 3P strong
    assert p3 > 1e4 * floor and p6 > 1e2 * floor
    assert p1 < 1e-4 * p3


def test_turbulence_adds_1p_through_rotational_sampling(turbine):
    from rthm_mj.aero.wind import kaimal_field

    field = kaimal_field(11.4, 10.0, 400.0, 0.1, seed=7, ny=15, nz=15, grid_width_m=150.0, grid_height_m=150.0)
    sub = AeroSubstructure(turbine, field, DT, fixed_rpm=12.1)
    f, p = _thrust_psd(sub, 4096)
    ref = AeroSubstructure(turbine, _steady(11.4, 0.2), DT, fixed_rpm=12.1)
    fs, ps = _thrust_psd(ref, 4096)
    f1 = 12.1 / 60.0
    assert _line(f, p, f1) > 1e3 * _line(fs, ps, f1)  # 1P appears with turbulence
    assert _line(f, p, 3 * f1) > _line(f, p, 3 * f1 * 1.25)  # 3P stands out of its neighbourhood


def test_hub_velocity_is_subtracted(turbine):
    sub = AeroSubstructure(turbine, _steady(11.4, 0.0), DT, fixed_rpm=12.1)
    base = sub.step(0.0).thrust_N
    sub.reset()
    moving = sub.step(0.5).thrust_N  # tower top moving downwind: less relative wind, less thrust
    sub.reset()
    back = sub.step(-0.5).thrust_N
    assert moving < base < back
    # equal to the steady rotor in 10.9 m/s wind at the same state
    from rthm_mj.aero.bem import rotor_loads

    ld = rotor_loads(turbine, 11.4, 12.1, sub.initial.pitch_deg, hub_velocity_mps=0.5, n_azimuth=1)
    assert moving == pytest.approx(ld.thrust_N, rel=1e-9)


def test_initial_thrust_and_reset_determinism(turbine):
    sub = AeroSubstructure(turbine, _steady(18.0), DT)
    first = sub.step(0.0)
    assert sub.initial_thrust_N == pytest.approx(first.thrust_N, rel=1e-12)
    run1 = [sub.step(0.01 * np.sin(0.3 * k)).thrust_N for k in range(200)]
    sub.reset()
    sub.step(0.0)
    run2 = [sub.step(0.01 * np.sin(0.3 * k)).thrust_N for k in range(200)]
    assert run1 == run2


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 1e3])
def test_bad_hub_velocity_is_refused(turbine, bad):
    sub = AeroSubstructure(turbine, _steady(11.4), DT)
    with pytest.raises(ValueError, match="hub_velocity_mps"):
        sub.step(bad)


class _Uniform:
    """A uniform wind of ``u`` m/s after t = 0.5 s (8 m/s before: the operating point of the start)."""

    mean_mps, hub_height_m = 8.0, 90.0

    def __init__(self, u):
        self.u = u

    def hub_u(self, t):
        return self.u if t > 0.5 else 8.0

    def u_at(self, t, y, z, x_m=None):
        return np.full(np.shape(y), self.u if t > 0.5 else 8.0)


def test_reversed_wind_gives_finite_reversed_thrust(turbine):
    # Negative instantaneous wind is physical at high TI (issue #10 case 1): the BEM gives reversed-inflow elements
    # no induction (momentum theory does not apply), so the loads stay finite, and a wind blowing from behind
    # pushes the rotor upwind: the thrust turns negative and grows with the reversed speed.
    thrust = {}
    for u in (0.5, -1.0, -5.0):
        sub = AeroSubstructure(turbine, _Uniform(u), DT)
        for _ in range(20):
            a = sub.step(0.0)
        assert all(np.isfinite((a.thrust_N, a.torque_Nm, a.rotor_speed_rpm)))
        thrust[u] = a.thrust_N
    assert thrust[-5.0] < thrust[-1.0] < 0.0 < thrust[0.5]


def test_bad_wind_is_refused(turbine):
    class NaNWind(_Uniform):
        def u_at(self, t, y, z, x_m=None):
            return np.full(np.shape(y), np.nan if t > 0.5 else 8.0)

    sub = AeroSubstructure(turbine, NaNWind(8.0), DT)
    with pytest.raises(ValueError, match="non-finite"):
        for _ in range(20):
            sub.step(0.0)
    with pytest.raises(ValueError, match="dt_s"):
        AeroSubstructure(turbine, _steady(8.0), -0.1)
    with pytest.raises(ValueError, match="fixed_rpm"):
        AeroSubstructure(turbine, _steady(8.0), DT, fixed_rpm=-3.0)
