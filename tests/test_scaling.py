"""Froude scaling: round trips and factors that follow from dimensions."""

import math

import numpy as np
import pytest

from rthm_mj.errors import ConfigError
from rthm_mj.scaling import DIMENSIONS, FROUDE_90, FroudeScale

# Hand-derived Froude factors for lambda = 90 (Chakrabarti, Offshore Structure Modeling, Table 3.2):
EXPECTED_90 = {
    "length": 90.0,
    "time": math.sqrt(90.0),
    "velocity": math.sqrt(90.0),
    "acceleration": 1.0,
    "mass": 90.0**3,
    "force": 90.0**3,
    "moment": 90.0**4,
    "frequency": 1 / math.sqrt(90.0),
    "power": 90.0**3.5,
    "inertia": 90.0**5,
    "stiffness": 90.0**2,
    "damping": 90.0**2.5,
}


@pytest.mark.parametrize("quantity", sorted(DIMENSIONS))
def test_factor_matches_hand_derivation(quantity):
    assert FROUDE_90.factor(quantity) == pytest.approx(EXPECTED_90[quantity], rel=1e-12)


@pytest.mark.parametrize("lam", [1.0, 25.0, 50.0, 90.0, 137.5])
@pytest.mark.parametrize("quantity", sorted(DIMENSIONS))
def test_round_trip_model_full_model(lam, quantity):
    s = FroudeScale(lam)
    x = np.random.default_rng(0).standard_normal(50) * 3.0
    np.testing.assert_allclose(s.to_model(quantity, s.to_full(quantity, x)), x, rtol=1e-13)
    np.testing.assert_allclose(s.to_full(quantity, s.to_model(quantity, x)), x, rtol=1e-13)


@pytest.mark.parametrize("lam", [2.0, 90.0])
def test_factors_are_consistent_with_each_other(lam):
    s = FroudeScale(lam)
    f = s.factor
    assert f("velocity") == pytest.approx(f("length") / f("time"))
    assert f("acceleration") == pytest.approx(f("velocity") / f("time"))
    assert f("force") == pytest.approx(f("mass") * f("acceleration"))  # Newton: g is kept
    assert f("moment") == pytest.approx(f("force") * f("length"))
    assert f("power") == pytest.approx(f("force") * f("velocity"))
    assert f("frequency") == pytest.approx(1 / f("time"))
    assert f("stiffness") == pytest.approx(f("force") / f("length"))
    assert f("damping") == pytest.approx(f("force") / f("velocity"))
    assert f("inertia") == pytest.approx(f("mass") * f("length") ** 2)


def test_rated_thrust_scales_to_about_one_newton():
    # data README: ~700 kN aerodynamic thrust near rated -> 0.96 N at 1:90.
    assert FROUDE_90.to_model("force", 700e3) == pytest.approx(0.960, abs=0.001)


@pytest.mark.parametrize("lam", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_lambda(lam):
    with pytest.raises(ConfigError, match="lambda"):
        FroudeScale(lam)


def test_unknown_quantity():
    with pytest.raises(ConfigError, match="unknown quantity"):
        FROUDE_90.factor("temperature")
