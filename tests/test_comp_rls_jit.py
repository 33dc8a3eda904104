"""The compiled kernels of the adaptive compensator (``compensation.rls_jit``) against the numpy paths they
reproduce, on the same inputs: the RLS update with its guards (trace clipping, covariance restart), the IV step,
the Schur-Cohn test. The Schur test is scalar arithmetic (compared exactly); the updates call BLAS for their
products as numpy does and are held to 1e-12 relative (bit for bit where both BLAS builds pick the same kernel:
the module docstring of ``rls_jit``). The kernels that step the compensator itself (the AR predictor, the model
law) are compared through it: tests/test_comp_adaptive_pinned.py."""

from __future__ import annotations

import numpy as np
import pytest

from rthm_mj.compensation import RecursiveLeastSquares, rls_jit, schur_stable
from rthm_mj.compensation.adaptive import AdaptiveCompensator
from rthm_mj.compensation.instrumental import InstrumentalVariables

needs_numba = pytest.mark.skipif(rls_jit.KERNELS is None, reason="RTHM_MJ_NUMBA=0: the numpy path runs")
REL = 1e-12


def _pair(cls, *args, **kw):
    return cls(*args, compiled=True, **kw), cls(*args, compiled=False, **kw)


@needs_numba
@pytest.mark.parametrize("lam, trace_max", [(1.0, None), (0.95, None), (0.95, 3.0), (0.9995, 8.0)])
def test_rls_kernel_equals_the_numpy_path(lam, trace_max):
    rng = np.random.default_rng(7)
    n = 5
    a, b = _pair(
        RecursiveLeastSquares, n, lam, theta0=rng.normal(size=n), P0=np.diag(rng.uniform(1, 5, n)), trace_max=trace_max
    )
    assert a._kernel is not None and b._kernel is None
    for k in range(600):
        phi = rng.normal(size=n) * (1e-3 if 200 <= k < 400 else 1.0)  # poor excitation: P winds up, then clips
        y = float(phi @ np.arange(n)) + 0.1 * rng.normal()
        if k == 500:
            phi[1] = np.nan  # bad data: the covariance restarts
        ea, eb = a.update(phi, y), b.update(phi, y)
        assert ea == pytest.approx(eb, rel=REL, nan_ok=True)
        np.testing.assert_allclose(a.theta, b.theta, rtol=REL, atol=0)
        np.testing.assert_allclose(a.P, b.P, rtol=REL, atol=REL * np.abs(b.P).max())
        assert (a.trace_clipped, a.n_trace_clips, a.n_covariance_resets) == (
            b.trace_clipped,
            b.n_trace_clips,
            b.n_covariance_resets,
        )
        assert a.clip_scale == pytest.approx(b.clip_scale, rel=REL)
    assert a.n_covariance_resets == 1
    if trace_max is not None:
        assert a.n_trace_clips > 0


@needs_numba
def test_rls_kernel_takes_lists():
    a, b = _pair(RecursiveLeastSquares, 2, 0.99)
    for phi, y in (([1.0, 2.0], 3.0), ((0.5, -1.0), 1.0), (np.array([1, 4]), 2.0)):
        assert a.update(phi, y) == b.update(phi, y)
    np.testing.assert_array_equal(a.theta, b.theta)


@needs_numba
@pytest.mark.parametrize("clip", [False, True])
def test_iv_kernel_equals_the_numpy_path(clip):
    rng = np.random.default_rng(9)
    n = 5
    A0 = np.eye(n) * 3.0 + 0.1 * rng.normal(size=(n, n))
    kw = dict(theta_ls0=np.zeros(n), P_ls0=np.eye(n), A0=A0, b0=rng.normal(size=n), trace_max=2.0 if clip else None)
    a, b = _pair(InstrumentalVariables, n, 0.99, **kw)
    assert a._kernels is not None and b._kernels is None
    for _ in range(400):
        w = rng.normal(size=n)
        phi = w + 0.2 * rng.normal(size=n)  # noisy regressors, instruments the clean ones
        y = float(w @ np.linspace(1, 2, n))
        a.update(phi, y, w)
        b.update(phi, y, w)
        np.testing.assert_allclose(a.theta, b.theta, rtol=REL, atol=REL * np.abs(b.theta).max())
        np.testing.assert_allclose(a.A, b.A, rtol=REL, atol=REL * np.abs(b.A).max())
        np.testing.assert_allclose(a.b, b.b, rtol=REL, atol=REL * np.abs(b.b).max())
    assert (a.n_trace_clips > 0) == clip


@needs_numba
def test_schur_kernel_equals_schur_stable():
    rng = np.random.default_rng(5)
    comp = AdaptiveCompensator(0.01, 0.02, p=6, ar_order=6, stability_radius=0.97)
    assert comp._kernels is not None
    verdicts = set()
    for _ in range(3000):
        p = int(rng.integers(1, 7))
        k = p // 2  # complex pairs, the rest real roots, radii about the stability radius
        r = rng.uniform(0.6, 1.1, k) * np.exp(1j * rng.uniform(0, np.pi, k))
        roots = np.concatenate((r, np.conj(r), rng.uniform(-1.1, 1.1, p - 2 * k)))
        a = np.real(np.poly(roots))[1:]  # z^p + a_1 z^(p-1) + ... + a_p
        comp.stability_radius = float(rng.choice([0.9, 0.97, 1.0]))  # the kernel's radius powers follow it
        ok = schur_stable(a, comp.stability_radius)
        assert comp._stable_kernel(-a) == ok  # the kernel tests the polynomial of -(its argument)
        verdicts.add(ok)
    assert verdicts == {True, False}
