"""Compiled products of Veers' method (numba, ``rthm_mj.aero.compiled``): the coherence factor times the unit
phasors, per frequency, straight from the coherence's table of distinct distances (``coh[f, key[p, q]]``),
without the (k, P, P) stack of matrices that the numpy path of ``coherence.correlated_unit_phasors`` (the
reference, ``tests/test_aero_wind_coherence.py``) builds and multiplies.

* ``cholesky_times``: L_f z_f with L_f the Cholesky factor of C_f (row by row, Cholesky-Banachiewicz: the same
  factor as the numpy path's column algorithm, whose sums run in another order);
* ``first_order``: z_f + strict_lower(C_f) z_f, the factor of the weak-coherence band.

The sums are reassociated (``fastmath``: vectorised dot products), so the results equal the numpy path's to
round-off (~1e-15 relative; the .bts int16 step is 1.5e-5), not bit for bit. ``RTHM_MJ_NUMBA=0`` or numba
missing: None, and the numpy path runs."""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.aero.compiled import available, njit


def _cholesky_times(coh, key, zr, zi, out_r, out_i):
    """Returns -1, or the first row f of ``coh`` whose matrix is not numerically positive definite."""
    k, npts = zr.shape
    low = np.zeros((npts, npts))
    for f in range(k):
        for i in range(npts):
            for j in range(i + 1):
                s = coh[f, key[i, j]]
                for m in range(j):
                    s -= low[i, m] * low[j, m]
                if i == j:
                    if not s > 0.0:
                        return f
                    low[i, i] = math.sqrt(s)
                else:
                    low[i, j] = s / low[j, j]
        for p in range(npts):
            sr = 0.0
            si = 0.0
            for q in range(p + 1):
                sr += low[p, q] * zr[f, q]
                si += low[p, q] * zi[f, q]
            out_r[f, p] = sr
            out_i[f, p] = si
    return -1


def _first_order(coh, key, zr, zi, out_r, out_i):
    k, npts = zr.shape
    for f in range(k):
        for p in range(npts):
            sr = 0.0
            si = 0.0
            for q in range(p):
                c = coh[f, key[p, q]]
                sr += c * zr[f, q]
                si += c * zi[f, q]
            out_r[f, p] = zr[f, p] + sr
            out_i[f, p] = zi[f, p] + si
    return -1


if available():
    _cholesky_times_c = njit(_cholesky_times, fastmath=True)
    _first_order_c = njit(_first_order, fastmath=True)
else:  # pragma: no cover
    _cholesky_times_c = _first_order_c = None


def _apply(fn, coh, key, z: np.ndarray) -> tuple[np.ndarray, int]:
    zr = np.ascontiguousarray(z.real)
    zi = np.ascontiguousarray(z.imag)
    out_r = np.empty_like(zr)
    out_i = np.empty_like(zi)
    bad = fn(np.ascontiguousarray(coh), np.ascontiguousarray(key, dtype=np.int64), zr, zi, out_r, out_i)
    return out_r + 1j * out_i, int(bad)


def cholesky_times(coh: np.ndarray, key: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, int] | None:
    """(L_f z_f for each row f of ``z`` (k, P) complex, -1 or the first f whose C_f is not positive definite),
    C_f[p, q] = ``coh[f, key[p, q]]`` (``coh`` (k, nd), ``key`` (P, P) int); None without numba."""
    if _cholesky_times_c is None:
        return None
    return _apply(_cholesky_times_c, coh, key, z)


def first_order(coh: np.ndarray, key: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, int] | None:
    """((I + strict_lower(C_f)) z_f for each row f of ``z``, -1) in the notation of ``cholesky_times`` (the
    first-order factor needs no positive definiteness); None without numba."""
    if _first_order_c is None:
        return None
    return _apply(_first_order_c, coh, key, z)
