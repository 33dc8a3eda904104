"""Instrumental-variable (IV) estimation for a regression whose regressors carry measurement noise.

With y_k = phi_k^T theta and the regressor measured with noise, phi_k = phi0_k + w_k, least squares converges to
(E phi phi^T)^-1 E phi y = (R0 + R_w)^-1 R0 theta, not theta (errors in variables; for (A1) of the adaptive
compensator the noise is the load-cell noise in the measured-force columns). Instruments z_k that are correlated
with phi0_k but not with w_k give the consistent estimate from the moment equations
    A theta = b,   A = sum_k lambda^(N-k) z_k phi_k^T,   b = sum_k lambda^(N-k) z_k y_k
(Soderstrom & Stoica, *System Identification*, Prentice Hall 1989, Ch. 8 (basic and extended IV, consistency
conditions E z w^T = 0 and E z phi0^T of full rank) and Sec. 9.4 (recursive IV with forgetting)).

Where A is singular or nearly so (directions of theta that the data do not determine: e.g. a model with more
parameters than the system needs, whose regressor is rank deficient), the IV solution is arbitrary there and a
recursive IV wanders along that direction (its covariance is not positive definite: nothing pins it). So the
estimate here is the Tikhonov-regularised IV anchored at a least-squares recursion run beside it:
    theta = argmin ||A theta - b||^2 + mu^2 ||theta - theta_LS||^2,   mu = ridge * ||A||_F,
solved through the SVD A = U S V^T: theta = theta_LS + V diag(s / (s^2 + mu^2)) U^T (b - A theta_LS). In the
directions the instruments determine (s >> mu) it is the IV solution; in those they do not (s << mu) it keeps the
least-squares value, whose recursion carries the guards (trace bound, covariance restart).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from rthm_mj.compensation import rls_jit
from rthm_mj.compensation.base import check_range
from rthm_mj.compensation.rls import RecursiveLeastSquares, offline_start


@functools.cache
def _gesdd():
    """LAPACK's divide-and-conquer SVD, called directly: half the cost of numpy's wrapper for a 5 x 5 matrix
    (scipy.linalg looked up on first use, not with the package: ``rthm --help`` stays fast)."""
    from scipy.linalg import lapack

    return lapack.get_lapack_funcs("gesdd", (np.zeros((1, 1)),))


def instrumental_start(Phi, Y, Z, *, cond_max: float = 1e12):
    """Batch IV start (two-stage least squares: the extended IV of Soderstrom & Stoica 1989, Sec. 8.1, with the
    weighting (Z^T Z)^-1): the regressors are replaced by their least-squares projection Phi^ = Z (Z^T Z)^-1 Z^T Phi
    onto the instruments Z (L x nz, nz >= n, uncorrelated with the regressors' noise), and
    theta0 = (Phi^T Phi^)^-1 Phi^T Y = (Phi^ T Phi^)^-1 Phi^ T Y: that is ``offline_start(Phi^, Y)``, with its
    regularisation and flags. Returns (theta0, P0, info, Phi^); Phi^ T Phi^ = P0^-1 (before regularisation) is the
    information of the start. Regressor columns that are themselves instruments project onto themselves."""
    Phi = np.asarray(Phi, dtype=float)
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or Phi.ndim != 2 or Z.shape[0] != Phi.shape[0] or Z.shape[1] < Phi.shape[1]:
        raise ValueError(f"instruments must be (L, nz) with L = {Phi.shape[0]} and nz >= {Phi.shape[1]}, got {Z.shape}")
    if not np.all(np.isfinite(Z)):
        raise ValueError("identification data contain NaN or inf")
    coef, *_ = np.linalg.lstsq(Z, Phi, rcond=None)
    Phi_hat = Z @ coef
    theta0, P0, info = offline_start(Phi_hat, Y, cond_max=cond_max)
    return theta0, P0, info, Phi_hat


class InstrumentalVariables:
    """IV estimate with exponential forgetting, Tikhonov-anchored at a least-squares recursion beside it.

    Parameters
    ----------
    n, forgetting : number of parameters, lambda in [0.9, 1].
    theta_ls0, P_ls0 : start of the least-squares recursion (the anchor; ``RecursiveLeastSquares``).
    A0, b0 : start of the IV moments (e.g. Phi^ T Phi and Phi^ T Y of ``instrumental_start``; A0 = P_ls0^-1 and
        b0 = A0 theta0 without an identification record).
    ridge : mu / ||A||_F of the anchoring (module docstring), in (0, 1e-3]. Default 1e-10: above the round-off
        of the SVD (~1e-16 ||A||) and below the weakest direction the closed-loop data determine.
    trace_max : the anchor's trace(P) bound (None: none). When it clips, the IV moments are scaled by the same
        factor (the information both hold grows alike); when the anchor restarts its covariance, the moments
        restart at A0 about the present estimate.

    ``theta`` is the IV estimate; ``P``, ``trace_clipped``, ``n_trace_clips``, ``n_covariance_resets`` are the
    anchor's (the guards live there).
    """

    def __init__(self, n, forgetting, *, theta_ls0, P_ls0, A0, b0, ridge: float = 1e-10, trace_max=None, compiled=True):
        self.ls = RecursiveLeastSquares(
            n, forgetting, theta0=theta_ls0, P0=P_ls0, trace_max=trace_max, compiled=compiled
        )
        # the compiled moments and solve (rls_jit: the same arithmetic), or None: the numpy path
        self._kernels = rls_jit.KERNELS if compiled else None
        self.n = self.ls.n
        self.forgetting = self.ls.forgetting
        self.ridge = check_range("ridge", ridge, 1e-300, 1e-3)
        A0 = np.array(A0, dtype=float)
        b0 = np.array(b0, dtype=float).reshape(-1)
        if (
            A0.shape != (self.n, self.n)
            or b0.shape != (self.n,)
            or not (np.all(np.isfinite(A0)) and np.all(np.isfinite(b0)))
        ):
            raise ValueError(f"A0 must be a finite {self.n}x{self.n} matrix and b0 {self.n} finite numbers")
        self._A0, self._b0 = A0, b0
        self.A = np.empty_like(A0)
        self.b = np.empty_like(b0)
        self.theta = np.empty(self.n)
        self.reset()

    @property
    def trace_max(self):
        return self.ls.trace_max

    @trace_max.setter
    def trace_max(self, value) -> None:
        self.ls.trace_max = value

    @property
    def P(self):
        return self.ls.P

    @property
    def trace_clipped(self) -> bool:
        return self.ls.trace_clipped

    @property
    def n_trace_clips(self) -> int:
        return self.ls.n_trace_clips

    @property
    def n_covariance_resets(self) -> int:
        return self.ls.n_covariance_resets

    def reset(self, P0=None, A0=None) -> None:
        """Restart from the start values (``P0``: a new anchor covariance; ``A0``: new start moments about the
        present start estimate)."""
        self.ls.reset(P0=P0)
        if A0 is not None:
            theta = self._solve_start()
            self._A0 = np.array(A0, dtype=float)
            self._b0 = self._A0 @ theta
        self.A[:] = self._A0
        self.b[:] = self._b0
        self.theta[:] = self._solve_start()

    def _solve_start(self):
        return self._solve(self._A0, self._b0, self.ls._theta0)

    def _solve(self, A, b, anchor):
        U, s, Vt, info = _gesdd()(A)
        if info != 0:  # the SVD did not converge (non-finite moments): keep the anchor
            return anchor.copy()
        mu2 = (self.ridge * float(np.sqrt(np.dot(s, s)))) ** 2
        r = U.T @ (b - A @ anchor)
        return anchor + Vt.T @ (s * r / (s * s + mu2))

    def update(self, phi, y: float, z) -> None:
        """One step with regressor ``phi``, target ``y`` and instruments ``z``."""
        lam = self.forgetting
        ls, A, b = self.ls, self.A, self.b
        resets = ls.n_covariance_resets
        ls.update(phi, y)
        if ls.n_covariance_resets != resets:  # bad data or a lost P: restart the moments about the estimate
            A[:] = self._A0
            b[:] = self._A0 @ self.theta
            return
        if self._kernels is not None:
            moments, solve = self._kernels.iv_moments, self._kernels.iv_solve
            z = np.ascontiguousarray(z, dtype=float)
            phi = np.ascontiguousarray(phi, dtype=float)
            U, s, Vt, ss = moments(A, b, z, phi, float(y), lam, ls.clip_scale if ls.trace_clipped else 1.0)
            if math.isfinite(ss):
                solve(A, b, ls.theta, U, s, Vt, (self.ridge * math.sqrt(ss)) ** 2, self.theta)
            elif math.isfinite(float(np.sum(ls.theta))):  # moments not finite: the numpy path keeps the anchor
                self.theta[:] = ls.theta
            return
        A *= lam
        A += np.outer(z, phi)
        b *= lam
        b += np.asarray(z) * y
        if ls.trace_clipped:
            A /= ls.clip_scale
            b /= ls.clip_scale
        theta = self._solve(A, b, ls.theta)
        if np.all(np.isfinite(theta)):
            self.theta[:] = theta
        elif math.isfinite(float(np.sum(ls.theta))):
            self.theta[:] = ls.theta
