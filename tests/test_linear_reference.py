"""The linear reference tower (rthm_mj.linear_reference) against MuJoCo's own step.

Independent checks: the map reproduces MuJoCo's exchange from the equilibrium to first order (a small pulse: the
second-order terms are ~1e-7 of it), the clock is MuJoCo's bit for bit, a reference run differs from the
MuJoCo-stepped one by the dropped second-order terms only (rotations ~1e-3 rad: ~1e-4 of the fluctuation), and the
J values by far less than issue 12's bound (0.05 percentage points)."""

from __future__ import annotations

import numpy as np
import pytest

from rthm_mj.config import TestConfig
from rthm_mj.errors import ConfigError
from rthm_mj.linear_reference import LinearReferenceTower
from rthm_mj.loadcases import load_case
from rthm_mj.virtual_test import compute_metrics, make_physical, make_tower, make_wind, run_reference, run_test

F0 = 1.02  # N, model scale: about LC2's preload


def _rig(cfg, noisy=False, loading=False):
    phys = make_physical(cfg, make_tower(cfg, cfg.reference_tower, with_loading=loading), noisy=noisy)
    phys.reset(preload_N=F0)
    return phys


def test_pulse_response_equals_mujocos_to_first_order():
    cfg = load_case(2)
    lin = LinearReferenceTower(_rig(cfg))
    mj = _rig(cfg)
    got, want = [], []
    for i in range(400):  # 4 s model time: the tower mode rings through ~12 periods
        f = F0 + (0.01 if i == 0 else 0.0)  # 1 % of the preload for one exchange
        for rig, out in ((lin, got), (mj, want)):
            rig.apply_ideal_force(f)
            rig.advance()
            s = rig.read()
            out.append((s.time_s, s.top_disp_m, s.top_vel_mps, s.top_acc_mps2, s.base_moment_Nm))
    got, want = np.array(got), np.array(want)
    assert np.array_equal(got[:, 0], want[:, 0])  # MuJoCo's clock, the same floats
    for k in range(1, 5):
        dev = want[:, k] - want[:, k].mean()
        # second-order terms of a 0.01 N pulse: ~1e-7 of the response (central differences: 1e-9)
        assert np.max(np.abs(got[:, k] - want[:, k])) < 1e-5 * np.max(np.abs(dev)), k
    assert np.allclose(lin.body_positions(), mj.body_positions(), rtol=0, atol=1e-9)


def test_equilibrium_is_a_fixed_point_and_the_reset_reading_is_kept():
    cfg = load_case(2)
    phys = _rig(cfg)
    s0 = phys.read()
    lin = LinearReferenceTower(phys)
    assert lin.read() == s0
    for _ in range(50):
        lin.apply_ideal_force(F0)
        lin.advance()
    s = lin.read()
    assert s.top_disp_m == pytest.approx(s0.top_disp_m, abs=1e-15)
    assert s.top_vel_mps == pytest.approx(0.0, abs=1e-15)
    assert s.load_cell_N == F0


def test_refuses_what_it_cannot_stand_for():
    cfg = load_case(2)
    with pytest.raises(ConfigError, match="tower alone"):
        LinearReferenceTower(_rig(cfg, loading=True))
    with pytest.raises(ConfigError, match="noise-free"):
        LinearReferenceTower(_rig(cfg, noisy=True))
    lin = LinearReferenceTower(_rig(cfg))
    with pytest.raises(Exception, match="finite"):
        lin.apply_ideal_force(float("nan"))
    with pytest.raises(Exception, match="no loading system"):
        lin.set_command(1.0)
    with pytest.raises(ConfigError, match="reference_solver must be one of linear, mujoco"):
        TestConfig(reference_solver="exact")


def test_reference_run_differs_by_second_order_terms_only():
    cfg = load_case(2, duration_full_s=60.0)
    wind = make_wind(cfg)
    a = run_reference(cfg.replace(reference_solver="mujoco"), wind)
    b = run_reference(cfg, wind)  # the default: linear
    assert np.array_equal(a["Time_[s]"], b["Time_[s]"])
    for ch in ("RotThrust_[kN]", "TTDspFA_[m]", "TwrBsMyt_[kN-m]"):
        # measured 380 s LC1-LC5: <= 1.3e-4 (benchmarks/bench_linear_reference.py); 5e-4 leaves room for the seed
        assert np.max(np.abs(a[ch] - b[ch])) < 5e-4 * np.std(a[ch]), ch


@pytest.mark.slow
@pytest.mark.parametrize("lc", [1, 2, 3, 4, 5])
def test_metrics_within_the_bound_on_every_load_case(lc):
    cfg = load_case(lc)
    wind = make_wind(cfg)
    res = run_test(cfg, wind=wind)
    mm = compute_metrics(res.test, run_reference(cfg.replace(reference_solver="mujoco"), wind), cfg)
    ml = compute_metrics(res.test, res.reference, cfg)
    for q in ("rot_thrust", "tower_top_displacement"):
        for k in ("J1_percent", "J2_percent", "J3_percent"):
            # measured worst 0.0012 pp (LC2 `none`, displacement J2); issue 12 allows 0.05
            assert abs(ml[q][k] - mm[q][k]) < 0.01, (q, k)
