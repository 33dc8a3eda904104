"""The BEM of one rotor (``RotorBEM``): per-element constants, blade geometry and inflow, the solve (warm secant,
else bracketed: ``rthm_mj.aero.bem.solver``), loads integrated along the span; steady rotor loads
(``rotor_loads``, ``steady_loads``). Full scale, SI, radians inside; rpm and degrees only at the public edge.
See ``rthm_mj.aero.bem`` for the formulation and its sources."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rthm_mj.aero.bem import bracket_jit, fallback_jit, jit, solver
from rthm_mj.aero.bem.fast import FastKernel
from rthm_mj.aero.bem.residual import inflow_residual
from rthm_mj.aero.polar_table import PolarTable

#: warm-step kernels: "numba" (compiled), "numpy" (the reference), "auto" (numba where it imports)
KERNELS = ("auto", "numba", "numpy")


@dataclass(frozen=True)
class RotorLoads:
    """Rotor loads from BEM, full scale. ``thrust_N`` is along the shaft (OpenFAST's RtAeroFxh)."""

    thrust_N: float
    torque_Nm: float
    power_W: float
    ct: float
    cp: float
    wind_mps: float
    rotor_speed_rpm: float
    pitch_deg: float


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a`` read-only, owning its data (a view's base could still change it)."""
    a = np.array(a) if a.base is not None else a
    a.flags.writeable = False
    return a


class RotorBEM:
    """The BEM of one rotor, vectorised over ``n_sets`` rotor positions x blades x nodes.

    Holds the per-element constants and the last solved inflow angles (warm start); the solve itself is pure.
    ``n_sets`` copies of the rotor at different azimuths are solved together to average a steady state over the
    revolution (tilt and shear make the loads azimuth-dependent). ``kernel`` picks the warm step of the time loop:
    the compiled one (``jit``, numba) or the numpy one it reproduces (``fast`` + ``solver.warm_secant``).
    """

    #: what a solve changes: the warm start and the counters (``rthm_mj.aero.preview.RotorSnapshot``)
    SNAPSHOT_STATE = ("phi", "_slope", "n_residual_evals", "n_secant_fallbacks")

    def __init__(self, turbine, n_sets: int = 1, kernel: str = "auto"):
        if n_sets < 1:
            raise ValueError(f"n_sets must be >= 1, got {n_sets}")
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
        if kernel == "numba" and not jit.available():
            raise ValueError("kernel 'numba' needs the numba package (pip install numba), or use 'auto' / 'numpy'")
        self.kernel = kernel
        t = turbine
        self.turbine = t
        self.n_sets = int(n_sets)
        nb, nn = t.n_blades, t.n_nodes
        self.shape = (self.n_sets, nb, nn)
        ones = np.ones(self.shape)
        self.r = ones * t.r_m
        r = self.r.ravel()
        self._r = r
        self._chord = (ones * t.chord_m).ravel()
        self._twist = (ones * t.twist_rad).ravel()
        self._sigma_p = nb * self._chord / (2.0 * np.pi * r)
        self.table = PolarTable(t.polars)
        self._offsets = self.table.row_offsets((ones * t.af_index).ravel())
        # AeroDyn v15 (BEMT_SetParameters, Init_BEMTmodule): the tip-loss radius is zTip, the distance along the
        # blade of its LAST NODE (62.9999 m for the NREL 5 MW file), not the nominal rotor radius
        z_tip = float(np.max(t.r_m))
        tip_c = nb * (z_tip - r) / (2.0 * r)
        hub_c = nb * (r - t.hub_radius_m) / (2.0 * max(t.hub_radius_m, 1e-12))
        # AeroDyn's FixedInductions: a node whose tip- or hub-loss constant is 0 (the tip node, a node at the hub
        # radius) gets a = 1, a' = 0 whatever the inflow, so phi = atan2(0, Vy) and W = |Vy|: it is loaded
        fixed = np.zeros(r.size, dtype=bool)
        self._live = np.ones(r.size, dtype=bool)
        if t.tip_loss:
            fixed |= np.abs(tip_c) <= 1e-12
            self._live &= tip_c > 0.0
        if t.hub_loss:
            fixed |= np.abs(hub_c) <= 1e-12
            self._live &= hub_c > 0.0
        self._live &= ~fixed
        self._fixed = fixed
        self._fixed_idx = np.nonzero(fixed)[0]
        # no loss model -> constant inf (F = 1); dead nodes -> inf too (their loads are zeroed after the solve)
        self._tip_c = np.where(t.tip_loss & self._live, tip_c, np.inf)
        self._hub_c = np.where(t.hub_loss & self._live, hub_c, np.inf)
        self._opts = dict(tan_ind=t.tan_ind, ai_drag=t.ai_drag, ti_drag=t.ti_drag)
        # trapezoid weights along the blade span (loads per unit length at the nodes)
        w = np.zeros(nn)
        dr = np.diff(t.r_m)
        w[:-1] += 0.5 * dr
        w[1:] += 0.5 * dr
        cb = math.cos(t.precone_rad)
        self._w_thrust = (np.ones((self.n_sets, nb, 1)) * (w * cb)).ravel()
        self._w_torque = (np.ones((self.n_sets, nb, 1)) * (w * cb * t.r_m * cb)).ravel()
        cbt, sbt = math.cos(t.precone_rad), math.sin(t.precone_rad)
        ctt, stt = math.cos(t.tilt_rad), math.sin(t.tilt_rad)
        self._geo = dict(
            r_cb=r * cbt,
            r_cb_ct=r * cbt * ctt,
            z0=t.hub_height_m + r * (sbt * stt),
            st_sb=stt * sbt,
            ct_cb=ctt * cbt,
            st=stt,
        )
        self.phi = None  # last solved inflow angles (warm start)
        self.n_residual_evals = 0
        self.n_secant_fallbacks = 0  # warm secant solves that were handed to the bracketed solve
        self._slope = None  # d(residual)/d(phi) at the last secant root (live elements)
        self._fast = None
        self._jit = None  # the compiled warm step (numba), beside the numpy fast path it reproduces
        if self.table.uniform and not t.ai_drag and not t.ti_drag:
            self._fast = FastKernel(self, t)
            if kernel == "numba" or (kernel == "auto" and jit.available()):
                self._jit = jit.JitKernel(self, self._fast)
        # the per-element constants are read-only: nothing changes them in place, and a snapshot of the rotor's
        # state (``rthm_mj.aero.preview``) then keeps them by reference instead of copying them at every look-ahead
        for name in ("r", "_r", "_chord", "_twist", "_sigma_p", "_offsets", "_live", "_fixed", "_fixed_idx"):
            setattr(self, name, _read_only(getattr(self, name)))
        for name in ("_tip_c", "_hub_c", "_w_thrust", "_w_torque"):
            setattr(self, name, _read_only(getattr(self, name)))

    def reset_warm_start(self) -> None:
        """Forget the previous solves (the next solve searches Ning's brackets from scratch)."""
        self.phi = None
        self._slope = None

    # ----------------------------------------------------------------- geometry
    def blade_azimuths(self, rotor_azimuth_rad: float | np.ndarray) -> np.ndarray:
        """Azimuth of every element (rad; 0 = blade 1 up), shape (n_sets, blades, nodes) flattened."""
        nb = self.turbine.n_blades
        base = np.atleast_1d(np.asarray(rotor_azimuth_rad, dtype=float)).reshape(-1, 1, 1)
        if base.shape[0] not in (1, self.n_sets):
            raise ValueError(f"need 1 or {self.n_sets} rotor azimuths, got {base.shape[0]}")
        az = base + (2.0 * np.pi / nb) * np.arange(nb).reshape(1, -1, 1)
        return np.broadcast_to(az, self.shape).ravel()

    def element_positions(self, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lateral y and height z (m, ground frame) of every element at azimuths ``psi`` (hub at y=0, z=hub height).

        Height above the hub as CCBlade: r cos(beta) cos(psi) cos(tilt) + r sin(beta) sin(tilt) (the coned blade
        leans upwind, the tilted shaft lifts the upwind side); lateral y = -r cos(beta) sin(psi) (OpenFAST's sense
        of rotation, y positive to the left looking downwind). The full 3-D point, with the downwind x at which a
        frozen field is sampled, is ``rotor_geometry.ElementPoints``.
        """
        return self.positions_from_trig(np.sin(psi), np.cos(psi))

    def positions_from_trig(self, sin_psi, cos_psi):
        """``element_positions`` from sin and cos of the azimuths (shared with ``inflow_from_trig``)."""
        g = self._geo
        y = -g["r_cb"] * sin_psi
        z = g["r_cb_ct"] * cos_psi
        z += g["z0"]
        return y, z

    def inflow(self, v_rel: np.ndarray, omega_rad_s: float, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Axial and tangential inflow (m/s, blade frame, no induction) from the horizontal relative wind ``v_rel``
        at each element (CCBlade ``windComponents`` with zero yaw)."""
        return self.inflow_from_trig(v_rel, omega_rad_s, np.sin(psi), np.cos(psi))

    def inflow_from_trig(self, v_rel, omega_rad_s, sin_psi, cos_psi):
        """``inflow`` from sin and cos of the azimuths: vx = V (cos(tilt) cos(beta) + sin(tilt) sin(beta) cos(psi)),
        vy = V sin(tilt) sin(psi) + omega r cos(beta)."""
        g = self._geo
        vx = g["st_sb"] * cos_psi
        vx += g["ct_cb"]
        vx *= v_rel
        vy = g["st"] * sin_psi
        vy *= v_rel
        vy += omega_rad_s * g["r_cb"]
        return vx, vy

    # ----------------------------------------------------------------- solve
    def _resid(self, phi, vx, vy, theta, c):
        """Residual at ``phi`` for the elements whose constants are ``c`` = (sigma', tip_c, hub_c, polar rows)."""
        self.n_residual_evals += 1
        cl, cd = self.table.lookup(phi - theta, c[3])
        f, _, _, _ = inflow_residual(phi, vx, vy, theta, c[0], c[1], c[2], cl, cd, **self._opts)
        return f

    def solve_phi(self, vx, vy, theta, warm: bool = True) -> np.ndarray:
        """Inflow angle of every element (rad). Elements with vx <= 0 or vy <= 0 get atan2(vx, vy).

        Warm (``warm`` and a previous solve): a safeguarded secant from the previous roots (``_secant``); where it
        does not apply or does not converge verifiably, the bracketed solve (``_solve_bracketed``) runs.
        """
        theta = np.asarray(theta, dtype=float)
        if warm:
            p = self._secant(vx, vy, theta)
            if p is not None:
                phi = np.arctan2(vx, vy)
                phi[self._fast.live] = p
                self.phi = phi
                return phi
        return self._solve_bracketed(vx, vy, theta, warm)

    def _secant(self, vx, vy, theta):
        """Warm secant on the live elements (``solver.warm_secant``); returns their roots, or None where the fast
        path does not apply (``FastKernel.prepare``) or does not converge (the caller then runs the bracketed
        solve, counted in ``n_secant_fallbacks``)."""
        fk = self._fast
        if fk is None or self.phi is None or self.phi.shape != (self._r.size,):
            return None
        pa = fk.prepare(vx, vy, theta, self.phi)
        if pa is None:
            return None
        out = solver.warm_secant(fk, pa, self._slope)
        if out is None:
            self.n_secant_fallbacks += 1
            return None
        p, self._slope = out
        return p

    def _solve_bracketed(self, vx, vy, theta, warm: bool = True) -> np.ndarray:
        """Inflow angle of every element (rad) by the bracketed solve.

        Vectorised Illinois (modified regula falsi) inside brackets that hold a sign change; warm-started from the
        previous solve where a +-1.1 deg (else +-5.7 deg) bracket still holds one, otherwise Ning's bracket search.
        """
        phi = np.arctan2(vx, vy)
        active = self._live & (vx > 0.0) & (vy > 0.0)
        if not active.any():
            self.phi = phi
            return phi
        idx = None if active.all() else np.nonzero(active)[0]
        sel = (lambda x: x) if idx is None else (lambda x: x[idx])
        vxa, vya, tha = sel(vx), sel(vy), sel(theta)
        c = (sel(self._sigma_p), sel(self._tip_c), sel(self._hub_c), sel(self._offsets))
        warm = warm and self.phi is not None and self.phi.shape == phi.shape
        root = self._bracketed_compiled(warm, sel(self.phi) if warm else None, vxa, vya, tha, c)
        if root is None:  # numpy (the reference), or the compiled solve found no bracket: numpy raises its error
            if warm:
                lo, hi, flo, fhi = solver.warm_brackets(self._resid, sel(self.phi), vxa, vya, tha, c)
            else:
                lo, hi, flo, fhi = solver.cold_brackets(self._resid, vxa, vya, tha, c)
            root = solver.illinois(self._resid, lo, hi, flo, fhi, vxa, vya, tha, c)
        if idx is None:
            phi = root
        else:
            phi[idx] = root
        self.phi = phi
        self._slope = self._root_slope(vx, vy, theta, phi)
        return phi

    def _bracketed_compiled(self, warm, p0, vx, vy, theta, c):
        """The roots of ``_solve_bracketed``'s brackets and Illinois iteration by the compiled solve
        (``bracket_jit``: the same numbers), counted as ``_resid`` counts; None where it does not run (the numpy
        kernel, no numba) or does not converge."""
        if self._jit is None or bracket_jit.bracketed is None:
            return None
        root = np.empty(vx.size)
        tab = self.table
        z = np.empty(0)
        status, calls = bracket_jit.bracketed(
            warm,
            z if p0 is None else p0,
            vx,
            vy,
            theta,
            *c,
            tab.table,
            tab.inv_step,
            tab.n_cells,
            self._opts["tan_ind"],
            root,
        )
        if status != 1:
            return None
        self.n_residual_evals += calls
        return root

    def _root_slope(self, vx, vy, theta, phi):
        """d(residual)/d(phi) at the roots by a forward difference, for the next warm secant's first (Newton)
        step; None where the fast path does not apply. Step 1e-7 rad: the residual at the root (<= ~1e-10)
        then biases the slope by <= ~1e-3 relative, which only costs the secant part of one iteration."""
        fk = self._fast
        if fk is None:
            return None
        p = fk.prepare(vx, vy, theta, phi)
        if p is None:
            return None
        f0 = fk.residual(p, fk.f0)
        f1 = fk.residual(p + solver.SLOPE_STEP, fk.f1)
        return (f1 - f0) / solver.SLOPE_STEP

    def loads(self, vx, vy, pitch_rad: float, warm: bool = True):
        """Solve and integrate. Returns (thrust N along the shaft, torque N m, normal and tangential force per
        unit length at each element (N/m), phi) for the whole set (thrust and torque summed over all sets)."""
        theta = self._twist + pitch_rad
        if warm and self._jit is not None and self.phi is not None and self.phi.shape == (self._r.size,):
            out = self._jit.warm_loads(vx, vy, theta, self.phi, self._slope)
            status, passes, thrust, torque, fn, ft, phi, phi_state, slope = out
            self.n_residual_evals += passes
            if status == 1:
                self.phi = phi_state
                self._slope = slope
                return thrust, torque, fn, ft, phi
            self.n_secant_fallbacks += status == -1
        elif warm:
            p = self._secant(vx, vy, theta)
            if p is not None:
                return self._fast.loads(vx, vy, p)
        if self._jit is not None:  # the bracketed solve and the loads below in one compiled call, where it runs
            use_prev = warm and self.phi is not None and self.phi.shape == (self._r.size,)
            out = fallback_jit.fallback_loads(self._jit, vx, vy, theta, use_prev, self.phi)
            if out is not None:
                thrust, torque, fn, ft, phi, self.phi, self._slope, calls = out
                self.n_residual_evals += calls
                return thrust, torque, fn, ft, phi
        phi = self._solve_bracketed(vx, vy, theta, warm=warm)
        cl, cd = self.table.lookup(phi - theta, self._offsets)
        active = self._live & (vx > 0.0) & (vy > 0.0)
        # inactive elements (no induction) get dummy positive velocities here; their a, a' are zeroed below
        _, a, ap, _ = inflow_residual(
            phi,
            np.where(active, vx, 1.0),
            np.where(active, vy, 1.0),
            theta,
            self._sigma_p,
            self._tip_c,
            self._hub_c,
            cl,
            cd,
            **self._opts,
        )
        a = np.where(active, a, 0.0)
        ap = np.where(active, ap, 0.0)
        sphi, cphi = np.sin(phi), np.cos(phi)
        w2 = (vx * (1.0 - a)) ** 2 + (vy * (1.0 + ap)) ** 2
        q = 0.5 * self.turbine.air_density_kg_m3 * w2 * self._chord * self._live
        fn = q * (cl * cphi + cd * sphi)
        ft = q * (cl * sphi - cd * cphi)
        if self._fixed_idx.size:
            i = self._fixed_idx
            phi = phi.copy()
            phi[i], fn[i], ft[i] = self._fixed_loads(vy[i], theta[i], i)
        thrust = float(fn @ self._w_thrust)
        torque = float(ft @ self._w_torque)
        return thrust, torque, fn, ft, phi

    def _fixed_loads(self, vy, theta, i):
        """(phi, fn, ft) of AeroDyn's fixed-induction nodes ``i`` (a = 1, a' = 0): phi = atan2(0, Vy), W = |Vy|."""
        phi = np.arctan2(0.0, vy)
        cl, cd = self.table.lookup(phi - theta, self._offsets[i])
        q = 0.5 * self.turbine.air_density_kg_m3 * vy * vy * self._chord[i]
        sphi, cphi = np.sin(phi), np.cos(phi)
        return phi, q * (cl * cphi + cd * sphi), q * (cl * sphi - cd * cphi)


def rotor_loads(
    turbine,
    wind_mps: float,
    rpm: float,
    pitch_deg: float,
    *,
    shear_exponent: float = 0.0,
    hub_velocity_mps: float = 0.0,
    n_azimuth: int = 4,
) -> RotorLoads:
    """Steady rotor loads at hub-height wind ``wind_mps`` (m/s), rotor speed ``rpm``, collective pitch ``pitch_deg``.

    With tilt (and shear) the loads depend on the rotor azimuth; they are averaged over ``n_azimuth`` rotor
    positions spread over one blade passage (CCBlade's sector average). ``hub_velocity_mps`` is the fore-aft hub
    velocity subtracted from the wind. CT and CP are normalised by the projected disc (R_tip cos(precone)).
    """
    check_operating_inputs(wind_mps, rpm, pitch_deg)
    if not (n_azimuth >= 1):
        raise ValueError(f"n_azimuth must be >= 1, got {n_azimuth}")
    if not (math.isfinite(shear_exponent) and 0.0 <= shear_exponent <= 1.0):
        raise ValueError(f"shear_exponent must be in [0, 1], got {shear_exponent}")
    rotor = RotorBEM(turbine, n_sets=n_azimuth)
    return steady_loads(rotor, wind_mps, rpm, pitch_deg, shear_exponent, hub_velocity_mps)


def check_operating_inputs(wind_mps, rpm, pitch_deg) -> None:
    if not (math.isfinite(wind_mps) and 0.0 <= wind_mps <= 100.0):
        raise ValueError(f"wind_mps must be in [0, 100] m/s, got {wind_mps}")
    if not (math.isfinite(rpm) and 0.0 <= rpm <= 100.0):
        raise ValueError(f"rpm must be in [0, 100], got {rpm}")
    if not (math.isfinite(pitch_deg) and -30.0 <= pitch_deg <= 90.0):
        raise ValueError(f"pitch_deg must be in [-30, 90] deg, got {pitch_deg}")


def steady_loads(
    rotor: RotorBEM, wind_mps, rpm, pitch_deg, shear_exponent=0.0, hub_velocity_mps=0.0, warm=False
) -> RotorLoads:
    t = rotor.turbine
    nb = t.n_blades
    base = (2.0 * np.pi / nb) * np.arange(rotor.n_sets) / rotor.n_sets
    psi = rotor.blade_azimuths(base)
    _, z = rotor.element_positions(psi)
    u = wind_mps * (z / t.hub_height_m) ** shear_exponent if shear_exponent else np.full(z.size, float(wind_mps))
    omega = rpm * np.pi / 30.0
    vx, vy = rotor.inflow(u - hub_velocity_mps, omega, psi)
    thrust, torque, _, _, _ = rotor.loads(vx, vy, math.radians(pitch_deg), warm=warm)
    thrust /= rotor.n_sets
    torque /= rotor.n_sets
    power = torque * omega
    q = 0.5 * t.air_density_kg_m3 * wind_mps**2 * t.swept_area_m2
    ct = thrust / q if wind_mps > 0 else 0.0
    cp = power / (q * wind_mps) if wind_mps > 0 else 0.0
    return RotorLoads(
        thrust_N=thrust,
        torque_Nm=torque,
        power_W=power,
        ct=ct,
        cp=cp,
        wind_mps=float(wind_mps),
        rotor_speed_rpm=float(rpm),
        pitch_deg=float(pitch_deg),
    )
