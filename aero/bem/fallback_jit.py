"""The rotor's bracketed fallback step compiled whole (numba, ``rthm_mj.aero.compiled``): the solve
``RotorBEM._solve_bracketed`` (the compiled brackets and Illinois iteration of ``bracket_jit``), the slope for the
next warm step (``RotorBEM._root_slope``) and the loads of ``RotorBEM.loads`` after it (``PolarTable.lookup`` +
``inflow_residual``'s inductions, the propeller brake included, AeroDyn's fixed-induction nodes, the span sums).

Why: the warm secant does not apply where an element's root has left Ning's first interval (a tip element in a
turbulent lull keeps a propeller-brake root at phi ~ -1 deg for a few steps; an element whose tangential inflow
turned negative keeps one beyond pi/2), or where it does not converge. On LC2 that is ~30 steps of the test and
as many look-aheads, in bursts; in numpy around the compiled root finding each cost 0.6-1.5 ms, the slowest
exchanges of a run (issue 12: an exchange's p99). Here one compiled call does it all (~0.15 ms).

Every formula is the numpy path's, in its order (quoted beside it), so the numbers are the same wherever numba's
sin, cos, exp, acos and atan2 (the C library's) round as numpy's do, as for ``bracket_jit`` and ``jit``;
``tests/test_aero_fallback_jit.py`` compares the two. The span sums are ``np.dot`` (BLAS, as numpy's ``@``).
Where the case is not plain (no element with windmill inflow; no bracket or no convergence, which the numpy
path then names in its error), the kernel returns status 0 and touches nothing the caller keeps.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.aero.bem import bracket_jit, jit, residual, solver
from rthm_mj.aero.bem.residual import BUHL_K
from rthm_mj.aero.compiled import available, njit, sources_digest

_PI = math.pi
_LOSS_K = (2.0 / np.pi) ** 2  # inflow_residual: (2 / pi)^2 acos(...) acos(...)
_SLOPE_STEP = solver.SLOPE_STEP
_HALF_PI = 0.5 * np.pi

_bracketed = bracket_jit.bracketed
_resid_1 = jit._resid_1
_buhl_a = bracket_jit.buhl_a
_polar = jit.polar
_fixed_node_loads = jit.fixed_node_loads


def _make_fallback(sources: str):
    """``_fallback`` as a closure over ``sources`` (the digest of the files whose kernels and constants it uses:
    numba's cache key, ``rthm_mj.aero.compiled``)."""

    def _fallback(
        vx,
        vy,
        theta,
        warm,
        phi_prev,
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
        sigma_p,
        tip_c,
        hub_c,
        live_f,
        phi_out,
        phi_state_out,
        fn_out,
        ft_out,
        slope_out,
    ):
        """Bracketed solve and loads of every element. ``live`` (indices), ``live_f`` (1.0 live, 0.0 not, every
        element), the rest as ``jit._warm_step``'s constants plus sigma', tip and hub constants of every element.
        Returns (status, bracket residual calls, slope_ok, thrust, torque): status 1 done, outputs filled
        (phi_state_out: the new warm start, phi_out: the returned angles, slope_out: valid where slope_ok);
        0 not done (outputs undefined)."""
        _ = sources  # a closure cell: numba's cache key holds it
        n = vx.size
        # RotorBEM._solve_bracketed: phi = arctan2(vx, vy); active = live & (vx > 0) & (vy > 0)
        act = np.empty(n, dtype=np.int64)
        n_act = 0
        for i in range(n):
            phi_state_out[i] = math.atan2(vx[i], vy[i])
            if live_f[i] != 0.0 and vx[i] > 0.0 and vy[i] > 0.0:
                act[n_act] = i
                n_act += 1
        if n_act == 0:  # the numpy path returns before the slope: left to it
            return 0, 0, False, 0.0, 0.0
        vxa = np.empty(n_act)
        vya = np.empty(n_act)
        tha = np.empty(n_act)
        sga = np.empty(n_act)
        tpa = np.empty(n_act)
        hba = np.empty(n_act)
        ofa = np.empty(n_act, dtype=np.int64)
        p0 = np.empty(n_act if warm else 0)
        for m in range(n_act):
            i = act[m]
            vxa[m], vya[m], tha[m] = vx[i], vy[i], theta[i]
            sga[m], tpa[m], hba[m], ofa[m] = sigma_p[i], tip_c[i], hub_c[i], off_all[i]
            if warm:
                p0[m] = phi_prev[i]
        root = np.empty(n_act)
        status, calls = _bracketed(warm, p0, vxa, vya, tha, sga, tpa, hba, ofa, table, inv_step, n_cells, tan_ind, root)
        if status != 1:
            return 0, calls, False, 0.0, 0.0
        for m in range(n_act):
            phi_state_out[act[m]] = root[m]
        # RotorBEM._root_slope: FastKernel.prepare (every live element with windmill inflow and its root in
        # (0, pi/2]), then (residual(phi + SLOPE_STEP) - residual(phi)) / SLOPE_STEP
        n_live = live.size
        slope_ok = True
        for m in range(n_live):
            i = live[m]
            if not (vx[i] > 0.0 and vy[i] > 0.0):
                slope_ok = False
        if slope_ok:
            for m in range(n_live):
                q = phi_state_out[live[m]]
                if not (q > 0.0 and q <= _HALF_PI):
                    slope_ok = False
        if slope_ok:
            inv_lambda = np.empty(n_live)
            xb = np.empty(n_live)
            work = np.empty(7)
            for m in range(n_live):
                i = live[m]
                inv_lambda[m] = vx[i] / vy[i]
                xb[m] = (_PI - theta[i]) * inv_step
            args = (n_loss, neg_c, sig4, kf, inv_step, xb, n_cells, off, table, inv_lambda, tan_ind, work)
            for m in range(n_live):
                p = phi_state_out[live[m]]
                f0 = _resid_1(p, m, *args)
                f1 = _resid_1(p + _SLOPE_STEP, m, *args)
                slope_out[m] = (f1 - f0) / _SLOPE_STEP
        # RotorBEM.loads after the bracketed solve
        half_rho = 0.5 * rho
        for i in range(n):
            p = phi_state_out[i]
            phi_out[i] = p
            cl, cd = _polar(p, theta[i], off_all[i], table, inv_step, n_cells)
            active = live_f[i] != 0.0 and vx[i] > 0.0 and vy[i] > 0.0
            # inflow_residual on np.where(active, vx, 1.0), np.where(active, vy, 1.0); a, a' zeroed where inactive
            sphi = math.sin(p)
            cphi = math.cos(p)
            a = 0.0
            ap = 0.0
            if active:
                asphi = abs(sphi)
                f_loss = _LOSS_K * math.acos(math.exp(-tip_c[i] / asphi)) * math.acos(math.exp(-hub_c[i] / asphi))
                k = sigma_p[i] * (cl * cphi) / (4.0 * f_loss * sphi * sphi)
                if p > 0.0:
                    if k > BUHL_K:  # buhl_induction(k, f_loss)
                        a = _buhl_a(k, f_loss)
                    else:
                        a = k / (1.0 + k)
                else:  # the propeller brake: a = k / (k - 1) for k > 1, else 0
                    a = k / (k - 1.0) if k > 1.0 else 0.0
                if tan_ind:
                    ct_term = sigma_p[i] * (cl * sphi) / (4.0 * f_loss * sphi)
                    kp = ct_term / (1e-300 if cphi == 0.0 else cphi)
                    ap = kp / (1.0 - kp)
            ua = vx[i] * (1.0 - a)
            ut = vy[i] * (1.0 + ap)
            w2 = ua * ua + ut * ut  # (vx (1 - a))**2 + (vy (1 + a'))**2
            q = half_rho * w2 * chord_all[i] * live_f[i]
            fn_out[i] = q * (cl * cphi + cd * sphi)
            ft_out[i] = q * (cl * sphi - cd * cphi)
        # AeroDyn's fixed-induction nodes (a = 1, a' = 0)
        for m in range(fixed.size):
            i = fixed[m]
            p, fn, ft = _fixed_node_loads(vy[i], theta[i], off_all[i], chord_all[i], table, inv_step, n_cells, rho)
            phi_out[i] = p
            fn_out[i] = fn
            ft_out[i] = ft
        thrust = np.dot(fn_out, w_thrust_all)  # fn @ w_thrust
        torque = np.dot(ft_out, w_torque_all)
        return 1, calls, slope_ok, thrust, torque

    return _fallback


fallback = (
    njit(_make_fallback(sources_digest(bracket_jit, jit, residual, solver)), error_model="numpy")
    if available() and _bracketed is not None
    else None
)


def residual_calls(calls: int, slope_ok: bool) -> int:
    """The residual evaluations of one ``fallback`` call as ``RotorBEM`` counts its bracketed solve: the solve's
    ``calls`` and, where the slope was made, its two passes (``RotorBEM._root_slope``)."""
    return calls + (2 if slope_ok else 0)


def fallback_loads(kernel, vx, vy, theta, warm: bool, phi_prev):
    """``RotorBEM``'s bracketed solve, slope and loads by the compiled ``fallback``, for the rotor whose compiled warm
    step is ``kernel`` (``jit.JitKernel``): (thrust, torque, fn, ft, phi, phi_state, slope or None, residual
    calls), or None where it does not run (no numba) or the case is not plain (the numpy path then runs and names
    it). ``warm``: start from the previous roots ``phi_prev`` (else Ning's full search)."""
    if fallback is None:
        return None
    n = kernel.n_all
    phi = np.empty(n)
    phi_state = np.empty(n)
    fn = np.empty(n)
    ft = np.empty(n)
    slope = np.empty(kernel.live.size)
    status, calls, slope_ok, thrust, torque = fallback(
        vx,
        vy,
        theta,
        warm,
        phi_prev if warm else kernel._empty_phi,
        *kernel.consts,
        *kernel.fallback_consts,
        phi,
        phi_state,
        fn,
        ft,
        slope,
    )
    if status != 1:
        return None
    return thrust, torque, fn, ft, phi, phi_state, slope if slope_ok else None, residual_calls(calls, slope_ok)
