"""The fast paths of the BEM (warm secant on preallocated arrays, polar lookup on the uniform 0.01 deg lattice) give
the loads of a straightforward reference: per element, each airfoil file's own polar by ``np.interp``, Ning's
bracket and a root by ``scipy.optimize.brentq`` (or plain bisection, vectorised, for long series) on the same
``inflow_residual``, then loads integrated by the trapezoid rule written out here.

Tolerance 1e-7 relative on thrust and torque: both solvers stop within 1e-10 rad of the root (the secant's
acceptance is a Newton correction <= 1e-10 rad; the reference goes to 1e-13 rad), and the rotor loads move by
well under 10 per rad of phi relative, so the difference is <= ~1e-9; 1e-7 leaves two orders for round-off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from rthm_mj.aero.bem import RotorBEM, inflow_residual, solver
from rthm_mj.aero.polar_table import PolarTable
from rthm_mj.aero.substructure import AeroSubstructure

REL = 1e-7  # see module docstring
_EPS = 1e-6  # Ning's bracket end off phi = 0, as the solver
DT = 0.01 * math.sqrt(90.0)


def _ref_polar(turbine, af, alpha):
    p = turbine.polars[af]
    a = math.degrees(math.atan2(math.sin(alpha), math.cos(alpha)))  # wrap to [-180, 180]
    return float(np.interp(a, p.alpha_deg, p.cl)), float(np.interp(a, p.alpha_deg, p.cd))


def _ref_consts(rotor):
    t = rotor.turbine
    r = rotor._r
    af = np.tile(np.asarray(t.af_index), rotor.n_sets * t.n_blades)
    sigma_p = t.n_blades * rotor._chord / (2.0 * np.pi * r)
    tip_c = t.n_blades * (np.max(t.r_m) - r) / (2.0 * r)  # AeroDyn's zTip: the last node
    hub_c = t.n_blades * (r - t.hub_radius_m) / (2.0 * t.hub_radius_m)
    return af, sigma_p, tip_c, hub_c


def _ref_loads_from_phi(rotor, vx, vy, theta, phi, live):
    """Thrust and torque from the roots, written out (AeroDyn-style nodal loads, trapezoid along the span)."""
    t = rotor.turbine
    af, sigma_p, tip_c, hub_c = _ref_consts(rotor)
    fn = np.zeros(phi.size)
    ft = np.zeros(phi.size)
    for i in np.nonzero(_fixed(rotor))[0]:
        # AeroDyn's fixed-induction nodes (tip node, node at the hub radius): a = 1, a' = 0
        p = math.atan2(0.0, vy[i])
        cl, cd = _ref_polar(t, af[i], p - theta[i])
        q = 0.5 * t.air_density_kg_m3 * vy[i] ** 2 * rotor._chord[i]
        fn[i] = q * (cl * math.cos(p) + cd * math.sin(p))
        ft[i] = q * (cl * math.sin(p) - cd * math.cos(p))
    for i in np.nonzero(live)[0]:
        cl, cd = _ref_polar(t, af[i], phi[i] - theta[i])
        _, a, ap, _ = inflow_residual(phi[i], vx[i], vy[i], theta[i], sigma_p[i], tip_c[i], hub_c[i], cl, cd)
        w2 = (vx[i] * (1.0 - a)) ** 2 + (vy[i] * (1.0 + ap)) ** 2
        q = 0.5 * t.air_density_kg_m3 * w2 * rotor._chord[i]
        fn[i] = q * (cl * math.cos(phi[i]) + cd * math.sin(phi[i]))
        ft[i] = q * (cl * math.sin(phi[i]) - cd * math.cos(phi[i]))
    r = np.asarray(t.r_m)
    cb = math.cos(t.precone_rad)
    fn = fn.reshape(-1, r.size)
    ft = ft.reshape(-1, r.size)
    thrust = sum(np.trapezoid(row, r) for row in fn) * cb
    torque = sum(np.trapezoid(row * r * cb, r) for row in ft) * cb
    return thrust, torque


def _fixed(rotor):
    t = rotor.turbine
    return (rotor._r == np.max(t.r_m)) | (rotor._r == t.hub_radius_m)


def _live(rotor, vx, vy):
    t = rotor.turbine
    r = rotor._r
    return (r > t.hub_radius_m) & (r < np.max(t.r_m)) & (vx > 0.0) & (vy > 0.0)


def _ref_loads_brentq(rotor, vx, vy, theta):
    """Per element: the first of Ning's brackets with a sign change, brentq to 1e-13 rad."""
    t = rotor.turbine
    af, sigma_p, tip_c, hub_c = _ref_consts(rotor)
    live = _live(rotor, vx, vy)
    phi = np.arctan2(vx, vy)
    for i in np.nonzero(live)[0]:

        def f(p, i=i):
            cl, cd = _ref_polar(t, af[i], p - theta[i])
            return float(inflow_residual(p, vx[i], vy[i], theta[i], sigma_p[i], tip_c[i], hub_c[i], cl, cd)[0])

        for a, b in ((_EPS, 0.5 * np.pi), (-0.25 * np.pi, -_EPS), (0.5 * np.pi, np.pi - _EPS)):
            if f(a) * f(b) <= 0.0:
                phi[i] = brentq(f, a, b, xtol=1e-13, rtol=1e-15, maxiter=200)
                break
        else:
            raise AssertionError(f"reference: no bracket for element {i}")
    return _ref_loads_from_phi(rotor, vx, vy, theta, phi, live)


def _ref_loads_bisection(rotor, vx, vy, theta, lo_hi):
    """Vectorised bisection to 1e-13 rad in the given brackets (for long series; brackets from Ning's list)."""
    t = rotor.turbine
    af, sigma_p, tip_c, hub_c = _ref_consts(rotor)
    live = _live(rotor, vx, vy)
    lo, hi = (x[live].copy() for x in lo_hi)
    cols = [t.polars[k] for k in af[live]]

    def f(p):
        al = np.degrees(np.arctan2(np.sin(p - theta[live]), np.cos(p - theta[live])))
        cl = np.array([np.interp(x, c.alpha_deg, c.cl) for x, c in zip(al, cols, strict=True)])
        cd = np.array([np.interp(x, c.alpha_deg, c.cd) for x, c in zip(al, cols, strict=True)])
        return inflow_residual(p, vx[live], vy[live], theta[live], sigma_p[live], tip_c[live], hub_c[live], cl, cd)[0]

    flo = f(lo)
    assert np.all(flo * f(hi) <= 0.0), "reference bracket holds no sign change"
    while np.max(hi - lo) > 1e-13:
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        left = flo * fm <= 0.0
        hi = np.where(left, mid, hi)
        lo = np.where(left, lo, mid)
        flo = np.where(left, flo, fm)
    phi = np.arctan2(vx, vy)
    phi[live] = 0.5 * (lo + hi)
    return _ref_loads_from_phi(rotor, vx, vy, theta, phi, live)


def test_uniform_polar_lookup_is_each_files_own_linear_polar(turbine):
    table = PolarTable(turbine.polars)
    assert table.uniform  # the NREL 5 MW breakpoints all lie on the 0.01 deg lattice
    rng = np.random.default_rng(3)
    for k, p in enumerate(turbine.polars):
        a_deg = np.concatenate([p.alpha_deg, rng.uniform(-180.0, 180.0, 2000)])  # breakpoints included
        cl, cd = table.lookup(
            np.radians(a_deg) + 2.0 * np.pi * rng.integers(-2, 3, a_deg.size), table.row_offsets(np.full(a_deg.size, k))
        )
        # round-off of the cell arithmetic (x ~ 3.6e4 cells, eps 1.1e-16) is ~1e-14 on O(1) coefficients
        np.testing.assert_allclose(cl, np.interp(a_deg, p.alpha_deg, p.cl), rtol=0, atol=1e-12)
        np.testing.assert_allclose(cd, np.interp(a_deg, p.alpha_deg, p.cd), rtol=0, atol=1e-12)


GRID = [
    (u, rpm, pitch)
    for u, rpm, pitch in [
        (4.0, 7.2, 0.0),
        (8.0, 9.16, 0.0),
        (11.4, 12.1, 0.0),
        (11.4, 12.1, 2.0),
        (15.0, 12.1, 10.45),
        (18.0, 12.1, 14.92),
        (25.0, 12.1, 23.47),
        (8.0, 12.1, 0.0),
        (6.0, 5.0, 5.0),
    ]
]


@pytest.mark.parametrize("u, rpm, pitch", GRID)
def test_warm_secant_matches_brentq_reference_over_operating_grid(turbine, u, rpm, pitch):
    """Cold solve at a nearby state (3 % less wind, 2 % more rpm, 0.5 deg more pitch, shear 0.2, tilt, precone),
    then warm steps a third of the way each to the target, as time stepping would. Every solve equals the
    reference; the last one (previous root and slope a small step away) is done by the secant alone."""
    rotor = RotorBEM(turbine, n_sets=1)
    psi = rotor.blade_azimuths(0.4)
    _, z = rotor.element_positions(psi)
    shear = (z / turbine.hub_height_m) ** 0.2
    for i, s in enumerate((1.0, 2.0 / 3.0, 1.0 / 3.0, 0.0)):
        vx, vy = rotor.inflow(u * (1.0 - 0.03 * s) * shear, rpm * (1.0 + 0.02 * s) * math.pi / 30.0, psi)
        pitch_rad = math.radians(pitch + 0.5 * s)
        fallbacks0, evals0 = rotor.n_secant_fallbacks, rotor.n_residual_evals
        thrust, torque, _, _, _ = rotor.loads(vx, vy, pitch_rad, warm=i > 0)
        t_ref, q_ref = _ref_loads_brentq(rotor, vx, vy, rotor._twist + pitch_rad)
        assert thrust == pytest.approx(t_ref, rel=REL)
        assert torque == pytest.approx(q_ref, rel=REL)
    assert rotor.n_secant_fallbacks == fallbacks0 and rotor._slope is not None  # the fast path did it
    assert rotor.n_residual_evals - evals0 <= 1 + solver.SECANT_MAXIT


def test_fallback_to_bracketed_solve_gives_the_same_loads(turbine, monkeypatch):
    """With the secant cut to one evaluation it cannot converge: the bracketed solve takes over (counted)."""
    rotor = RotorBEM(turbine)
    psi = rotor.blade_azimuths(0.0)
    vx0, vy0 = rotor.inflow(np.full(psi.size, 10.0), 11.0 * math.pi / 30.0, psi)
    rotor.loads(vx0, vy0, 0.0, warm=False)
    vx, vy = rotor.inflow(np.full(psi.size, 12.0), 12.1 * math.pi / 30.0, psi)
    monkeypatch.setattr(solver, "SECANT_MAXIT", 1)
    thrust, torque, _, _, _ = rotor.loads(vx, vy, math.radians(1.0), warm=True)
    assert rotor.n_secant_fallbacks == 1
    t_ref, q_ref = _ref_loads_brentq(rotor, vx, vy, rotor._twist + math.radians(1.0))
    assert thrust == pytest.approx(t_ref, rel=REL)
    assert torque == pytest.approx(q_ref, rel=REL)


@pytest.mark.parametrize("mean, ti, steps", [(11.4, 10.0, 160), (18.0, 14.0, 120)])
def test_turbulent_time_series_matches_reference_every_step(turbine, mean, ti, steps):
    """The substructure in a 13 x 13 Kaimal field with the controller running: at every step the thrust and
    torque of the fast path equal the bisection reference on the same inflow (and the bracketed solve's)."""
    from rthm_mj.aero.wind import kaimal_field

    wind = kaimal_field(mean, ti, math.ceil(steps * DT / 0.05 + 10) * 0.05, 0.05, seed=7)
    # the step's Python path, which hands its inflow to RotorBEM.loads (recorded below); the compiled step gives
    # the same numbers (tests/test_aero_step_jit.py)
    sub = AeroSubstructure(turbine, wind, DT, compiled=False)
    rec = []
    inner = sub.rotor.loads

    def recording(vx, vy, pitch_rad, warm=True):
        out = inner(vx, vy, pitch_rad, warm=warm)
        rec.append((vx.copy(), vy.copy(), pitch_rad, out[0], out[1]))
        return out

    sub.rotor.loads = recording
    evals0 = sub.rotor.n_residual_evals
    for k in range(steps):
        sub.step(0.3 * math.sin(0.2 * k))
    assert sub.rotor.n_secant_fallbacks == 0
    # measured ~4.9 per step at 11.4 m/s (benchmarks/bench_aero_step.py); the old Illinois path needed ~8.4
    assert (sub.rotor.n_residual_evals - evals0) / steps < 6.5
    assert len(rec) == steps
    ref_rotor = RotorBEM(turbine)
    for vx, vy, pitch, thrust, torque in rec:
        theta = ref_rotor._twist + pitch
        t_br, q_br, _, _, _ = ref_rotor.loads(vx, vy, pitch, warm=False)  # the bracketed (old) path
        brackets = (np.full(vx.size, _EPS), np.full(vx.size, 0.5 * np.pi))  # momentum region at these winds
        t_ref, q_ref = _ref_loads_bisection(ref_rotor, vx, vy, theta, brackets)
        assert thrust == pytest.approx(t_ref, rel=REL) and torque == pytest.approx(q_ref, rel=REL)
        assert thrust == pytest.approx(t_br, rel=REL) and torque == pytest.approx(q_br, rel=REL)


@pytest.mark.parametrize("stale_phi", [-1e-5, -0.3, 2.0])
def test_a_previous_root_outside_the_first_interval_does_not_steer_the_warm_solve(turbine, stale_phi):
    """Regression: an element whose previous root lay outside Ning's first interval (eps, pi/2] (e.g. a
    spurious crossing at phi ~ -1e-5 next to the residual's pole at 0) was kept there by the warm brackets and
    the warm secant, which the cold solve would never choose: the thrust ran 13 % low in a 380 s LC2 series and
    jumped by 47 kN in one step when the element came back. The warm solve must equal the cold one."""
    rotor = RotorBEM(turbine)
    psi = rotor.blade_azimuths(0.3)
    _, z = rotor.element_positions(psi)
    vx, vy = rotor.inflow(11.4 * (z / turbine.hub_height_m) ** 0.2, 12.1 * math.pi / 30.0, psi)
    cold = rotor.loads(vx, vy, 0.0, warm=False)
    rotor.phi = rotor.phi.copy()
    rotor.phi[16] = stale_phi
    warm = rotor.loads(vx, vy, 0.0, warm=True)
    assert warm[0] == pytest.approx(cold[0], rel=REL)
    assert warm[1] == pytest.approx(cold[1], rel=REL)
    np.testing.assert_allclose(warm[4], cold[4], atol=1e-9)
