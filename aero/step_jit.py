"""The rotor step's numerics in one compiled call (numba, ``rthm_mj.aero.compiled``): where every element is
(``ElementPoints.at``), the wind there (``WindField.uvw_at``'s compiled gather, each element at its own advected
data time), its inflow relative to the moving hub (``ElementPoints.inflow``), the pitch added to the twist, and
the warm BEM solve with the loads summed to thrust and torque (``bem.jit``'s warm step, called as it is).

The same arithmetic in the same order as the path it replaces, element by element (that path's numpy lines are
quoted beside each formula below), so the numbers are the same to the last bit (``tests/test_aero_step_jit.py``
holds it); what it saves is the ~40 Python and numpy calls on 57-element arrays around the compiled BEM, a third
of a step. The sines and cosines of the element azimuths stay numpy's (``AeroSubstructure._loads_now``): numpy's
SIMD sin/cos need not round as the C library's that compiled code calls.

Where the warm step does not apply (a live element without windmill inflow, a previous root outside Ning's first
interval) or does not converge, the kernel runs the bracketed solve and its loads itself (``bem.fallback_jit``,
the same numbers as ``RotorBEM.loads``' own fallback) and counts what that counts. Where the case is not plain
at all (a point outside the grid or the record; no bracket), it returns no result and the substructure's own path
runs instead: it names the error, as without the compiled step.
"""

from __future__ import annotations

import numpy as np

from rthm_mj.aero.bem import bracket_jit, fallback_jit, jit, residual, solver
from rthm_mj.aero.bem.residual import PHI_EPS
from rthm_mj.aero.compiled import available, njit, sources_digest
from rthm_mj.aero.wind import gather
from rthm_mj.aero.wind.field import WindField

#: the kernel's status where a point is outside the wind's grid or record (the numpy path then names it)
NOT_PLAIN = -10

_warm_step = jit._warm_step
_fallback = fallback_jit.fallback
_gather_x3 = gather.gather_x3


def _make_step_loads(callees: str):
    """``_step_loads`` as a closure over ``callees``, the digest of the files whose kernels it calls (in numba's
    cache key: ``rthm_mj.aero.compiled``)."""

    def _step_loads(
        sin_psi,
        cos_psi,
        t,
        v_hub,
        omega,
        pitch,
        geo,
        coef,
        u,
        v,
        w,
        offset,
        mean,
        dt,
        periodic,
        y0,
        dy,
        z0,
        dz,
        ny,
        nz,
        tol,
        phi_prev,
        slope_prev,
        has_slope,
        bem,
        fb,
        maxit,
        pts,
        uvw,
        flow,
        phi_out,
        phi_state_out,
        fn_out,
        ft_out,
        slope_out,
    ):
        """(status, passes, thrust, torque, warm status, bracket calls, slope_ok) of one step: status 1 solved
        (the outputs filled), ``NOT_PLAIN``, or the warm step's own 0 / -1 where the bracketed fallback did not
        solve it either. Warm status: 1 the warm step solved it (``bem.jit._warm_step``), else its 0 / -1 and the
        fallback (``bem.fallback_jit``) solved it with that many residual calls, its slope valid where slope_ok;
        passes: the warm step's. ``geo`` rows: x0, x_cos, y_sin, z0, z_cos, omega r cos(precone),
        twist; ``coef``: the five n and two e_t coefficients of ``ElementPoints``; ``pts`` (3, n) and ``uvw`` (3, n)
        scratch for the points and the wind, ``flow`` (3, n) for vx, vy, theta."""
        _ = callees  # a closure cell: numba's cache key holds it
        n = sin_psi.size
        x, y, z = pts[0], pts[1], pts[2]
        x0, x_cos, y_sin, z0e, z_cos, omega_r, twist = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6]
        for i in range(n):
            x[i] = x_cos[i] * cos_psi[i] + x0[i]  # x = _x_cos * cos_psi; x += _x0
            y[i] = y_sin[i] * sin_psi[i]  # y = _y_sin * sin_psi
            z[i] = z_cos[i] * cos_psi[i] + z0e[i]  # z = _z_cos * cos_psi; z += _z0
        if _gather_x3(u, v, w, t, offset, mean, dt, periodic, x, y, z, y0, dy, z0, dz, ny, nz, tol, uvw) != -1:
            return NOT_PLAIN, 0, 0.0, 0.0, NOT_PLAIN, 0, False
        n0, n_cos, n_y, n_z0, n_zcos, st, ct = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5], coef[6]
        vx, vy, theta = flow[0], flow[1], flow[2]
        # a WindField's samples are finite (its data is, checked when it is made and read-only; the weights are
        # bounded), so the substructure's check of the wind for non-finite values has nothing to find here
        for i in range(n):
            uu, vv, ww = uvw[0, i], uvw[1, i], uvw[2, i]
            ur = uu - v_hub  # np.subtract(u, v_hub, out=_u)
            s, c = sin_psi[i], cos_psi[i]
            # vx = (n0 + n_cos cos_psi) u; vx += (n_y sin_psi) v; vx += (n_z0 + n_zcos cos_psi) w
            vx[i] = ((n0 + n_cos * c) * ur + (n_y * s) * vv) + (n_z0 + n_zcos * c) * ww
            # vy = (st u + ct w) sin_psi; vy += cos_psi v; vy += omega omega_r
            vy[i] = ((st * ur + ct * ww) * s + c * vv) + omega * omega_r[i]
            theta[i] = twist[i] + pitch  # RotorBEM.loads: theta = _twist + pitch
        # ``bem`` is ``JitKernel.consts``, in the order of ``_warm_step``'s constants (as ``JitKernel.warm_loads``)
        status, passes, thrust, torque = _warm_step(
            vx,
            vy,
            theta,
            phi_prev,
            slope_prev,
            has_slope,
            *bem,
            PHI_EPS,
            maxit,
            phi_out,
            phi_state_out,
            fn_out,
            ft_out,
            slope_out,
        )
        if status == 1:
            return 1, passes, thrust, torque, 1, 0, True
        # RotorBEM.loads: the warm step declined (0) or did not converge (-1): the bracketed solve and its loads
        # (``fallback_jit``; ``fb`` is ``JitKernel.fallback_consts``), warm from the previous roots
        done, calls, slope_ok, thrust, torque = _fallback(
            vx, vy, theta, True, phi_prev, *bem, *fb, phi_out, phi_state_out, fn_out, ft_out, slope_out
        )
        if done != 1:
            return status, passes, 0.0, 0.0, status, 0, False
        return 1, passes, thrust, torque, status, calls, slope_ok

    return _step_loads


#: the files whose kernels and constants the step calls into (its own cache key, ``rthm_mj.aero.compiled``)
CALLEE_SOURCES = (jit, gather, fallback_jit, bracket_jit, residual, solver)
step_loads = (
    njit(_make_step_loads(sources_digest(*CALLEE_SOURCES)))
    if available() and fallback_jit.fallback is not None
    else None
)


class CompiledStep:
    """The compiled step of one substructure's rotor in one wind field; ``build`` says whether it applies."""

    def __init__(self, points, wind, rotor):
        self.wind = wind
        self.rotor = rotor
        k = rotor._jit
        n = rotor._r.size
        self.geo = np.ascontiguousarray(
            np.stack(
                [points._x0, points._x_cos, points._y_sin, points._z0, points._z_cos, points._omega_r, rotor._twist]
            )
        )
        self.coef = np.array([*points._n, *points._t], dtype=float)
        self.wind_args = (
            *wind._uvw_flat,
            float(wind.time_offset_s),
            float(wind.mean_mps),
            float(wind.dt_s),
            bool(wind.periodic),
            *wind._grid_args,
        )
        self.bem = k.consts
        self.fb = k.fallback_consts
        self._empty_slope = k._empty_slope
        self.pts = np.empty((3, n))
        self.uvw = np.empty((3, n))
        self.flow = np.empty((3, n))  # vx, vy, theta of the last call
        self.phi = np.empty(n)
        self.fn = np.empty(n)
        self.ft = np.empty(n)
        self.n_live = k.live.size

    @classmethod
    def build(cls, points, wind, rotor):
        """The compiled step, or None where it does not apply: numba off or missing, a rotor without the compiled
        warm step (``RotorBEM(kernel="numpy")``, a non-uniform polar table), or a wind that is not a plain
        ``WindField`` (``uvw_at`` overridden, or a steady or step wind: their own ``u_at`` runs)."""
        if step_loads is None or rotor._jit is None or rotor.n_sets != 1:
            return None
        if not isinstance(wind, WindField) or type(wind).uvw_at is not WindField.uvw_at:
            return None
        return cls(points, wind, rotor)

    def loads(self, t, v_hub, omega, pitch, sin_psi, cos_psi, commit: bool = True):
        """(thrust N, torque N m) at time ``t`` with the rotor's warm start updated as ``RotorBEM.loads`` does
        (its phi, slope and evaluation counts), or None where the plain case does not hold (nothing changed).
        ``commit=False``: the rotor is left as it was (a look-ahead that a snapshot would put back)."""
        rotor = self.rotor
        slope_prev = rotor._slope
        has = slope_prev is not None
        phi_state = np.empty(self.phi.size)
        slope = np.empty(self.n_live)
        status, passes, thrust, torque, warm_status, calls, slope_ok = step_loads(
            sin_psi,
            cos_psi,
            t,
            v_hub,
            omega,
            pitch,
            self.geo,
            self.coef,
            *self.wind_args,
            rotor.phi,
            slope_prev if has else self._empty_slope,
            has,
            self.bem,
            self.fb,
            solver.SECANT_MAXIT,
            self.pts,
            self.uvw,
            self.flow,
            self.phi,
            phi_state,
            self.fn,
            self.ft,
            slope,
        )
        if status != 1:
            return None
        if not commit:
            return thrust, torque
        rotor.phi = phi_state
        if warm_status == 1:
            rotor.n_residual_evals += passes
            rotor._slope = slope
            return thrust, torque
        # counted as RotorBEM.loads counts its warm try and bracketed fallback
        rotor.n_residual_evals += passes + fallback_jit.residual_calls(calls, slope_ok)
        rotor.n_secant_fallbacks += warm_status == -1
        rotor._slope = slope if slope_ok else None
        return thrust, torque
