"""Compiled kernels (numba) of the adaptive compensator's per-exchange work: the RLS update (7)-(8) with its guards
(``RecursiveLeastSquares.update``), the IV moments and solve (``InstrumentalVariables.update``), the Schur-Cohn
step-down test (``adaptive.schur_stable``), the AR predictor's step (``AdaptiveCompensator._ar_predictor``) and the
model law (A4) where it needs no NPZ-ignore (``AdaptiveCompensator._model_law``).

Each does the numpy path's arithmetic in its order: the element-wise steps as scalar loops (no fused multiply-add:
numba contracts nothing without ``fastmath``), the matrix-vector products and the dot products by the same BLAS
calls (numba's ``np.dot`` calls BLAS's dgemv / ddot as numpy does). Where numba's BLAS (scipy's) and numpy's pick
the same kernel, as on the machines this was measured on, the results are bit for bit those of the numpy path;
elsewhere they may differ in the summation order of the products, by round-off: tests/test_comp_rls_jit.py holds
them to 1e-12 relative. The numpy paths stay the reference; with ``RTHM_MJ_NUMBA=0`` (or without numba)
``KERNELS`` is None and they run alone.

numba is switched and its options set in ``compensation.compiled`` (``RTHM_MJ_NUMBA``, as in ``rthm_mj.aero``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rthm_mj.compensation.compiled import njit, numba

#: what ``rls_update`` returns as its second value
OK, RESET, CLIPPED = 0, 1, 2


@njit
def rls_update(P, theta, phi, y, lam, trace_max, P0, Pphi, k):
    """One RLS step (7)-(8) in place on ``P``, ``theta`` (``RecursiveLeastSquares.update``'s numpy path;
    ``trace_max`` = inf: no bound). Returns (prior error, OK / RESET / CLIPPED, the factor P was scaled by)."""
    n = theta.size
    np.dot(P, phi, Pphi)
    err = y - np.dot(phi, theta)
    den = lam + np.dot(phi, Pphi)
    if not (den > 0.0 and math.isfinite(den) and math.isfinite(err)):
        for i in range(n):  # element loops, not slice assignment: numba compiles that ~20x slower
            for j in range(n):
                P[i, j] = P0[i, j]
        return err, RESET, 1.0
    for i in range(n):
        k[i] = Pphi[i] / den
    for i in range(n):
        theta[i] += k[i] * err
    for i in range(n):
        for j in range(n):
            P[i, j] -= k[i] * Pphi[j]
    if lam != 1.0:
        for i in range(n):
            for j in range(n):
                P[i, j] /= lam
    for i in range(n):  # P = (P + P^T) / 2 from the old values (numpy buffers the overlapping transpose)
        for j in range(i, n):
            s = P[i, j] + P[j, i]
            P[i, j] = s * 0.5
            P[j, i] = s * 0.5
    if math.isinf(trace_max):
        return err, OK, 1.0
    tr = 0.0
    for i in range(n):
        tr += P[i, i]
    if tr > trace_max:
        scale = trace_max / tr
        for i in range(n):
            for j in range(n):
                P[i, j] *= scale
        return err, CLIPPED, scale
    return err, OK, 1.0


@njit
def schur_step_down(a, sign, radius_pow, b, b_new):
    """``adaptive.schur_stable`` of the polynomial with coefficients sign * a (``radius_pow[j]`` = radius ** (j + 1),
    computed by the caller as Python does; ``b``, ``b_new``: work buffers of len(a))."""
    p = a.size
    for j in range(p):
        b[j] = (sign * a[j]) / radius_pow[j]
    for m in range(p, 0, -1):
        kk = b[m - 1]
        if not (abs(kk) < 1.0):
            return False
        den = 1.0 - kk * kk
        for j in range(m - 1):
            b_new[j] = (b[j] - kk * b[m - 2 - j]) / den
        for j in range(m - 1):
            b[j] = b_new[j]
    return True


@njit
def ar_predictor(
    D, update, rows, P, theta, phi, y, lam, trace_max, P0, Pphi, k, radius_pow, b, b_new, inc0, inc, E, new
):
    """One exchange of the AR predictor (``AdaptiveCompensator._ar_predictor``'s numpy path): with ``update``, the
    increments phi_j = D[1 + j] - D[2 + j] and the RLS step on them (``y`` is ignored: the target D[0] - D[1] is
    computed here); with ``rows``, the rows E from the AR model where its recursion is Schur stable. Returns
    rls_update's (OK / RESET / CLIPPED, scale), or (-1, 1.0) where no step ran."""
    code, scale = -1, 1.0
    if update:
        for j in range(phi.size):
            phi[j] = D[1 + j] - D[2 + j]
        _, code, scale = rls_update(P, theta, phi, D[0] - D[1], lam, trace_max, P0, Pphi, k)
    if rows and schur_step_down(theta, -1.0, radius_pow, b, b_new):
        ar_rows(theta, inc0, inc, E, new)
    return code, scale


@njit
def model_law(theta, p, q, F, C, check, radius_pow, b, b_new, neg):
    """(stable, command) of the model law (A4) where C(q^-1) = 1 - sum th_c^j q^-j needs no NPZ-ignore
    (``AdaptiveCompensator._model_law``'s numpy path: th_m . F[:q] - (-th_c) . C[:p], over C_0 = 1): stable is
    False (and the command NaN) where ``check`` is set and C has a zero at or beyond the stability radius, which
    the numpy path then replaces. ``neg``: a work buffer of p."""
    for j in range(p):
        neg[j] = -theta[j]
    if check and not schur_step_down(theta[:p], -1.0, radius_pow, b, b_new):
        return False, math.nan
    return True, np.dot(theta[p : p + q], F[:q]) - np.dot(neg, C[:p])


@njit
def ar_rows(a, inc0, inc, E, new):
    """The AR predictor's rows E[0..d] over the buffer D (``AdaptiveCompensator._ar_predictor``'s numpy path):
    E[0] = unit row, E[s] = E[s-1] + a . inc, inc shifted down by one row with a . inc on top."""
    n, w = inc0.shape
    for r in range(n):
        for c in range(w):
            inc[r, c] = inc0[r, c]
    for c in range(w):
        E[0, c] = 0.0
    E[0, 0] = 1.0
    for s in range(1, E.shape[0]):
        np.dot(a, inc, new)
        for c in range(w):
            E[s, c] = E[s - 1, c] + new[c]
        for r in range(n - 1, 0, -1):
            for c in range(w):
                inc[r, c] = inc[r - 1, c]
        for c in range(w):
            inc[0, c] = new[c]


@njit
def iv_moments(A, b, z, phi, y, lam, clip_scale):
    """The IV moments' step (``InstrumentalVariables.update``'s numpy path): A = lam A + z phi^T, b = lam b + z y, both
    divided by ``clip_scale`` when the anchor's covariance was clipped (1.0: not), then the SVD of A (LAPACK's
    gesdd, as the numpy path). Returns (U, s, Vt, s . s), or empty arrays and NaN where A is not finite (the
    numpy path then keeps the anchor)."""
    n = b.size
    for i in range(n):
        for j in range(n):
            A[i, j] *= lam
    for i in range(n):
        for j in range(n):
            A[i, j] += z[i] * phi[j]
    for i in range(n):
        b[i] *= lam
    for i in range(n):
        b[i] += z[i] * y
    if clip_scale != 1.0:
        for i in range(n):
            for j in range(n):
                A[i, j] /= clip_scale
        for i in range(n):
            b[i] /= clip_scale
    for i in range(n):
        for j in range(n):
            if not math.isfinite(A[i, j]):
                e = np.empty((0, 0))
                return e, np.empty(0), e, math.nan
    U, s, Vt = np.linalg.svd(A)
    return U, s, Vt, np.dot(s, s)


@njit
def iv_solve(A, b, anchor, U, s, Vt, mu2, theta):
    """theta = anchor + V diag(s / (s^2 + mu2)) U^T (b - A anchor) into ``theta`` where it is finite, else the
    anchor where that is (``InstrumentalVariables._solve`` and the guard of ``update``)."""
    n = anchor.size
    res = np.dot(A, anchor)
    for i in range(n):
        res[i] = b[i] - res[i]
    w = np.dot(np.ascontiguousarray(U.T), res)  # U^T as C order: the BLAS call numpy makes for U.T @ x
    for i in range(n):
        w[i] = s[i] * w[i] / (s[i] * s[i] + mu2)
    t = np.dot(np.ascontiguousarray(Vt.T), w)
    for i in range(n):
        t[i] = anchor[i] + t[i]
    finite = True
    for i in range(n):
        finite = finite and math.isfinite(t[i])
    if finite:
        for i in range(n):
            theta[i] = t[i]
        return
    total = 0.0
    for i in range(n):
        total += anchor[i]
    if math.isfinite(total):
        for i in range(n):
            theta[i] = anchor[i]


class Kernels(NamedTuple):
    """The kernels the compensator's classes call (the others are called from these)."""

    rls_update: object
    schur_step_down: object
    iv_moments: object
    iv_solve: object
    model_law: object
    ar_predictor: object


#: the kernels, or None where numba is off (``RTHM_MJ_NUMBA=0``) or missing: the numpy paths run
KERNELS = None if numba is None else Kernels(rls_update, schur_step_down, iv_moments, iv_solve, model_law, ar_predictor)
