"""IEC coherence model and its factorisation (numpy Cholesky, first-order and identity regimes)."""

import numpy as np
import pytest

from rthm_mj.aero.compiled import available
from rthm_mj.aero.wind import veers_kernels
from rthm_mj.aero.wind.coherence import (
    FIRST_ORDER_TOL,
    IDENTITY_TOL,
    batched_cholesky,
    correlated_unit_phasors,
    iec_coherence,
)

LC = 8.1 * 42.0  # IEC Ed.3 coherence scale for a 90 m hub (m)


def _grid(n=5, d=10.0):
    iy, iz = np.divmod(np.arange(n * n), n)
    key = np.abs(iy[:, None] - iy[None, :]) * n + np.abs(iz[:, None] - iz[None, :])
    ky, kz = np.divmod(np.arange(n * n), n)
    return np.hypot(ky * d, kz * d), key


def test_iec_coherence_values():
    # By hand: r = 10 m, U = 10 m/s, f = 0.05 Hz: exp(-12 sqrt(0.05^2 + (0.12*10/340.2)^2)) = 0.5480.
    assert iec_coherence(0.05, 10.0, 10.0, LC) == pytest.approx(np.exp(-12 * np.hypot(0.05, 1.2 / LC)), rel=1e-14)
    assert iec_coherence(0.05, 10.0, 10.0, LC) == pytest.approx(0.5480, abs=1e-4)
    assert iec_coherence(0.3, 0.0, 10.0, LC) == 1.0
    # f -> 0 leaves the length-scale term: exp(-12 * 0.12 r / L_c).
    assert iec_coherence(0.0, 100.0, 10.0, LC) == pytest.approx(np.exp(-1.44 * 100 / LC), rel=1e-14)


def test_batched_cholesky_matches_lapack():
    # Independent method: LAPACK (numpy.linalg.cholesky) on the same matrices, to 1e-12 (round-off of
    # two O(P) dot-product orders on unit-diagonal matrices).
    dist, key = _grid(7, 12.0)
    f = np.array([0.0, 0.003, 0.02, 0.1, 0.4])
    mats = iec_coherence(f[:, None, None], dist[key][None], 11.4, LC)
    np.testing.assert_allclose(batched_cholesky(mats), np.linalg.cholesky(mats), atol=1e-12)
    with pytest.raises(ValueError, match="positive definite"):
        batched_cholesky(np.array([[[1.0, 2.0], [2.0, 1.0]]]))


def test_phasor_cross_spectrum_reproduces_coherence_in_all_regimes():
    # E[z z^H] = L L^T must equal the coherence matrix: exactly (exact regime), within P eps^2
    # (first-order regime, eps = largest off-diagonal coherence < 1e-4) or within 1e-12 (identity).
    # L is recovered column by column from z = L exp(i phi): with phi = pi/2 everywhere except at point j,
    # z(phi_j = 0) - z(phi_j = pi) = 2 L[:, j] (the other columns contribute the same i L[:, k] to both).
    dist, key = _grid(5, 10.0)
    u = 10.0
    npts = 25
    # One frequency in each regime (rmin = 10 m): coherence ~0.3, ~3e-6, ~1e-15.
    freqs = np.array([0.1, 1.05, 2.9])
    coh_max = iec_coherence(freqs, 10.0, u, LC)
    assert coh_max[0] > FIRST_ORDER_TOL > coh_max[1] > IDENTITY_TOL > coh_max[2]
    cols = []
    for j in range(npts):
        ph0 = np.full((3, npts), np.pi / 2)
        ph1 = ph0.copy()
        ph0[:, j] = 0.0
        ph1[:, j] = np.pi
        z0 = correlated_unit_phasors(freqs, dist, key, ph0, u, LC)
        z1 = correlated_unit_phasors(freqs, dist, key, ph1, u, LC)
        cols.append(0.5 * (z0 - z1).real)  # = L[:, :, j]
    lower = np.stack(cols, axis=-1)
    target = iec_coherence(freqs[:, None, None], dist[key][None], u, LC)
    got = lower @ np.swapaxes(lower, 1, 2)
    np.testing.assert_allclose(got[0], target[0], atol=1e-12)
    assert np.max(np.abs(got[1] - target[1])) <= npts * coh_max[1] ** 2
    np.testing.assert_allclose(got[2], target[2], atol=1e-12)
    # The first point's row is exact in every regime: its amplitude is deterministic.
    np.testing.assert_allclose(lower[:, 0, :], np.eye(npts)[0][None].repeat(3, 0), atol=1e-15)


@pytest.mark.skipif(not available(), reason="numba switched off (RTHM_MJ_NUMBA=0): the numpy path runs alone")
def test_compiled_products_equal_the_numpy_path(monkeypatch):
    # The compiled kernels (veers_kernels) against the numpy path they replace, in both coherence regimes, on a
    # 13 x 13 grid (the built-in load cases'): the same products summed in another order, so equal to round-off
    # (1e-13 on unit-modulus phasors summed over 169 points: ~P eps)
    dist, key = _grid(13, 12.08)
    freqs = np.linspace(0.003, 2.5, 60)  # exact, first-order and identity bands at 11.4 m/s
    phases = np.random.default_rng(3).uniform(0.0, 2.0 * np.pi, (freqs.size, 169))
    fast = correlated_unit_phasors(freqs, dist, key, phases, 11.4, LC)
    monkeypatch.setattr(veers_kernels, "_cholesky_times_c", None)
    monkeypatch.setattr(veers_kernels, "_first_order_c", None)
    ref = correlated_unit_phasors(freqs, dist, key, phases, 11.4, LC)
    coh_max = iec_coherence(freqs, 12.08, 11.4, LC)
    assert np.any(coh_max >= FIRST_ORDER_TOL) and np.any((coh_max < FIRST_ORDER_TOL) & (coh_max >= IDENTITY_TOL))
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-13)
    assert not np.array_equal(fast, np.exp(1j * phases))  # the coherence was applied


@pytest.mark.skipif(not available(), reason="numba switched off (RTHM_MJ_NUMBA=0)")
def test_compiled_factor_refuses_a_matrix_that_is_not_positive_definite():
    coh = np.array([[1.0, 2.0]])  # C = [[1, 2], [2, 1]]: eigenvalues 3 and -1
    key = np.array([[0, 1], [1, 0]])
    fast, bad = veers_kernels.cholesky_times(coh, key, np.ones((1, 2), complex))
    assert bad == 0
