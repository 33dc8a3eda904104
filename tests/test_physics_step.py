"""``TestConfig.dt_physics_s``: MuJoCo's step of the test rig and the reference tower, validated before anything
runs, the default unchanged, (the convergence study: tests/test_step_study.py)."""

from __future__ import annotations

import numpy as np
import pytest

from rthm_mj.config_load import config_from_mapping
from rthm_mj.errors import ConfigError
from rthm_mj.loadcases import load_case
from rthm_mj.robustness import RobustnessSpec
from rthm_mj.shared_reference import reference_key
from rthm_mj.tower.params import TowerParams
from rthm_mj.virtual_test import make_physical, make_tower, run_test


@pytest.mark.parametrize(
    "value, match",
    [
        (0.0, r"dt_physics_s must be in \[1e-05, 0.01\]"),
        (0.02, r"dt_physics_s must be in \[1e-05, 0.01\]"),
        (0.0003, r"dt_physics_s \(0.0003 s\) must divide dt_exchange_s \(0.01 s\)"),
        (float("nan"), r"dt_physics_s"),
    ],
)
def test_bad_step_names_the_field(value, match):
    with pytest.raises(ConfigError, match=match):
        load_case(2).replace(dt_physics_s=value)


def test_step_must_divide_the_transport_delay():
    # a 2 ms step divides the 10 ms exchange but not a 9 ms transport delay (MuJoCo delays by whole steps)
    with pytest.raises(ConfigError, match=r"transport_delay_s \(0.009 s\) must be a whole multiple .*dt_physics_s"):
        load_case(2).replace(dt_physics_s=0.002, transport_delay_s=0.009)
    load_case(2).replace(dt_physics_s=0.002, transport_delay_s=0.010)  # 5 steps: accepted


def test_step_from_a_config_mapping():
    cfg = config_from_mapping({"lc": 2, "dt_physics_s": 0.00025})
    assert cfg.dt_physics_s == 0.00025
    with pytest.raises(ConfigError, match="config: dt_physics_s"):
        config_from_mapping({"lc": 2, "dt_physics_s": 0.0007})


def test_step_reaches_the_rig_and_the_reference_tower():
    cfg = load_case(2).replace(dt_physics_s=0.00025)
    rig = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)
    assert rig.model.opt.timestep == 0.00025
    assert rig.n_substeps == 40
    ref = make_tower(cfg, cfg.reference_tower, with_loading=False)
    assert ref.model.opt.timestep == 0.00025
    default = make_tower(load_case(2), "design", with_loading=True)
    assert default.model.opt.timestep == TowerParams().dt_physics_s == 0.0005


def test_a_stiff_mode_beyond_the_margin_is_refused_with_the_field():
    # the default link (50 kN/m) on the 50 g rod: ~1027 rad/s; at 1 ms omega*dt = 1.03 > 1.0
    cfg = load_case(2).replace(dt_physics_s=0.001)
    with pytest.raises(ConfigError, match=r"dt_physics_s \(0.001 s\) is 1.03 > 1.0"):
        make_tower(cfg, cfg.tower, with_loading=True)


def test_the_step_is_part_of_the_reference_key():
    assert reference_key(load_case(2)) != reference_key(load_case(2).replace(dt_physics_s=0.00025))


def test_robustness_rounds_the_delay_to_its_base_step():
    spec = RobustnessSpec(base=load_case(2).replace(dt_physics_s=0.00025, duration_full_s=60.0), samples=2)
    assert spec.base_dt_physics_s == 0.00025
    assert RobustnessSpec(base=load_case(2), samples=2).base_dt_physics_s == 0.0005


def test_the_default_step_given_explicitly_changes_nothing():
    cfg = load_case(2, duration_full_s=30.0).replace(compensator="none")
    a, b = run_test(cfg), run_test(cfg.replace(dt_physics_s=0.0005))
    for name in ("FMeas_[N]", "TTDspFA_[m]", "RotThrust_[kN]"):
        np.testing.assert_array_equal(a.test[name], b.test[name])
        np.testing.assert_array_equal(a.reference[name], b.reference[name])
