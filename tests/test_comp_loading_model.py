"""preview-inverse on rigs away from the design point (issue 9, found by the stress benchmark): each root cause of a
refused fit or a safety stop, reproduced on the MuJoCo rig with the benchmark's loading parameters, and fixed.

1. A rig whose transport delay and lag are short answers within the exchange of the command (h_0 != 0): a fit
   with a fixed one-step dead time cannot represent it and came out unstable ("refused after the
   identification", exit 2). Fixed: the dead time is read off the record; an unstable fit falls back to a stable
   one, recorded.
2. A rig with a long loop delay (40 ms transport + 11 ms lag: ~5 exchanges) cannot be inverted with a one-step
   look-ahead: the inverse drove the actuator away and the interlock stopped the test at 0.27 s. Fixed: the
   look-ahead is chosen from the model.
"""

from __future__ import annotations

import numpy as np
import pytest

from rthm_mj.compensation.loading_fit import fit_steiglitz_mcbride
from rthm_mj.compensation.loading_model import LEAD_TOLERANCE, dead_time, fit_stable
from rthm_mj.loadcases import load_case
from rthm_mj.oracle import true_pulse_response
from rthm_mj.virtual_test import SCALE, identify, make_physical, make_rotor, make_tower, make_wind, run_test

# stress-benchmark cases (benchmarks/stress_robustness.py --seed 2026): case 45 was refused, case 54 stopped
SHORT = {"transport_delay_s": 0.003, "force_lag_s": 0.0029, "tower": "as-built"}
LONG = {"transport_delay_s": 0.04, "force_lag_s": 0.0109, "tower": "as-built"}


def _record(**rig):
    cfg = load_case(2, duration_full_s=30.0).replace(**rig)
    f0 = make_rotor(cfg, make_wind(cfg)).initial_thrust_N / SCALE.factor("force")
    ident = identify(cfg, make_physical(cfg, make_tower(cfg, cfg.tower, True), noisy=True), f0, broadband=True)
    u, y, off = ident.broadband
    return cfg, f0, u - off, y - off


@pytest.fixture(scope="module")
def short_rig():
    return _record(**SHORT)


def test_a_rig_that_answers_within_the_exchange_gets_a_stable_model(short_rig):
    cfg, f0, u, y = short_rig
    assert dead_time(u, y) == 0
    # the root cause, reproduced: one step of dead time imposed, the output-error fit leaves the unit circle
    forced = fit_steiglitz_mcbride(u, y, nb=8, na=6, nk=1)
    assert not forced.stable
    # with it imposed anyway, the fit falls back to a stable model and says so
    model, info = fit_stable(u, y, nb=8, na=6, nk=1)
    assert model.stable and info.method != "steiglitz-mcbride" and info.unstable_fit_max_pole > 1.0
    # read off the record, the dead time gives a stable fit as asked, close to the rig's noise-free response
    model, info = fit_stable(u, y, nb=8, na=6)
    assert info.method == "steiglitz-mcbride" and info.nk == 0
    h = true_pulse_response(cfg, f0, n=2048)
    # measured 0.3 % (the 2 mN noise on a +-0.2 N PRBS of 4095 samples); 2 % leaves room for the tower's changes
    assert np.linalg.norm(model.pulse_response(h.size) - h) < 0.02 * np.linalg.norm(h)


def test_it_runs_on_that_rig_and_records_the_fit():
    r = run_test(load_case(2, duration_full_s=30.0).replace(**SHORT))
    assert r.status == "completed"
    rec = r.metrics["compensator_model"]
    assert rec["fit"]["nk"] == 0 and rec["max_pole"] < 1.0 and rec["lead_steps"] == 1


def test_a_long_delay_rig_gets_the_look_ahead_it_needs():
    r = run_test(load_case(2, duration_full_s=30.0).replace(**LONG))
    rec = r.metrics["compensator_model"]
    # ~5 exchanges of dead time (40 ms transport delay, 11 ms lag, the hold): a one-step look-ahead left an
    # inverse error of 101 %; the chosen one is within the tolerance
    assert rec["fit"]["nk"] >= 4 and rec["lead_steps"] >= rec["fit"]["nk"]
    assert rec["inverse_error"] <= LEAD_TOLERANCE
    assert r.status == "completed"  # before: stopped at t = 0.27 s by the force-tracking interlock
    none = run_test(load_case(2, duration_full_s=30.0).replace(compensator="none", **LONG), reference=r.reference)
    for key in ("rot_thrust", "tower_top_displacement"):
        assert r.metrics[key]["J3_percent"] < none.metrics[key]["J3_percent"]
