"""The compiled kernels (numba: the BEM warm step, the wind gather) against the numpy paths they reproduce.

Same inputs to both: the roots and loads agree to 1e-9 relative (both accept a root when the Newton correction
left is <= 1e-10 rad; the two differ only in the last bits of sin/cos/exp/acos and in the summation order, so an
acceptance test can flip by one pass at most, moving a root by <= 1e-10 rad and the loads by <= ~1e-9), and the
residual passes per step are the same. The gather does the same arithmetic and is compared bit for bit.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from rthm_mj.aero.bem import RotorBEM, jit
from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.wind import gather, kaimal_field

# numba is a dependency (pyproject.toml): these tests are skipped only where it is switched off on purpose
# (RTHM_MJ_NUMBA=0); an install without it fails test_numba_is_installed_and_used instead of skipping silently
DISABLED = os.environ.get("RTHM_MJ_NUMBA", "1") == "0"
needs_numba = pytest.mark.skipif(DISABLED, reason="RTHM_MJ_NUMBA=0: the numpy path runs")
DT = 0.01 * math.sqrt(90.0)
REL = 1e-9  # see module docstring


@pytest.fixture(scope="module")
def inflow_series(turbine):
    """(vx, vy, pitch) of 300 steps of the substructure in a 13 x 13 Kaimal field (18 m/s: pitch control on)."""
    wind = kaimal_field(18.0, 14.0, 60.0, 0.05, seed=11)
    sub = AeroSubstructure(turbine, wind, DT)
    sub.rotor = RotorBEM(turbine, kernel="numpy")
    sub.reset()
    rec = []
    inner = sub.rotor.loads

    def recording(vx, vy, pitch_rad, warm=True):
        rec.append((vx.copy(), vy.copy(), pitch_rad))
        return inner(vx, vy, pitch_rad, warm=warm)

    sub.rotor.loads = recording
    for k in range(300):
        sub.step(0.4 * math.sin(0.15 * k))
    return rec


@needs_numba
def test_compiled_warm_step_equals_the_numpy_path(turbine, inflow_series):
    a, b = RotorBEM(turbine, kernel="numpy"), RotorBEM(turbine, kernel="numba")
    assert a._jit is None and b._jit is not None
    passes_a = passes_b = 0
    for i, (vx, vy, pitch) in enumerate(inflow_series):
        ea, eb = a.n_residual_evals, b.n_residual_evals
        ta, qa, fna, fta, pa = a.loads(vx, vy, pitch, warm=i > 0)
        tb, qb, fnb, ftb, pb = b.loads(vx, vy, pitch, warm=i > 0)
        assert tb == pytest.approx(ta, rel=REL) and qb == pytest.approx(qa, rel=REL)
        np.testing.assert_allclose(pb, pa, rtol=0, atol=1e-10)
        np.testing.assert_allclose(fnb, fna, rtol=REL, atol=1e-9 * np.max(np.abs(fna)))
        np.testing.assert_allclose(ftb, fta, rtol=REL, atol=1e-9 * np.max(np.abs(fta)))
        np.testing.assert_allclose(b.phi, a.phi, rtol=0, atol=1e-10)  # the warm-start state too
        passes_a += a.n_residual_evals - ea
        passes_b += b.n_residual_evals - eb
    assert a.n_secant_fallbacks == b.n_secant_fallbacks == 0
    assert abs(passes_a - passes_b) <= 2  # the same iterations (a flip at the acceptance test at most)


@needs_numba
def test_compiled_step_falls_back_to_the_bracketed_solve(turbine, inflow_series, monkeypatch):
    """With the secant cut to one pass it cannot converge: the bracketed solve takes over, counted, same loads."""
    from rthm_mj.aero.bem import solver

    a, b = RotorBEM(turbine, kernel="numpy"), RotorBEM(turbine, kernel="numba")
    vx0, vy0, p0 = inflow_series[0]
    for r in (a, b):
        r.loads(vx0, vy0, p0, warm=False)
    monkeypatch.setattr(solver, "SECANT_MAXIT", 1)
    vx, vy, p = inflow_series[60]
    ta, qa, _, _, _ = a.loads(vx, vy, p, warm=True)
    tb, qb, _, _, _ = b.loads(vx, vy, p, warm=True)
    assert a.n_secant_fallbacks == b.n_secant_fallbacks == 1
    assert tb == pytest.approx(ta, rel=REL) and qb == pytest.approx(qa, rel=REL)


@needs_numba
def test_compiled_step_declines_where_the_fast_path_does_not_apply(turbine, inflow_series):
    """A live element with reversed inflow: status 0, the bracketed solve runs (no fallback counted)."""
    a, b = RotorBEM(turbine, kernel="numpy"), RotorBEM(turbine, kernel="numba")
    vx, vy, p = inflow_series[0]
    for r in (a, b):
        r.loads(vx, vy, p, warm=False)
    vx2 = vx.copy()
    vx2[5] = -1.0
    ta = a.loads(vx2, vy, p, warm=True)[0]
    tb = b.loads(vx2, vy, p, warm=True)[0]
    assert tb == pytest.approx(ta, rel=REL) and b.n_secant_fallbacks == 0


def _numpy_rounds_as_libm() -> bool:
    """Whether numpy's sin, cos, exp and arccos round as the C library's (which compiled code calls) here: true
    of numpy's scalar loops; SIMD ones (e.g. SVML on AVX-512) may differ in the last bit."""
    x = np.random.default_rng(0).uniform(-40.0, 3.0, 20000)
    y = np.random.default_rng(1).uniform(0.0, 1.0, 20000)
    pairs = ((np.sin, math.sin, x), (np.cos, math.cos, x), (np.exp, math.exp, x), (np.arccos, math.acos, y))
    return all(np.array_equal(f(v), [g(t) for t in v]) for f, g, v in pairs)


@needs_numba
def test_compiled_bracketed_solve_equals_the_numpy_one(turbine, inflow_series, monkeypatch):
    """The bracketed solve (where the warm secant does not apply): cold, warm about the previous roots, and warm
    from roots outside Ning's first interval (the full search of the other two): the same roots, slopes and
    evaluation counts as numpy's, to the last bit where numpy's sin/cos/exp/arccos round as the C library's."""
    from rthm_mj.aero.bem import bracket_jit

    a, b = RotorBEM(turbine, kernel="numba"), RotorBEM(turbine, kernel="numba")
    exact = _numpy_rounds_as_libm()
    stale = np.zeros(a._r.size)
    stale[[3, 20, 40]] = (-0.3, 2.0, -1e-5)
    calls = []
    inner = bracket_jit.bracketed
    monkeypatch.setattr(bracket_jit, "bracketed", lambda *args: calls.append(1) or inner(*args))
    prev = None
    for i, (vx, vy, pitch) in enumerate(inflow_series[::10]):
        theta = a._twist + pitch
        for warm_phi in (None, prev, None if prev is None else prev + stale):
            for r in (a, b):
                r.phi = None if warm_phi is None else warm_phi.copy()
                r.n_residual_evals = 0
            n = len(calls)
            pa = a._solve_bracketed(vx, vy, theta, warm=warm_phi is not None)
            assert len(calls) == n + 1  # the compiled solve ran and gave the roots
            monkeypatch.setattr(bracket_jit, "bracketed", None)  # b: the numpy path
            pb = b._solve_bracketed(vx, vy, theta, warm=warm_phi is not None)
            monkeypatch.setattr(bracket_jit, "bracketed", lambda *args: calls.append(1) or inner(*args))
            assert a.n_residual_evals == b.n_residual_evals > 2, i
            if exact:
                np.testing.assert_array_equal(pa, pb)
                np.testing.assert_array_equal(a._slope, b._slope)
            else:  # the accepted roots agree to the bracket width
                np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-10)
        prev = pa


@needs_numba
def test_numba_is_installed_and_used(turbine):
    """numba is a dependency: without RTHM_MJ_NUMBA=0 the compiled kernels run (the default rotor picks them)."""
    assert jit.available(), "numba is a dependency of rthm-mj (pyproject.toml) but does not import"
    assert gather.gather is not None and gather.gather_x is not None
    assert RotorBEM(turbine)._jit is not None


def test_kernel_argument_is_checked(turbine):
    with pytest.raises(ValueError, match="kernel must be one of"):
        RotorBEM(turbine, kernel="fortran")


@needs_numba
def test_compiled_gather_is_the_numpy_gather_bit_for_bit():
    wind = kaimal_field(11.4, 10.0, 30.0, 0.05, seed=3)
    rng = np.random.default_rng(0)
    y = rng.uniform(wind.y_m[0], wind.y_m[-1], 57)
    z = rng.uniform(wind.z_m[0], wind.z_m[-1], 57)
    y[0], z[0] = wind.y_m[-1], wind.z_m[-1]  # the far corner: the last cell
    for t in (0.0, 0.05, 7.31, 29.99, 31.0):  # on a sample, between samples, wrapped past the period
        fast = wind.u_at(t, y, z)
        saved = gather.gather
        try:
            gather.gather = None  # the numpy path
            ref = wind.u_at(t, y, z)
        finally:
            gather.gather = saved
        np.testing.assert_array_equal(fast, ref)
    # each point at its own data time (InflowWind's advection), periodic and not
    x = rng.uniform(-10.0, 10.0, 57)
    for periodic in (True, False):
        w = (
            wind
            if periodic
            else type(wind)(
                wind.u, wind.v, wind.w, wind.y_m, wind.z_m, wind.dt_s, wind.hub_height_m, wind.mean_mps, periodic=False
            )
        )
        for t in (0.0, 3.3, 20.02):
            fast = w.u_at(t, y, z, x_m=x)
            saved = gather.gather_x
            try:
                gather.gather_x = None
                ref = w.u_at(t, y, z, x_m=x)
            finally:
                gather.gather_x = saved
            np.testing.assert_array_equal(fast, ref)
            # u, v, w in one compiled call (each point located once) against three numpy gathers
            fast3 = w.uvw_at(t, y, z, x_m=x)
            saved = gather.gather_x3, gather.gather_x
            try:
                gather.gather_x3 = gather.gather_x = None
                ref3 = w.uvw_at(t, y, z, x_m=x)
            finally:
                gather.gather_x3, gather.gather_x = saved
            for a, b in zip(fast3, ref3, strict=True):
                np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="outside the non-periodic wind record"):
        w.uvw_at(-8.0, y, z, x_m=x)
    with pytest.raises(ValueError, match="outside the non-periodic wind record"):
        w.u_at(-8.0, y, z, x_m=x)
    with pytest.raises(ValueError, match="x_m must be finite"):
        wind.u_at(1.0, y, z, x_m=np.full(57, np.nan))
    with pytest.raises(ValueError, match="outside the wind grid"):
        wind.u_at(1.0, np.array([0.0, wind.y_m[-1] + 1.0]), np.array([90.0, 90.0]))


def test_without_numba_the_numpy_path_runs():
    """RTHM_MJ_NUMBA=0 stands for numba missing: the same run works, on the numpy kernels."""
    code = (
        "import math; from rthm_mj.aero.bem import RotorBEM, jit; from rthm_mj.aero.wind import gather;"
        "from rthm_mj.aero.turbine import load_turbine; r = RotorBEM(load_turbine());"
        "print(jit.available(), gather.gather is None, r._jit is None)"
    )
    env = dict(os.environ, RTHM_MJ_NUMBA="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True", "True"]


@needs_numba
def test_kernels_compile_in_memory_where_no_cache_directory_is_writable():
    """No cache locator available (as where neither the package's __pycache__ nor the user's cache directory is
    writable; simulated with NUMBA_CACHE_LOCATOR_CLASSES naming one that never applies): the import does not
    fail, the kernels compile without a cache and give the numpy gather's numbers."""
    code = (
        "import numpy as np; from rthm_mj.aero.wind import gather;"
        "d = np.arange(36.0).reshape(4, 9); out = np.empty(1);"
        "print(type(gather.gather._cache).__name__,"
        " gather.gather(d, 0, 1, 0.25, np.array([0.5]), np.array([1.5]), 0.0, 1.0, 0.0, 1.0, 3, 3, 1e-9, out), out[0])"
    )
    env = dict(os.environ, NUMBA_CACHE_LOCATOR_CLASSES="IPythonCacheLocator")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    cache, status, value = out.stdout.split()
    # bilinear at (y, z) = (0.5, 1.5) cells between rows 0 and 1 (weight 1/4): 9 a + 3 y + z of the grid
    assert cache == "NullCache" and status == "-1" and float(value) == 0.25 * 9 + 0.5 * 3 + 1.5


def _metrics_json(env_numba: str, duration: str) -> dict:
    import json

    code = (
        "import json, sys; from rthm_mj.loadcases import load_case; from rthm_mj.virtual_test import run_test;"
        f"r = run_test(load_case(2, duration_full_s={duration}));"
        "json.dump({k: r.metrics[k] for k in ('rot_thrust', 'tower_top_displacement')}, sys.stdout)"
    )
    env = dict(os.environ, RTHM_MJ_NUMBA=env_numba)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@needs_numba
@pytest.mark.parametrize("duration", ["40.0", pytest.param("380.0", marks=pytest.mark.slow)])
def test_a_whole_test_gives_the_same_metrics_on_both_kernels(duration):
    """A closed-loop LC2 test and its reference, compiled kernels vs numpy: J1-J3 within 1e-7 relative. The
    rotor's kernels differ from numpy by ~1e-16 per step (<= 5e-10 relative on the J of LC1-LC5 x {adaptive,
    none}, 380 s); the wind's Veers products (``aero.wind.veers_kernels``) are summed in another order, 2.4e-14 of
    the field's std, which the closed loop with the default compensator carries to 3.5e-9 (40 s) and 2.1e-8 /
    1.2e-8 (LC2 / LC3, 380 s; measured) relative on the J: 1e-7 keeps a 5x margin and is still 1e-10
    percentage points, while a wrong kernel moves them by orders more. The sync delays are the exception: a
    sub-sample peak position of a cross-correlation, ill-conditioned where the delay is near zero (LC2 thrust:
    -0.016 ms, 2.6e-9 relative between the kernels, measured); they are held to 1e-6 ms absolute, a nanosecond
    of model time, six orders below the 0.01 s exchange."""
    a, b = _metrics_json("0", duration), _metrics_json("1", duration)
    for obj in a:
        for k, v in a[obj].items():
            if k.endswith("delay_ms"):
                assert b[obj][k] == pytest.approx(v, abs=1e-6), (obj, k)
            else:
                assert b[obj][k] == pytest.approx(v, rel=1e-7, abs=1e-12), (obj, k)
