"""Recursive least squares with exponential forgetting, and the offline least-squares start.

Paper eqs. (7)-(8) (RLS with forgetting factor lambda, Pang and Cui 2009) and (9)-(11) (batch start).
Eq. (7) as printed mixes phi_i and phi_{i-1}; we use one regressor phi_i for the gain, the innovation
and the covariance, the standard form (e.g. Ljung, *System Identification*, 2nd ed., eq. 11.65).

The estimate after N updates from (theta0, P0) minimises the weighted cost
    sum_k lambda^(N-k) (y_k - phi_k^T theta)^2 + lambda^N (theta - theta0)^T P0^-1 (theta - theta0),
which tests/test_comp_rls.py checks against a batch solve.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.compensation import rls_jit
from rthm_mj.compensation.base import check_int, check_positive, check_range


def offline_start(Phi, Y, *, cond_max: float = 1e12):
    """Batch least squares (9)-(11): theta0 = (Phi^T Phi)^-1 Phi^T Y, P0 = (Phi^T Phi)^-1.

    An ill-conditioned Phi^T Phi (condition number > ``cond_max``, e.g. a single-sine identification
    record for more than two parameters) is regularised by adding delta*I with
    delta = lambda_max / cond_max, and flagged.

    Returns (theta0, P0, info) with info = {"cond": ..., "regularised": 0.0 or 1.0, "rows": L}.
    """
    Phi = np.asarray(Phi, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if Phi.ndim != 2 or Y.ndim != 1 or Phi.shape[0] != Y.shape[0]:
        raise ValueError(f"Phi must be (L, n) and Y (L,), got {Phi.shape} and {Y.shape}")
    L, n = Phi.shape
    if L < n:
        raise ValueError(f"identification data too short: {L} rows for {n} parameters (need >= {n})")
    if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(Y))):
        raise ValueError("identification data contain NaN or inf")
    G = Phi.T @ Phi
    w = np.linalg.eigvalsh(G)
    lam_max = float(w[-1])
    if lam_max <= 0.0:
        raise ValueError("identification data are all zero: nothing to identify")
    cond = lam_max / max(float(w[0]), lam_max * 1e-300)
    regularised = cond > cond_max
    if regularised:
        G = G + (lam_max / cond_max) * np.eye(n)
    P0 = np.linalg.inv(G)
    P0 = 0.5 * (P0 + P0.T)
    # theta0 from the rows themselves (orthogonal factorisation), not from (Phi^T Phi)^-1 Phi^T Y: the normal
    # equations square the condition number (~1e8-1e10 for a low-passed record about a preload), which left
    # ~1e-5 of round-off in the fit's DC gain on some CPUs; the regularised fit is the least squares of the
    # rows stacked on sqrt(delta) I (the same minimiser as (G + delta I)^-1 Phi^T Y)
    if regularised:
        Phi = np.vstack((Phi, math.sqrt(lam_max / cond_max) * np.eye(n)))
        Y = np.concatenate((Y, np.zeros(n)))
    theta0 = np.linalg.lstsq(Phi, Y, rcond=None)[0]
    return theta0, P0, {"cond": float(cond), "regularised": float(regularised), "rows": float(L)}


class RecursiveLeastSquares:
    """RLS with forgetting factor and a covariance wind-up guard.

    Parameters
    ----------
    n : number of parameters (>= 1).
    forgetting : lambda in [0.9, 1] (paper, below eq. 8).
    theta0 : start estimate (default zeros).
    P0 : start covariance, symmetric positive definite (default 1e6 * I).
    trace_max : bound on trace(P); when exceeded P is scaled back to it (flagged, counted).
        Without persistent excitation, forgetting lets P grow like lambda^-k ("wind-up"), which
        makes the next informative sample kick the estimate hard. None = no bound.
    compiled : run ``update`` by the compiled kernel (``rls_jit``; the same arithmetic) where numba runs; False:
        the numpy path (the reference).
    """

    def __init__(self, n: int, forgetting: float = 1.0, *, theta0=None, P0=None, trace_max=None, compiled=True):
        self.n = check_int("n", n, 1)
        self.forgetting = check_range("forgetting (lambda)", forgetting, 0.9, 1.0)
        self.trace_max = check_positive("trace_max", trace_max, allow_none=True)
        self._theta0 = np.zeros(self.n) if theta0 is None else self._vec(theta0)
        self._P0 = 1e6 * np.eye(self.n) if P0 is None else self._mat(P0)
        self.theta = np.empty(self.n)
        self.P = np.empty((self.n, self.n))
        self._Pphi = np.empty(self.n)
        self._k = np.empty(self.n)
        self._kernel = rls_jit.KERNELS.rls_update if compiled and rls_jit.KERNELS is not None else None
        self.reset()

    def _vec(self, v):
        v = np.array(v, dtype=float).reshape(-1)
        if v.shape != (self.n,) or not np.all(np.isfinite(v)):
            raise ValueError(f"theta0 must be {self.n} finite numbers, got {v!r}")
        return v

    def _mat(self, P):
        P = np.array(P, dtype=float)
        if P.shape != (self.n, self.n) or not np.all(np.isfinite(P)):
            raise ValueError(f"P0 must be a finite {self.n}x{self.n} matrix, got shape {P.shape}")
        if not np.allclose(P, P.T, rtol=1e-9, atol=0.0):
            raise ValueError("P0 must be symmetric")
        try:
            np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            raise ValueError("P0 must be positive definite") from None
        return P

    def reset(self, theta0=None, P0=None) -> None:
        """Restart from (theta0, P0) (default: those given at construction)."""
        if theta0 is not None:
            self._theta0 = self._vec(theta0)
        if P0 is not None:
            self._P0 = self._mat(P0)
        self.theta[:] = self._theta0
        self.P[:] = self._P0
        self.n_trace_clips = 0
        self.n_covariance_resets = 0
        self.trace_clipped = False
        self.clip_scale = 1.0  # the factor the last update scaled P by (1: not clipped)

    def update(self, phi, y: float) -> float:
        """One step of (7)-(8) with regressor ``phi`` and target ``y``; returns the prior error."""
        if self._kernel is None:
            return self._update_numpy(phi, y)
        if type(phi) is not np.ndarray or phi.dtype != np.float64 or not phi.flags.c_contiguous:
            phi = np.ascontiguousarray(phi, dtype=float)
        err, code, scale = self._kernel(*self.kernel_state(phi, float(y)))
        self.record(code, scale)
        return err

    def kernel_state(self, phi, y: float):
        """The arguments of ``rls_jit.rls_update`` for one step on (phi, y): for a kernel that calls it."""
        tmax = math.inf if self.trace_max is None else self.trace_max
        return self.P, self.theta, phi, y, self.forgetting, tmax, self._P0, self._Pphi, self._k

    def record(self, code: int, scale: float) -> None:
        """The guards' flags and counts after a compiled step that returned ``code`` and ``scale``."""
        if code == rls_jit.RESET:
            self.n_covariance_resets += 1
            return
        self.trace_clipped = code == rls_jit.CLIPPED
        self.clip_scale = scale
        if self.trace_clipped:
            self.n_trace_clips += 1

    def _update_numpy(self, phi, y: float) -> float:
        """``update`` in numpy: the reference of the compiled kernel."""
        lam = self.forgetting
        P, th, Pphi, k = self.P, self.theta, self._Pphi, self._k
        np.dot(P, phi, out=Pphi)
        err = y - float(np.dot(phi, th))  # innovation  y_i - phi_i^T theta_{i-1}
        den = lam + float(np.dot(phi, Pphi))  # lambda + phi_i^T P_{i-1} phi_i
        if not (den > 0.0 and math.isfinite(den) and math.isfinite(err)):
            # P lost positive definiteness (round-off) or the data are bad: restart the covariance
            P[:] = self._P0
            self.n_covariance_resets += 1
            return err
        np.divide(Pphi, den, out=k)  # gain  K_i = P_{i-1} phi_i / den
        th += k * err  # (7)
        P -= np.outer(k, Pphi)  # (8): P_i = (P_{i-1} - K_i phi_i^T P_{i-1}) / lambda
        if lam != 1.0:
            P /= lam
        P += P.T  # keep P symmetric against round-off
        P *= 0.5
        self.trace_clipped = False
        self.clip_scale = 1.0
        if self.trace_max is not None:
            tr = float(np.trace(P))
            if tr > self.trace_max:
                self.clip_scale = self.trace_max / tr
                P *= self.clip_scale
                self.trace_clipped = True
                self.n_trace_clips += 1
        return err
