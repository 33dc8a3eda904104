"""The loading hardware: exact transport delay, the load cell reads the link force, a command step starts after
the delay and settles to the command, the slider adds no stiffness, and the ~22 ms loop delay at 2 Hz."""

import math

import mujoco
import numpy as np
import pytest

from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.tower import names
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.loading import exchange_loop_delay, loop_delay, measure_loop_delay
from rthm_mj.tower.modal import linearise
from rthm_mj.tower.params import LoadingParams, TowerParams

DT = 0.0005


def test_transport_delay_is_exactly_whole_steps():
    # MuJoCo's history lookup is round-off sensitive at exact multiples; mjcf.py sets delay half a step short.
    # Check on the real model (no lag: the motor force is the delayed command itself) over 4e4 steps.
    tm = build_tower(TowerParams(), LoadingParams(force_lag_s=0.0))
    m, d = tm.model, mujoco.MjData(tm.model)
    motor = m.actuator(names.MOTOR).id
    lags = []
    for i in range(40000):
        d.ctrl[motor] = (i % 1000) * 1e-3  # a distinct value per step (saw tooth within the 10 N limit)
        mujoco.mj_step(m, d)
        if i >= 1000:
            lags.append((i - round(d.actuator_force[motor] * 1e3)) % 1000)
    assert set(lags) == {round(LoadingParams().transport_delay_s / DT)}  # exactly the transport delay, 20 steps


def test_load_cell_reads_the_link_force():
    """Independent computation: the tendon's spring-damper law from its length and velocity sensors,
    T = k (L - L0) + c dL/dt, projected on x along the link's direction from the two site positions."""
    tm = build_tower(TowerParams(), LoadingParams())
    m, d = tm.model, mujoco.MjData(tm.model)
    rng = np.random.default_rng(3)
    adr = {n: m.sensor(n).adr[0] for n in (names.SENSOR_LOAD_CELL, names.SENSOR_LINK_LENGTH, names.SENSOR_LINK_VEL)}
    ten = m.tendon(names.LINK_TENDON).id
    k, c, L0 = m.tendon_stiffness[ten], m.tendon_damping[ten], m.tendon_lengthspring[ten, 0]
    s_cell, s_block = m.site(names.LOAD_CELL_SITE).id, m.site(names.LINK_BLOCK_SITE).id
    worst, peak = 0.0, 0.0
    for _ in range(300):
        d.ctrl[0] = rng.uniform(-2, 2)
        for _ in range(5):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        tension = k * (d.sensordata[adr[names.SENSOR_LINK_LENGTH]] - L0) + c * d.sensordata[adr[names.SENSOR_LINK_VEL]]
        u = d.site_xpos[s_block] - d.site_xpos[s_cell]
        push = -tension * u[0] / np.linalg.norm(u)  # force on the block along +x (compression positive)
        cell = d.sensordata[adr[names.SENSOR_LOAD_CELL]]
        worst = max(worst, abs(cell - push))
        peak = max(peak, abs(push))
    assert peak > 0.5
    assert worst <= 1e-9 * peak  # the massless load-cell body: the force sensor sees the link force exactly


@pytest.mark.parametrize("lag, first_step", [(0.0, 1), (0.006, 2)])
def test_command_step_starts_after_the_transport_delay(lag, first_step):
    """Step of 1 N at t = 0 commanded every physics step. Nothing reaches the load cell up to the transport
    delay (10 ms = 20 steps); then it rises within the next steps: one step for the rod's inertia to turn the
    force into link compression (semi-implicit Euler), plus one for the lag state when there is a lag."""
    tm = build_tower(TowerParams(), LoadingParams(force_lag_s=lag))
    p = PhysicalSubstructure(tm, DT)
    t, f = [], []
    for _ in range(60):
        p.set_command(1.0)
        p.advance()
        s = p.read()
        t.append(s.time_s)
        f.append(s.load_cell_N)
    t, f = np.array(t), np.array(f)
    tau = tm.loading.transport_delay_s
    quiet = t <= tau + 1e-9
    assert np.max(np.abs(f[quiet])) < 1e-6  # rest: round-off of the tendon length only
    first = t[np.argmax(np.abs(f) > 1e-4)]
    # the issue asks for the start at the transport delay +-1 physics step; the lag's state adds one more
    assert first == pytest.approx(tau + first_step * DT, abs=1e-9)


def test_command_step_settles_to_the_command():
    """Static equilibrium: the rod and link carry the whole command into the tower. A heavily damped tower
    (zeta = 0.3) settles within 2 s; the top deflection equals F times the tower's static compliance
    J K^-1 J^T from the linearisation (tolerance 0.5 %: gravity's nonlinearity at 3 mm and the link's tilt)."""
    tm = build_tower(TowerParams(damping_ratio=0.3), LoadingParams())
    p = PhysicalSubstructure(tm, 0.01)
    for _ in range(300):
        p.set_command(0.8)
        p.advance()
    s = p.read()
    assert s.load_cell_N == pytest.approx(0.8, rel=1e-4)
    alone = build_tower(TowerParams(damping_ratio=0.3))
    lin = linearise(alone.model)
    d = mujoco.MjData(alone.model)
    mujoco.mj_forward(alone.model, d)
    jac = np.zeros((3, alone.model.nv))
    mujoco.mj_jacSite(alone.model, d, jac, None, alone.model.site(names.TOP_SITE).id)
    compliance = float(jac[0] @ np.linalg.solve(lin.K, jac[0]))
    assert s.top_disp_m == pytest.approx(0.8 * compliance, rel=0.005)
    assert abs(s.top_vel_mps) < 1e-6


def test_rod_slider_adds_no_stiffness():
    tm = build_tower(TowerParams(), LoadingParams())
    m = tm.model
    j = m.joint(names.ROD_SLIDE)
    dof = j.dofadr[0]
    assert m.jnt_stiffness[j.id] == 0 and m.dof_damping[dof] == 0 and m.dof_armature[dof] == 0
    assert not m.jnt_limited[j.id]
    lin = linearise(m)
    k = m.tendon_stiffness[m.tendon(names.LINK_TENDON).id]
    # the rod's stiffness row is the link's alone: k on the diagonal (the link is along x, dL/dx_rod = -1)
    assert lin.K[dof, dof] == pytest.approx(k, rel=1e-6)
    # the rest of the rod's stiffness row is the link's coupling to the tower: -k dL/dq_tower (dL/dx_rod = -1)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    J = np.array(d.ten_J).reshape(m.ntendon, m.nv)[m.tendon(names.LINK_TENDON).id]
    assert J[dof] == pytest.approx(-1.0, abs=1e-9)  # the link lies along x (to the XML's 6 digits)
    assert np.allclose(lin.K[dof], k * J[dof] * J, rtol=1e-6, atol=1e-6 * k)
    # the rod is its own kinematic tree: no inertial coupling to the tower
    assert np.max(np.abs(np.delete(lin.M[dof], dof))) == 0.0


def test_loop_delay_from_the_parameters():
    tm = build_tower(TowerParams(), LoadingParams())
    ld = loop_delay(tm, 2.0)
    w = 4 * math.pi
    assert ld.transport_s == 0.010
    assert ld.lag_s == pytest.approx(math.atan(w * 0.006) / w, rel=1e-12)
    assert 0 < ld.mechanics_s < 2e-4  # the rod and link add a few hundredths of a millisecond
    assert ld.total_s == pytest.approx(ld.transport_s + ld.lag_s + ld.mechanics_s, rel=1e-12)


def test_exchange_clock_loop_delay_is_the_papers_22_ms():
    """Sampled on the 0.01 s exchange clock with each command held over the exchange (what the hybrid loop and
    `rthm identify` do), the default loading system shows the paper's ~22 ms (Fig. 2)."""
    tm = build_tower(TowerParams(), LoadingParams())
    computed = exchange_loop_delay(tm, 2.0, 0.01)
    assert computed == pytest.approx(0.022, abs=0.0005)  # paper Fig. 2: "approximately 22 ms"
    measured = measure_loop_delay(tm, dt_exchange=0.01).delay_s
    # The aliasing sum neglects the physics step's distortion of the 160 Hz link mode: 0.3-0.4 ms observed
    # across transport delays of 0-20 ms with the lag on; the issue asks for agreement within 1 ms.
    assert measured == pytest.approx(computed, abs=0.001)
    # the simple sum misses the aliasing of the staircase's harmonics by a few tenths of a millisecond
    simple = loop_delay(tm, 2.0).total_s + 0.005
    assert abs(simple - computed) < 0.0015


@pytest.mark.parametrize("kw, extra", [(dict(force_lag_s=0.0), 0.0), ({}, 0.5 * DT)])
def test_sine_test_measures_the_computed_delay(kw, extra):
    """The 0.4 N, 2 Hz sine test (paper Fig. 2) on the simulation, commanded every physics step, against
    the computed delay. With a lag, MuJoCo holds the lag state over each step (force = act at the step start),
    which adds half a step, 0.25 ms; without one the two agree. Tolerance 0.01 ms (the O((w dt)^2) remainder
    and the fit)."""
    tm = build_tower(TowerParams(), LoadingParams(**kw))
    meas = measure_loop_delay(tm, fit_s=8.0)
    comp = loop_delay(tm)
    assert meas.delay_s == pytest.approx(comp.total_s + extra, abs=1e-5)
    assert meas.gain == pytest.approx(comp.gain, rel=1e-4)


def test_loading_params_that_would_be_unstable_are_refused():
    from rthm_mj.errors import ConfigError

    with pytest.raises(ConfigError, match="link_stiffness_N_per_m"):
        build_tower(TowerParams(), LoadingParams(link_stiffness_N_per_m=1e6, rod_mass_kg=0.01))
    with pytest.raises(ConfigError, match="transport_delay_s"):
        build_tower(TowerParams(), LoadingParams(transport_delay_s=0.01525))
