"""The time loop's warm BEM step compiled with numba (a dependency): the same algorithm as the numpy fast path
(``fast.FastKernel`` residual + ``solver.warm_secant`` + ``FastKernel.loads``), one element at a time in a compiled
loop instead of ~30 whole-array numpy calls per residual pass. The numpy path stays the reference:
``tests/test_aero_jit.py`` checks that both give the same roots, loads and evaluation counts.

Why element-wise gives the same numbers: the vectorised secant treats every element on its own except for two
global decisions (stop when all elements are accepted; fall back when any is not after ``SECANT_MAXIT``), which the
loop below takes the same way. An element accepted in one pass is frozen (zero step) in the numpy path, which
still evaluates it again at the same point; here it is skipped, and the loads reuse each element's last
evaluation (at its root) instead of a pass of their own: ~40 % fewer residual evaluations, the same numbers.
What can differ is the last bit of sin/cos/exp/acos (numba calls the C library, numpy its own SIMD routines) and
the summation order of the span integral: ~1e-16 relative per step.

``numba`` missing (or ``RTHM_MJ_NUMBA=0`` in the environment): ``available()`` is False and the numpy path runs
(``rthm_mj.aero.compiled``).
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.aero.bem import residual, solver
from rthm_mj.aero.bem.residual import BUHL_K, PHI_EPS
from rthm_mj.aero.compiled import available, njit, sources_digest

__all__ = ["JitKernel", "available"]

_XTOL = solver.XTOL
_FTOL = solver.FTOL
_FD_STEP = solver.FD_STEP
_SAFEGUARD_FROM = solver.SAFEGUARD_FROM
_PI = math.pi


@njit
def _buhl_1(k, f_loss):
    """Buhl's corrected axial induction for one element (``residual.buhl_induction``)."""
    fk2 = 2.0 * f_loss * k
    g3 = fk2 - (25.0 / 9.0 - 2.0 * f_loss)
    g2 = fk2 - f_loss * (4.0 / 3.0 - f_loss)
    if g2 < 0.0:
        g2 = 0.0
    sq = math.sqrt(g2)
    if abs(g3) < 1e-6:
        return 1.0 - 0.5 / max(sq, 1e-300)
    return (fk2 - 10.0 / 9.0 + f_loss - sq) / g3


@njit
def _acos_exp(x):
    """acos(exp(x)) for x <= 0 (Prandtl's loss factor, without its 2/pi). Below x = -38, exp(x) < 3.2e-17 is
    under half an ulp of pi/2 (1.1e-16), so acos(exp(x)) rounds to pi/2 itself: returned without the two calls
    (the hub loss of every node but the innermost few, the tip loss inboard)."""
    if x < -38.0:
        return 0.5 * _PI
    return math.acos(math.exp(x))


@njit(inline="always")
def polar(p, theta, off, table, inv_step, n_cells):
    """(cl, cd) of one element at inflow angle ``p``: ``PolarTable.lookup``, np.mod((alpha + pi) * inv_step,
    n_cells) then the linear interpolation in the cell, as numpy computes it (inlined into the kernels)."""
    x = ((p - theta) + _PI) * inv_step
    x = x % n_cells
    j = int(x)
    w = x - j
    row = off + j
    return table[row, 0] + w * table[row, 1], table[row, 2] + w * table[row, 3]


@njit(inline="always")
def fixed_node_loads(vy, theta, off, chord, table, inv_step, n_cells, rho):
    """(phi, fn, ft) of one of AeroDyn's fixed-induction nodes (a = 1, a' = 0; ``RotorBEM._fixed_loads``):
    phi = atan2(0, Vy), W = |Vy| (this kernel's and ``fallback_jit``'s)."""
    p = math.atan2(0.0, vy)
    cl, cd = polar(p, theta, off, table, inv_step, n_cells)
    q = 0.5 * rho * vy * vy * chord
    sp, cp = math.sin(p), math.cos(p)
    return p, q * (cl * cp + cd * sp), q * (cl * sp - cd * cp)


def _make_resid_1(sources: str):
    """``_resid_1`` as a closure over ``sources``, the digest of the files its constants come from (Buhl's
    threshold ``residual.BUHL_K``): numba freezes a kernel's globals and invalidates its cache on its own file
    only, and a caller compiled later links the cached callee (``rthm_mj.aero.compiled``)."""

    def _resid_1(p, i, n_loss, neg_c, sig4, kf, inv_step, xb, n_cells, off, table, inv_lambda, tan_ind, out):
        """Residual of element ``i`` at ``p`` (``FastKernel.residual``'s formula); ``out`` receives
        (sin, cos, cell weight, table row, cl, g = sigma' cl / (4F), 1 - a) for the loads."""
        _ = sources  # a closure cell: numba's cache key holds it
        s = math.sin(p)
        c = math.cos(p)
        inv_s = 1.0 / s
        fp = 1.0
        if n_loss >= 1:
            fp = _acos_exp(neg_c[0, i] * inv_s)
            if n_loss == 2:
                fp = fp * _acos_exp(neg_c[1, i] * inv_s)
            fs = sig4[i] / fp
        else:
            fs = sig4[i]
        x = p * inv_step
        x = x + xb[i]
        if x < 0.0 or x >= n_cells:
            x = x % n_cells
        j = int(x)
        x = x - j
        row = j + off[i]
        cl = table[row, 1] * x
        cl = cl + table[row, 0]
        g = fs * cl
        k = g * c
        k = k * inv_s
        k = k * inv_s
        if k > BUHL_K:
            a_b = _buhl_1(k, kf * fp if n_loss >= 1 else 1.0)
            r = s / (1.0 - a_b)
            one_m_a = 1.0 - a_b
        else:
            r = (k + 1.0) * s
            one_m_a = 1.0 / (1.0 + k)
        if tan_ind:
            rhs = (c - g) * inv_lambda[i]
        else:
            rhs = c * inv_lambda[i]
        out[0] = s
        out[1] = c
        out[2] = x
        out[3] = row
        out[4] = cl
        out[5] = g
        out[6] = one_m_a
        return r - rhs

    return _resid_1


_resid_1 = njit(_make_resid_1(sources_digest(residual, solver)))


def _make_warm_step(sources: str):
    """``_warm_step`` as a closure over ``sources`` (the solver's tolerances, ``_make_resid_1``)."""

    def _warm_step(
        vx,
        vy,
        theta,
        phi_prev,
        slope_prev,
        has_slope,
        live,
        fixed,
        n_loss,
        neg_c,
        sig4,
        kf,
        inv_step,
        n_cells,
        off,
        off_all,
        table,
        tan_ind,
        chord,
        chord_all,
        w_thrust,
        w_torque,
        w_thrust_all,
        w_torque_all,
        rho,
        eps,
        maxit,
        phi_out,
        phi_state_out,
        fn_out,
        ft_out,
        slope_out,
    ):
        """One warm solve and the loads. Returns (status, residual passes, thrust, torque): status 1 solved;
        0 the fast path does not apply (a live element without windmill inflow, or a previous root outside
        (0, pi/2]); -1 not converged in ``maxit`` passes. On status 1 fills phi_out (the returned angles),
        phi_state_out (the warm-start state: the fixed nodes keep atan2(vx, vy), as the numpy path), fn_out, ft_out
        and slope_out (the residual's slope at the live roots)."""
        _ = sources  # a closure cell: numba's cache key holds it
        n = live.size
        for m in range(n):
            i = live[m]
            if not (vx[i] > 0.0 and vy[i] > 0.0 and phi_prev[i] > 0.0 and phi_prev[i] <= 0.5 * _PI):
                return 0, 0, 0.0, 0.0
        lo = eps
        hi = 0.5 * _PI
        inv_lambda = np.empty(n)
        xb = np.empty(n)
        pa = np.empty(n)
        pb = np.empty(n)
        fa = np.empty(n)
        fb = np.empty(n)
        slope = np.empty(n)
        contra = np.empty(n)
        known = np.zeros(n, dtype=np.bool_)
        conv = np.zeros(n, dtype=np.bool_)
        work = np.empty((n, 7))  # each element's quantities at its last evaluation (its root, once accepted)
        for m in range(n):
            i = live[m]
            inv_lambda[m] = vx[i] / vy[i]
            xb[m] = (_PI - theta[i]) * inv_step
            pa[m] = phi_prev[i]
        for m in range(n):
            fa[m] = _resid_1(
                pa[m], m, n_loss, neg_c, sig4, kf, inv_step, xb, n_cells, off, table, inv_lambda, tan_ind, work[m]
            )
        passes = 1
        done = False
        root = pa
        if has_slope:
            allc = True
            for m in range(n):
                if not (abs(fa[m]) <= abs(slope_prev[m]) * _XTOL + _FTOL):
                    allc = False
                    break
            if allc:
                for m in range(n):
                    slope[m] = slope_prev[m]
                done = True
            else:
                for m in range(n):
                    pb[m] = pa[m] - fa[m] / slope_prev[m]
                    slope[m] = slope_prev[m]
        else:
            for m in range(n):
                pb[m] = pa[m] + _FD_STEP
                slope[m] = 0.0
        if not done:
            for m in range(n):
                pb[m] = min(max(pb[m], lo), hi)
            for it in range(maxit):
                for m in range(n):
                    # an element accepted in an earlier pass is frozen there (zero step): the numpy path evaluates
                    # it again at the same point and gets the same residual, so it is skipped here
                    if not conv[m]:
                        fb[m] = _resid_1(
                            pb[m],
                            m,
                            n_loss,
                            neg_c,
                            sig4,
                            kf,
                            inv_step,
                            xb,
                            n_cells,
                            off,
                            table,
                            inv_lambda,
                            tan_ind,
                            work[m],
                        )
                passes += 1
                allc = True
                for m in range(n):
                    dp = pb[m] - pa[m]
                    if dp != 0.0:
                        slope[m] = (fb[m] - fa[m]) / dp
                    conv[m] = abs(fb[m]) <= abs(slope[m]) * _XTOL + _FTOL
                    allc = allc and conv[m]
                if allc:
                    done = True
                    root = pb
                    break
                guard = it >= _SAFEGUARD_FROM
                for m in range(n):
                    if fa[m] * fb[m] < 0.0:
                        contra[m] = pa[m]
                        known[m] = True
                    slow = abs(fb[m]) > 0.5 * abs(fa[m])
                    step = fb[m] / slope[m] if (not conv[m] and slope[m] != 0.0) else 0.0
                    new_a = pb[m]
                    new_b = min(max(new_a - step, lo), hi)
                    if guard and known[m] and not conv[m]:
                        if (new_b - new_a) * (new_b - contra[m]) >= 0.0 or slow:
                            new_b = 0.5 * (new_a + contra[m])
                    pa[m] = new_a
                    fa[m] = fb[m]
                    pb[m] = new_b
            if not done:
                return -1, passes, 0.0, 0.0
        # loads of the live elements at the roots (FastKernel.loads), everything else zero, phi = atan2(vx, vy)
        for i in range(vx.size):
            phi_out[i] = math.atan2(vx[i], vy[i])
            phi_state_out[i] = phi_out[i]
            fn_out[i] = 0.0
            ft_out[i] = 0.0
        thrust = 0.0
        torque = 0.0
        half_rho = 0.5 * rho
        for m in range(n):
            i = live[m]
            p = root[m]
            wk = work[m]
            s, c, x, row, cl, g, one_m_a = wk[0], wk[1], wk[2], int(wk[3]), wk[4], wk[5], wk[6]
            cd = table[row, 2] + x * table[row, 3]
            one_p_ap = 1.0 / (1.0 - g / c) if tan_ind else 1.0
            w2 = (vx[i] * one_m_a) ** 2 + (vy[i] * one_p_ap) ** 2
            q = half_rho * w2 * chord[m]
            fn = q * (cl * c + cd * s)
            ft = q * (cl * s - cd * c)
            fn_out[i] = fn
            ft_out[i] = ft
            phi_out[i] = p
            phi_state_out[i] = p
            slope_out[m] = slope[m]
            thrust += fn * w_thrust[m]
            torque += ft * w_torque[m]
        # AeroDyn's fixed-induction nodes (a = 1, a' = 0)
        n_cells_f = float(n_cells)
        for m in range(fixed.size):
            i = fixed[m]
            p, fn, ft = fixed_node_loads(vy[i], theta[i], off_all[i], chord_all[i], table, inv_step, n_cells_f, rho)
            phi_out[i] = p
            fn_out[i] = fn
            ft_out[i] = ft
            thrust += fn * w_thrust_all[i]
            torque += ft * w_torque_all[i]
        return 1, passes, thrust, torque

    return _warm_step


_warm_step = njit(_make_warm_step(sources_digest(residual, solver)))


class JitKernel:
    """The compiled warm step for one ``RotorBEM`` (built from its numpy ``FastKernel``'s constants)."""

    def __init__(self, rotor, fk):
        self.rotor = rotor
        self.fk = fk
        n_all = rotor._r.size
        self.live = np.ascontiguousarray(fk.live, dtype=np.int64)
        self.fixed = np.array(rotor._fixed_idx, dtype=np.int64)  # copies: the rotor's own are read-only
        neg_c = fk.neg_c if fk.neg_c.shape[0] else np.zeros((1, fk.live.size))
        self.neg_c = np.ascontiguousarray(neg_c)
        self.n_loss = int(fk.neg_c.shape[0])
        self.off = np.ascontiguousarray(fk.off, dtype=np.int64)
        self.off_all = np.array(rotor._offsets, dtype=np.int64)
        self.table = np.ascontiguousarray(fk.table)
        self.consts = (
            self.live,
            self.fixed,
            self.n_loss,
            self.neg_c,
            np.ascontiguousarray(fk.sig4),
            float(fk.kf),
            float(fk.inv_step),
            int(fk.n_cells),
            self.off,
            self.off_all,
            self.table,
            bool(fk.tan_ind),
            np.ascontiguousarray(fk.chord),
            np.array(rotor._chord),
            np.ascontiguousarray(fk.w_thrust),
            np.ascontiguousarray(fk.w_torque),
            np.array(rotor._w_thrust),
            np.array(rotor._w_torque),
            float(fk.rho),
        )
        #: what the compiled bracketed fallback (``fallback_jit``) needs beyond ``consts``: sigma', the tip and
        #: hub constants and the live mask (1.0 / 0.0) of every element
        self.fallback_consts = (
            np.array(rotor._sigma_p),
            np.array(rotor._tip_c),
            np.array(rotor._hub_c),
            rotor._live.astype(float),
        )
        self._empty_slope = np.zeros(self.live.size)
        self._empty_phi = np.zeros(n_all)
        self.n_all = n_all

    def warm_loads(self, vx, vy, theta, phi_prev, slope_prev):
        """(status, passes, thrust, torque, fn, ft, phi, phi_state, slope): see ``_warm_step``."""
        n = self.n_all
        phi = np.empty(n)
        phi_state = np.empty(n)
        fn = np.empty(n)
        ft = np.empty(n)
        slope = np.empty(self.live.size)
        has = slope_prev is not None
        status, passes, thrust, torque = _warm_step(
            vx,
            vy,
            theta,
            phi_prev,
            slope_prev if has else self._empty_slope,
            has,
            *self.consts,
            PHI_EPS,
            solver.SECANT_MAXIT,
            phi,
            phi_state,
            fn,
            ft,
            slope,
        )
        return status, passes, thrust, torque, fn, ft, phi, phi_state, slope
