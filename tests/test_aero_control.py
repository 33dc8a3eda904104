"""Baseline controller (Jonkman 2009 ch. 7 / DISCON) and rigid drivetrain: closed-form checks of the laws,
limits and filter, and the closed loop settling onto the operating curve after a wind step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rthm_mj.aero.controller import BaselineController, ControllerParams, torque_law_Nm, torque_region
from rthm_mj.aero.drivetrain import DrivetrainParams, RigidDrivetrain
from rthm_mj.aero.operating_point import operating_point
from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.turbine import load_turbine

P = ControllerParams()


def test_torque_law_is_continuous_and_region3_is_constant_power():
    # region 1.5 meets region 2 at VS_Rgn2Sp, region 2 meets 2.5 at VS_TrGnSp, 2.5 meets 3 at VS_RtGnSp
    w2, wt, wr = P.vs_rgn2_gen_speed_rad_s, P.transition_gen_speed_rad_s, P.vs_rated_gen_speed_rad_s
    for w in (w2, wt):
        assert torque_law_Nm(P, w - 1e-9, 0.0) == pytest.approx(torque_law_Nm(P, w + 1e-9, 0.0), rel=1e-6)
    assert torque_law_Nm(P, wr - 1e-9, 0.0) == pytest.approx(P.vs_rated_power_W / wr, rel=1e-6)
    assert torque_law_Nm(P, P.vs_cutin_gen_speed_rad_s, 0.0) == 0.0
    for w in (122.0, 125.0):
        assert torque_law_Nm(P, w, 0.1) * w == pytest.approx(P.vs_rated_power_W, rel=1e-12)
    # Jonkman 2009 ch. 7: rated generator torque 43 093.55 N m at 1173.7 rpm
    assert P.vs_rated_power_W / P.pc_ref_gen_speed_rad_s == pytest.approx(43093.55, rel=1e-5)
    assert P.vs_rgn2_k_Nm_per_rad2_s2 * wt**2 == pytest.approx(P.slope25_Nm_s * (wt - P.sync_gen_speed_rad_s))


def test_speed_filter_is_first_order_with_the_0p25_hz_corner():
    dt = 0.001
    c = BaselineController(P, dt, pitch_control=False)
    c.reset(100.0, 0.0)
    n = int(round(1.0 / P.corner_freq_rad_s / dt))  # one time constant
    for _ in range(n):
        c.step(110.0)
    assert c.gen_speed_filt_rad_s == pytest.approx(110.0 - 10.0 * math.exp(-1.0), rel=1e-4)


def test_pitch_rate_and_torque_rate_limits_and_anti_windup():
    dt = 0.1
    c = BaselineController(P, dt)
    c.reset(P.pc_ref_gen_speed_rad_s, 0.0, 40000.0)
    pitches = []
    for _ in range(40):
        _, pitch = c.step(P.pc_ref_gen_speed_rad_s * 1.5)  # large overspeed: the pitch ramps at the rate limit
        pitches.append(pitch)
    steps = np.diff([0.0] + pitches)
    assert np.max(steps) <= P.pc_max_rate_rad_s * dt * (1 + 1e-12)
    assert steps[0] == pytest.approx(P.pc_max_rate_rad_s * dt)
    assert abs(c.gen_torque_Nm - 40000.0) <= P.vs_max_torque_rate_Nm_s * dt * 40 + 1e-9
    # long underspeed: the integrator stays clamped at the minimum pitch, so recovery is immediate
    c.reset(P.pc_ref_gen_speed_rad_s, 0.1)
    for _ in range(2000):
        c.step(0.8 * P.pc_ref_gen_speed_rad_s)
    assert c.pitch_rad == P.pc_min_pitch_rad
    gk = 1.0
    assert c.int_speed_err == pytest.approx(P.pc_min_pitch_rad / (gk * P.pc_ki))
    n = 0
    while c.gen_speed_filt_rad_s <= P.pc_ref_gen_speed_rad_s:
        _, pitch = c.step(1.2 * P.pc_ref_gen_speed_rad_s)
        n += 1
    # the first step with a positive (filtered) speed error already pitches: no wound-up integral to unwind
    # (without the clamp the integral would hold 2000 steps x 0.1 s x -24.6 rad/s of error)
    assert pitch > 0.0 and n < 20


def test_rigid_drivetrain_inertia_and_ramp():
    d = DrivetrainParams()
    # J = J_rotor + N^2 J_gen with the TOML constants (38 677 041 + 97^2 x 534.116 kg m^2)
    assert d.total_inertia_kg_m2 == pytest.approx(38677041.0 + 97.0**2 * 534.116, rel=1e-12)
    dt = RigidDrivetrain(d, 1.0)
    for _ in range(100):
        dt.step(1e6, 0.0, 0.01)  # constant net torque: omega = omega0 + Q t / J
    assert dt.omega_rad_s == pytest.approx(1.0 + 1e6 * 1.0 / d.total_inertia_kg_m2, rel=1e-12)


def _wind(mean, shear=0.0, step=None):
    from rthm_mj.aero.wind import SteadyWind, StepWind

    if step is None:
        return SteadyWind(mean, shear_exponent=shear)
    return StepWind(mean, step[1], step[0], shear_exponent=shear)


@pytest.mark.parametrize("u0, u1, t_end", [(14.0, 18.0, 120.0), (7.0, 9.0, 300.0)])
def test_closed_loop_settles_onto_operating_curve_after_a_wind_step(u0, u1, t_end):
    t = load_turbine()
    dt = 0.01 * math.sqrt(90.0)  # the hybrid loop's full-scale step
    sub = AeroSubstructure(t, _wind(u0, step=(5.0, u1)), dt)
    n = int(t_end / dt)
    out = [sub.step(0.0) for _ in range(n)]
    op = operating_point(t, u1)
    last = out[-int(10.0 / dt) :]  # the last 10 s
    rpm = np.mean([s.rotor_speed_rpm for s in last])
    pitch = np.mean([s.pitch_deg for s in last])
    thrust = np.mean([s.thrust_N for s in last])
    # settled: speed within 0.3 %, pitch within 0.15 deg, thrust within 0.5 % of the steady solution
    # (the time-stepped rotor sees the tilt at one azimuth set per step, the steady one averages 4)
    assert rpm == pytest.approx(op.rotor_speed_rpm, rel=3e-3)
    assert pitch == pytest.approx(op.pitch_deg, abs=0.15)
    assert thrust == pytest.approx(op.thrust_N, rel=5e-3)
    assert np.all(np.isfinite([s.thrust_N for s in out]))


def test_fixed_rpm_and_no_pitch_control_options():
    t = load_turbine()
    dt = 0.01 * math.sqrt(90.0)
    sub = AeroSubstructure(t, _wind(18.0, step=(1.0, 20.0)), dt, pitch_control=False)
    op = operating_point(t, 18.0)
    out = [sub.step(0.0) for _ in range(300)]
    assert all(s.pitch_deg == pytest.approx(op.pitch_deg, abs=1e-12) for s in out)  # pitch held
    assert out[-1].rotor_speed_rpm > op.rotor_speed_rpm * 1.02  # so the rotor speeds up
    fixed = AeroSubstructure(t, _wind(8.0, step=(1.0, 10.0)), dt, fixed_rpm=9.0)
    out = [fixed.step(0.0) for _ in range(200)]
    assert all(s.rotor_speed_rpm == pytest.approx(9.0, rel=1e-12) for s in out)
    assert out[-1].gen_torque_Nm == pytest.approx(out[-1].torque_Nm / t.drivetrain.gearbox_ratio, rel=1e-12)


def test_omitted_torsion_mode_frequency():
    """The drivetrain torsion mode the rigid model leaves out (docstring of aero.drivetrain): 2.2 Hz with rigid
    blades, from the ElastoDyn spring and the inertias (two-inertia closed form)."""
    d = DrivetrainParams()
    k = 8.67637e8
    w = math.sqrt(k * (1.0 / d.rotor_inertia_kg_m2 + 1.0 / (d.gearbox_ratio**2 * d.generator_inertia_kg_m2)))
    assert w / (2 * math.pi) == pytest.approx(2.2, abs=0.05)
    assert w * 0.01 * math.sqrt(90.0) > 1.0  # too coarse a step for this mode


@pytest.mark.skipif(not BaselineController(P, 0.1).compiled, reason="RTHM_MJ_NUMBA=0: the Python step runs alone")
@pytest.mark.parametrize("pitch_control", [True, False])
def test_compiled_step_gives_the_python_steps_numbers(pitch_control):
    """Through every torque region (1 .. 3), the torque-rate limit, the pitch limits, the anti-windup and the
    pitch-rate limit: the same four state values, to the last bit (the same operations in the same order)."""
    a = BaselineController(P, 0.0125, pitch_control=pitch_control, compiled=True)
    b = BaselineController(P, 0.0125, pitch_control=pitch_control, compiled=False)
    assert not b.compiled
    rng = np.random.default_rng(5)
    # a slow sweep from below cut-in to far above rated and back, with noise, then jumps that hit the rate limits
    w = np.concatenate([np.linspace(40.0, 200.0, 3000), np.linspace(200.0, 40.0, 3000)])
    # and a long overspeed (37 s at 300 rad/s): the pitch reaches its upper limit and the integral its anti-windup
    w = np.concatenate([w + rng.normal(0.0, 3.0, w.size), rng.uniform(0.0, 300.0, 500), np.full(3000, 300.0)])
    seen, pitches = set(), []
    for wk in w:
        assert a.step(wk) == b.step(wk)
        seen.add(torque_region(P, a.gen_speed_filt_rad_s, a.pitch_rad))
        pitches.append(a.pitch_rad)
        for name in BaselineController.SNAPSHOT_STATE:
            assert getattr(a, name) == getattr(b, name), name
    assert seen == {"1", "1.5", "2", "2.5", "3"}
    if pitch_control:  # the pitch held at its lower limit below rated (the clamp) and went up in region 3
        assert min(pitches[:1000]) == P.pc_min_pitch_rad and max(pitches) == P.pc_max_pitch_rad
    # new parameters after construction: the compiled step follows them
    a.p = b.p = ControllerParams(pc_kp_s=0.03)
    for wk in w[:200]:
        assert a.step(wk) == b.step(wk)
