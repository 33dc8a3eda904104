"""The compiled bracketed fallback (rthm_mj.aero.bem.fallback_jit) against ``RotorBEM``'s numpy path around the
compiled root finding that it replaces: the same loads, angles, warm-start state, slope and counts, to the last
bit (the same formulas in the same order; the kernels' sin/cos/exp/acos are the C library's, which round as
numpy's on the machines we test on, as for ``bracket_jit``), in the states that need it: propeller-brake roots
(tip elements in a lull), elements with reversed tangential inflow, cold and warm solves."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from rthm_mj.aero.bem import RotorBEM, fallback_jit
from rthm_mj.aero.turbine import load_turbine

DISABLED = os.environ.get("RTHM_MJ_NUMBA", "1") == "0"
pytestmark = pytest.mark.skipif(DISABLED, reason="RTHM_MJ_NUMBA=0: the numpy path runs")
OMEGA = 12.1 * math.pi / 30.0


@pytest.fixture(scope="module")
def rotor():
    return RotorBEM(load_turbine(), kernel="numba")


def _inflow(rotor, wind_mps, seed, reversed_vy=()):
    """(vx, vy) of every element in a wind of ``wind_mps`` with 0.5 m/s of independent scatter per element; the
    tangential inflow of the elements ``reversed_vy`` set to -1 m/s."""
    n = rotor._r.size
    u = wind_mps + np.random.default_rng(seed).normal(0.0, 0.5, n)
    vx, vy = rotor.inflow(u, OMEGA, rotor.blade_azimuths(0.3))
    vy = vy.copy()
    vy[list(reversed_vy)] = -1.0
    return vx, vy


def _solve(rotor, vx, vy, pitch, warm_from, compiled, monkeypatch):
    """One fallback solve (``loads`` with the warm step unable to apply) from the previous roots ``warm_from``
    (None: cold); returns everything it gives and leaves."""
    with monkeypatch.context() as mp:
        if not compiled:
            mp.setattr(fallback_jit, "fallback", None)
        rotor.phi = None if warm_from is None else warm_from.copy()
        rotor._slope = None
        rotor.n_residual_evals = rotor.n_secant_fallbacks = 0
        if warm_from is not None:  # a previous root outside (0, pi/2]: the warm step declines, the fallback runs
            rotor.phi[0] = -0.01
        out = rotor.loads(vx, vy, pitch, warm=warm_from is not None)
    slope = None if rotor._slope is None else rotor._slope.copy()
    return out, rotor.phi.copy(), slope, rotor.n_residual_evals, rotor.n_secant_fallbacks


# (wind m/s, pitch deg, elements with reversed tangential inflow): rated; lulls of 2-4 m/s in which many live
# elements have propeller-brake roots (phi < 0); 25 m/s at 20 deg; reversed tangential inflow at a blade root
CASES = [(11.4, 0.0, ()), (3.0, 0.0, ()), (2.0, 0.0, ()), (2.5, -2.0, ()), (25.0, 20.0, ()), (8.0, 2.0, (0, 1, 2))]


@pytest.mark.parametrize("wind, pitch_deg, reversed_vy", CASES)
@pytest.mark.parametrize("warm", [False, True])
def test_compiled_fallback_is_the_numpy_path_bit_for_bit(rotor, wind, pitch_deg, reversed_vy, warm, monkeypatch):
    assert fallback_jit.fallback is not None
    vx, vy = _inflow(rotor, wind, seed=int(10 * wind), reversed_vy=reversed_vy)
    pitch = math.radians(pitch_deg)
    warm_from = None
    if warm:  # the previous roots: a cold solve in a 2 % stronger axial inflow
        rotor.phi = None
        rotor.loads(vx * 1.02, vy, pitch, warm=False)
        warm_from = rotor.phi.copy()
    a = _solve(rotor, vx, vy, pitch, warm_from, True, monkeypatch)
    b = _solve(rotor, vx, vy, pitch, warm_from, False, monkeypatch)
    (ta, qa, *arrays_a), (tb, qb, *arrays_b) = a[0], b[0]
    assert ta == tb and qa == qb and math.isfinite(ta)
    for x, y in zip(arrays_a, arrays_b, strict=True):  # fn, ft, phi returned
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a[1], b[1])  # the warm-start state
    assert (a[2] is None) == (b[2] is None)
    if a[2] is not None:
        np.testing.assert_array_equal(a[2], b[2])
    assert a[3:] == b[3:]  # residual evaluations, secant fallbacks


def test_the_lull_cases_hold_propeller_brake_roots(rotor, monkeypatch):
    """The cases above reach what the fallback is for: live elements with phi < 0 (no warm slope then)."""
    vx, vy = _inflow(rotor, 2.0, seed=20)
    _, phi, slope, _, _ = _solve(rotor, vx, vy, 0.0, None, True, monkeypatch)
    assert np.sum(phi[rotor._live] < 0.0) >= 5
    assert slope is None


def test_where_no_element_has_windmill_inflow_the_numpy_path_runs(rotor, monkeypatch):
    """Reversed wind on every element: the kernel declines (status 0) and ``loads`` gives the numpy path's
    answer (no induction anywhere, phi = atan2(vx, vy))."""
    vx, vy = _inflow(rotor, 5.0, seed=3)
    a = _solve(rotor, -np.abs(vx), vy, 0.0, None, True, monkeypatch)
    b = _solve(rotor, -np.abs(vx), vy, 0.0, None, False, monkeypatch)
    assert a[0][0] == b[0][0]
    np.testing.assert_array_equal(a[1], np.arctan2(-np.abs(vx), vy))
