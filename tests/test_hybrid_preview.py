"""The loop with a look-ahead compensator (preview-inverse) on the MuJoCo rig: the preview leaves the rotor as it
would have been, the oracle bound reaches the floor without noise, and the new compensator beats the old default."""

from __future__ import annotations

import numpy as np
import pytest

from rthm_mj import virtual_test as vt
from rthm_mj.loadcases import load_case
from rthm_mj.oracle import attach_diagnostics


class _Recording:
    """A rotor wrapper that records the hub velocities it is stepped with and the samples it returns."""

    def __init__(self, rotor):
        self.rotor = rotor
        self.v, self.samples, self.n_preview = [], [], 0

    def step(self, v):
        self.v.append(v)
        s = self.rotor.step(v)
        self.samples.append(s)
        return s

    @property
    def initial_thrust_N(self):
        return self.rotor.initial_thrust_N

    def preview(self, *args, **kwargs):
        self.n_preview += 1
        return self.rotor.preview(*args, **kwargs)


@pytest.fixture(scope="module")
def lc2():
    cfg = load_case(2, duration_full_s=30.0, compensator="preview-inverse")
    wind = vt.make_wind(cfg)
    return cfg, wind


def test_a_run_with_preview_leaves_the_rotor_as_a_run_without(lc2, monkeypatch):
    cfg, wind = lc2
    made = []

    def make_rotor(c, w):
        r = _Recording(_real_make_rotor(c, w))
        made.append(r)
        return r

    _real_make_rotor = vt.make_rotor
    monkeypatch.setattr(vt, "make_rotor", make_rotor)
    res = vt.run_test(cfg, wind=wind)
    assert res.status == "completed"
    test_rotor = made[0]  # the test's (the reference's is made[1])
    assert test_rotor.n_preview == len(test_rotor.v) > 100 and made[1].n_preview == 0
    # the same hub velocities on a fresh rotor that is never asked to look ahead: the same samples, bit for bit
    fresh = _real_make_rotor(cfg, wind)
    assert [fresh.step(v) for v in test_rotor.v] == test_rotor.samples


def test_preview_inverse_beats_the_adaptive_default_on_a_short_lc2(lc2):
    cfg, wind = lc2
    cfg = cfg.replace(duration_full_s=60.0)
    ref = vt.run_reference(cfg, wind)
    new = vt.run_test(cfg, wind=wind, reference=ref)
    old = vt.run_test(cfg.replace(compensator="adaptive"), wind=wind, reference=ref)
    for key in ("rot_thrust", "tower_top_displacement"):
        # measured at 60 s: thrust J3 0.32 vs 2.3 %, displacement J3 0.27 vs 2.9 %
        assert new.metrics[key]["J3_percent"] < 0.5 * old.metrics[key]["J3_percent"], key
        assert new.metrics[key]["J1_percent"] < old.metrics[key]["J1_percent"], key
    assert "FMeasClean_[N]" in new.test.channels


def test_oracle_without_noise_reaches_the_floor(lc2):
    cfg, wind = lc2
    cfg = cfg.replace(duration_full_s=40.0, force_noise_N=0.0, disp_noise_m=0.0)
    res = vt.run_test(cfg, wind=wind)
    attach_diagnostics(res, cfg)
    orc = res.metrics["oracle"]
    assert orc["status"] == "completed"
    assert orc["rot_thrust"]["J3_percent"] < 0.05  # measured 0.037 % (60 s)
    # with the exact inverse the measured force follows the desired to ~1e-5 N
    assert orc["tracking"]["rms_error_N"] < 1e-4
    sp = res.metrics["error_split"]
    assert sp["noise_rms_N"] == 0.0
    assert sp["prediction_share"] + sp["inversion_share"] + sp["noise_share"] == pytest.approx(1.0, abs=1e-12)
    assert set(res.metrics["tracking"]) >= {"delay_ms", "nrmse_percent", "peak_error_percent"}
    assert np.all(np.isfinite(res.metrics["transfer"]["gain"]))


def test_the_oracle_does_not_depend_on_the_tests_compensator(lc2):
    # the bound of the rig, wind, seed and noise: its first guess is the reference's desired force, which no
    # compensator changes, so a poorly tracking test (none) gets the bound of a good one, bit for bit
    cfg, wind = lc2
    cfg = cfg.replace(duration_full_s=20.0)
    ref = vt.run_reference(cfg, wind)
    bounds, records, tests = {}, {}, {}
    for name in ("none", "preview-inverse"):
        res = vt.run_test(cfg.replace(compensator=name), wind=wind, reference=ref)
        attach_diagnostics(res, cfg.replace(compensator=name))
        bounds[name] = res.metrics["oracle"]
        records[name], tests[name] = res.parts["oracle_record"], res.test
        assert bounds[name]["start"] == "reference" and bounds[name]["status"] == "completed"
    assert not np.array_equal(tests["none"]["FDes_[N]"], tests["preview-inverse"]["FDes_[N]"])  # the tests differ
    assert bounds["none"] == bounds["preview-inverse"]
    assert np.array_equal(records["none"]["FMeas_[N]"], records["preview-inverse"]["FMeas_[N]"])


def test_with_a_reference_of_another_tower_the_oracle_starts_from_the_test(lc2):
    # the design tower's reference is not the as-built rig's perfect tracking (as-built LC2: 2 passes from it are
    # 0.08 pp from converged, from the test 0.0013 pp): the bound starts from the test's desired force there
    cfg, wind = lc2
    cfg = cfg.replace(duration_full_s=20.0, tower="as-built", reference_tower="design")
    res = vt.run_test(cfg, wind=wind)
    attach_diagnostics(res, cfg)
    assert res.metrics["oracle"]["start"] == "test" and res.metrics["oracle"]["status"] == "completed"
