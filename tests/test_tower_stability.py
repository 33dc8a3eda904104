"""Numerical stability at the physics step with zero damping: the armature keeps omega_max dt <= 0.9, an undamped
free vibration stays bounded and conserves energy; without the armature the chain blows up."""

import math

import mujoco
import numpy as np
import pytest

from rthm_mj.tower.build import build_tower
from rthm_mj.tower.mjcf import JointSettings, make_spec
from rthm_mj.tower.modal import linearise, modal_analysis
from rthm_mj.tower.params import LoadingParams, TowerParams
from rthm_mj.tower.tune import OMEGA_DT_TOWER, tune_tower


def _release_energy(model, periods: float, f1: float, preload_N: float = 1.0):
    """Release the undamped model from a static tip deflection (all modes excited) and return the total
    mechanical energy (potential incl. gravity and springs, kinetic) and the top displacement (from rest)."""
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(model)
    block = model.body("top_block").id
    d.xfrc_applied[block, 0] = preload_N
    K = linearise(model).K  # static state under the load: Newton on the residual force
    for _ in range(20):
        mujoco.mj_forward(model, d)
        d.qpos[:] += np.linalg.solve(K, d.qfrc_smooth)
    d.xfrc_applied[:] = 0.0
    mujoco.mj_forward(model, d)
    n = int(periods / (f1 * model.opt.timestep))
    e = np.empty(n)
    x = np.empty(n)
    site = model.site("top_block_centre").id
    x_rest = model.site("top_block_rest").pos[0]
    for k in range(n):
        mujoco.mj_step(model, d)  # energy and site position are those of the state at the start of the step
        e[k] = d.energy.sum()
        x[k] = d.site_xpos[site, 0] - x_rest
    return e, x


@pytest.mark.parametrize("segments", [5, 20])
def test_undamped_free_vibration_is_bounded_and_conserves_energy(segments):
    tm = build_tower(TowerParams(segments=segments, damping_ratio=0.0))
    assert tm.tuning.omega_max_dt <= OMEGA_DT_TOWER * (1 + 1e-6)
    e, x = _release_energy(tm.model, 60.0, tm.tuning.f1_tuned_hz)
    x0 = abs(x[0])
    # the energy that swings between strain/gravity and motion is E = 1/2 F x0 for the 1 N release load.
    # Symplectic Euler on x'' = -w^2 x conserves v^2 + w^2 x^2 - w^2 dt x v, so the true energy wobbles with
    # peak-to-peak w dt E and does not drift (measured: 0.990 % vs w1 dt = 0.990 %; drift 8e-7 E).
    # Tolerances: wobble 1.1 w1 dt E (higher modes and gravity's nonlinearity), drift (first vs last tenth of
    # 60 periods) 1e-3 E.
    swing = 0.5 * 1.0 * x0
    w1dt = 2 * math.pi * tm.tuning.f1_tuned_hz * tm.model.opt.timestep
    assert np.all(np.isfinite(e))
    assert np.ptp(e) <= 1.1 * w1dt * swing
    n10 = len(e) // 10
    assert abs(e[-n10:].mean() - e[:n10].mean()) <= 0.001 * swing
    # no growth of the amplitude over 60 periods (1 % for the higher modes riding on the first)
    assert np.max(np.abs(x[-n10:])) <= 1.01 * x0


def test_attached_undamped_model_is_stable():
    # tower and link both undamped: the rod/link mode (~1000 rad/s) and the tower's stay bounded
    tm = build_tower(TowerParams(damping_ratio=0.0), LoadingParams(link_damping_Ns_per_m=0.0))
    assert modal_analysis(tm.model).omega_max_rad_s * tm.tower.dt_physics_s <= 1.0
    f1 = modal_analysis(tm.model).f_fa_hz[0]
    e, x = _release_energy(tm.model, 30.0, f1)
    # same bound as above (measured 0.966 % vs w1 dt = 0.964 %)
    assert np.all(np.isfinite(e)) and np.ptp(e) <= 1.1 * 2 * math.pi * f1 * tm.tower.dt_physics_s * 0.5 * abs(x[0])


def test_without_armature_the_chain_blows_up(tmp_path, monkeypatch):
    # why the armature is there: at N = 20 the undamped chain's highest mode has w dt = 36 >> 2
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its instability warning to MUJOCO_LOG.TXT in the cwd
    t = TowerParams(segments=20, damping_ratio=0.0)
    tu = tune_tower(t)
    m = make_spec(t, None, JointSettings(tu.stiffness_Nm_per_rad, 0.0, 0.0)).compile()
    assert modal_analysis(m).omega_max_rad_s * t.dt_physics_s > 2.0
    d = mujoco.MjData(m)
    d.qpos[m.joint("fa_19").qposadr[0]] = 1e-4  # a small kink at the top
    for _ in range(500):
        mujoco.mj_step(m, d)
    assert d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0  # MuJoCo caught the divergence


def test_armature_barely_moves_the_first_mode():
    # the armature's effect on f1 before retuning: measured 6e-5 (tune.py); allowed 1e-4
    t = TowerParams(segments=20, damping_ratio=0.0)
    tu = tune_tower(t)
    with_a = make_spec(t, None, JointSettings(tu.stiffness_Nm_per_rad, 0.0, tu.armature_kgm2)).compile()
    without = make_spec(t, None, JointSettings(tu.stiffness_Nm_per_rad, 0.0, 0.0)).compile()
    f_a = modal_analysis(with_a).f_fa_hz[0]
    f_0 = modal_analysis(without).f_fa_hz[0]
    assert 0 < 1 - f_a / f_0 < 1e-4
    assert math.isfinite(f_a)
