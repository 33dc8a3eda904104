"""The bracketed BEM solve compiled with numba (``rthm_mj.aero.compiled``): ``solver.warm_brackets`` (or
``cold_brackets``) and ``solver.illinois`` on ``RotorBEM._resid`` (``PolarTable.lookup`` + ``inflow_residual``),
element by element, for the rotors whose warm step is compiled (uniform polar table, no drag in the induction).

The time loop falls back to this solve where the warm secant does not apply: an element whose tangential inflow
turned negative (a lateral gust at the blade root) keeps a root beyond pi/2 for a few steps, and every step then
needs it (~50 steps of a 380 s LC2 run, test, look-ahead and reference together). In numpy one such solve costs
~4 ms (~20 residual passes of ~40 array calls each), twenty rotor steps; compiled, ~0.1 ms.

Every formula is the numpy path's, in its order (quoted beside it), and the iteration takes the same global
decisions (a bracket width tried for the elements still without a sign change, Illinois until every element has
converged), so the roots are those of the numpy path to the last bit wherever numba's sin, cos, exp and acos (the
C library's) round as numpy's do; ``tests/test_aero_jit.py`` compares the two. Where no bracket is found or
Illinois does not converge, it returns no result: the numpy path then runs and raises its error.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.aero.bem import residual, solver
from rthm_mj.aero.bem.residual import BUHL_K, PHI_EPS
from rthm_mj.aero.compiled import available, njit, sources_digest

_XTOL = solver.XTOL
_FTOL = solver.FTOL
_MAXIT = solver.MAXIT
_WIDTHS = solver.WARM_HALF_WIDTHS
_PI = np.pi
_LOSS_K = (2.0 / np.pi) ** 2  # inflow_residual: (2 / pi)^2 acos(...) acos(...)


# x / 0 is inf (numpy's arithmetic), not an exception; inlined into its caller: compiled (and cached) with it
@njit(error_model="numpy", inline="always")
def buhl_a(k, f_loss):
    """``residual.buhl_induction``'s axial induction of one element with k above ``BUHL_K``, each line as numpy
    computes it (also the fallback's loads, ``fallback_jit``)."""
    fk2 = 2.0 * f_loss * k
    g1 = fk2 - (10.0 / 9.0 - f_loss)
    g2 = max(fk2 - f_loss * (4.0 / 3.0 - f_loss), 0.0)
    g3 = fk2 - (25.0 / 9.0 - 2.0 * f_loss)
    sq = math.sqrt(g2)
    return 1.0 - 0.5 / max(sq, 1e-300) if abs(g3) < 1e-6 else (g1 - sq) / g3


def _make_resid(sources: str):
    """``_resid`` as a closure over ``sources``, the digest of the file its Buhl threshold comes from
    (``residual.BUHL_K``): compiled on its own (not inlined at its five call sites: ~1.4 s less to compile
    after an install, the same arithmetic), so its cache key must follow that file (``rthm_mj.aero.compiled``)."""

    def _resid(p, element, table, inv_step, n_cells, tan_ind):
        """``RotorBEM._resid`` of one element at ``p``: ``PolarTable.lookup`` (uniform) then ``inflow_residual``'s
        residual without drag in the induction, each line as numpy computes it. ``element``: (vx, vy, theta,
        sigma', tip_c, hub_c, polar row offset)."""
        _ = sources  # a closure cell: numba's cache key holds it
        vx, vy, theta, sig, tip_c, hub_c, off = element
        x = ((p - theta) + math.pi) * inv_step  # lookup: np.mod((alpha + pi) * inv_step, n_cells)
        x = x % n_cells
        j = int(x)  # x.astype(np.intp)
        w = x - j
        row = off + j
        cl = table[row, 0] + w * table[row, 1]
        sphi = math.sin(p)
        cphi = math.cos(p)
        asphi = abs(sphi)
        f_loss = _LOSS_K * math.acos(math.exp(-tip_c / asphi)) * math.acos(math.exp(-hub_c / asphi))
        cn = cl * cphi
        k = sig * cn / (4.0 * f_loss * sphi * sphi)
        if p > 0.0:
            if k > BUHL_K:
                a = buhl_a(k, f_loss)
            else:
                a = k / (1.0 + k)
            lhs = sphi / (1.0 - a)
        else:  # the propeller brake: sin(phi) (1 - k)
            lhs = sphi * (1.0 - k)
        inv_lambda = vx / vy
        if tan_ind:
            ct = cl * sphi
            ct_term = sig * ct / (4.0 * f_loss * sphi)
            rhs = (cphi - ct_term) * inv_lambda
        else:
            rhs = cphi * inv_lambda
        return lhs - rhs

    return _resid


_resid = njit(_make_resid(sources_digest(residual)), error_model="numpy")


def _make_bracketed(sources: str):
    """``_bracketed`` as a closure over ``sources``, the digest of the files its constants come from (solver
    tolerances, Buhl's threshold): numba freezes a kernel's globals and invalidates its cache on its own file only
    (``rthm_mj.aero.compiled``)."""

    def _bracketed(warm, p0, vx, vy, theta, sig, tip_c, hub_c, off, table, inv_step, n_cells, tan_ind, root):
        """Roots of the elements given (``RotorBEM._solve_bracketed``'s active ones) into ``root``: ``warm``, the warm
        brackets about the previous roots ``p0`` first, as ``solver.warm_brackets``; else Ning's full search. Returns
        (status, residual calls): status 1 solved; 0 an element without a bracket or Illinois not converged."""
        _ = sources  # a closure cell: numba's cache key holds it
        n = vx.size
        lo = np.empty(n)
        hi = np.empty(n)
        flo = np.empty(n)
        fhi = np.empty(n)
        bad = np.ones(n, dtype=np.bool_)
        calls = 0
        if warm:
            first = np.empty(n, dtype=np.bool_)
            r_lo = np.empty(n)
            r_hi = np.empty(n)
            for m in range(n):
                q = p0[m]
                r_lo[m] = 0.5 * _PI if q > 0.5 * _PI else (PHI_EPS if q > 0.0 else -0.25 * _PI)
                r_hi[m] = _PI - PHI_EPS if q > 0.5 * _PI else (0.5 * _PI if q > 0.0 else -PHI_EPS)
                first[m] = q > 0.0 and q <= 0.5 * _PI
            for width in _WIDTHS:
                any_trial = False
                for m in range(n):
                    if bad[m] and first[m]:
                        any_trial = True
                if not any_trial:
                    break
                calls += 2
                any_bad = False
                for m in range(n):
                    if bad[m] and first[m]:
                        a = p0[m]
                        l1 = min(max(a - width, r_lo[m]), r_hi[m])  # np.clip(p0 - width, r_lo, r_hi)
                        h1 = min(max(a + width, r_lo[m]), r_hi[m])
                        e = (vx[m], vy[m], theta[m], sig[m], tip_c[m], hub_c[m], off[m])
                        fl1 = _resid(l1, e, table, inv_step, n_cells, tan_ind)
                        fh1 = _resid(h1, e, table, inv_step, n_cells, tan_ind)
                        lo[m], hi[m], flo[m], fhi[m] = l1, h1, fl1, fh1
                        bad[m] = not (fl1 * fh1 <= 0.0)
                    any_bad = any_bad or bad[m]
                if not any_bad:
                    break
        any_bad = False
        for m in range(n):
            any_bad = any_bad or bad[m]
        if any_bad:  # solver.full_brackets on the elements still without one (cold_brackets)
            found = np.zeros(n, dtype=np.bool_)
            for a, b in ((PHI_EPS, 0.5 * _PI), (-0.25 * _PI, -PHI_EPS), (0.5 * _PI, _PI - PHI_EPS)):
                calls += 2
                all_found = True
                for m in range(n):
                    if bad[m] and not found[m]:
                        e = (vx[m], vy[m], theta[m], sig[m], tip_c[m], hub_c[m], off[m])
                        fa = _resid(a, e, table, inv_step, n_cells, tan_ind)
                        fb = _resid(b, e, table, inv_step, n_cells, tan_ind)
                        if fa * fb <= 0.0:
                            lo[m], hi[m], flo[m], fhi[m] = a, b, fa, fb
                            found[m] = True
                    all_found = all_found and (found[m] or not bad[m])
                if all_found:
                    break
            for m in range(n):
                if bad[m] and not found[m]:
                    return 0, calls
        # solver.illinois
        side = np.zeros(n)
        for _ in range(_MAXIT):
            calls += 1
            all_conv = True
            for m in range(n):
                a, b, fa, fb = lo[m], hi[m], flo[m], fhi[m]
                denom = fb - fa
                c = (a * fb - b * fa) / denom if denom != 0.0 else 0.5 * (a + b)
                e = (vx[m], vy[m], theta[m], sig[m], tip_c[m], hub_c[m], off[m])
                fc = _resid(c, e, table, inv_step, n_cells, tan_ind)
                done_c = abs(fc) <= _FTOL
                in_left = fa * fc < 0.0
                in_right = not in_left and not done_c
                if in_left and side[m] == 1.0:
                    fa = 0.5 * fa
                if in_left:
                    b = c
                    fb = fc
                if in_right and side[m] == -1.0:
                    fb = 0.5 * fb
                if in_right:
                    a = c
                    fa = fc
                if in_left:
                    side[m] = 1.0
                elif in_right:
                    side[m] = -1.0
                lo[m], hi[m], flo[m], fhi[m] = a, b, fa, fb
                root[m] = c
                all_conv = all_conv and (done_c or abs(b - a) <= _XTOL)
            if all_conv:
                return 1, calls
        return 0, calls

    return _bracketed


bracketed = njit(_make_bracketed(sources_digest(solver, residual)), error_model="numpy") if available() else None
