"""The aerodynamic numerical substructure in time: rotor BEM + rigid drivetrain + baseline controller.

``step(hub_velocity_mps)`` advances one full-scale step ``dt_s``:
1. every blade element samples the wind where it is, in OpenFAST's frame and sense of rotation
   (``rotor_geometry.ElementPoints``: overhang upwind of the tower axis, precone, tilt, azimuth advanced with the
   rotor) through the wind object's ``u_at(t, y, z, x_m=x)`` (a frozen field advects with its mean wind);
2. the relative wind is the wind (u, v, w where the wind has ``uvw_at``, else u) minus the hub (tower-top)
   fore-aft velocity, projected on each coned, tilted blade as AeroDyn does (``ElementPoints.inflow``); the BEM is
   solved for all 3 x N elements at once, warm-started;
3. the controller sees the generator speed and sets generator torque and pitch; the drivetrain integrates.
The returned sample holds the thrust computed at the start of the step from the state at time ``time_s``.
Full scale, SI. Any wind object with ``u_at``, ``hub_height_m``, ``mean_mps`` and ``hub_u`` works; one with
``uvw_at`` too (``WindField``) gives the lateral and vertical components to the inflow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rthm_mj.aero.bem import RotorBEM
from rthm_mj.aero.controller import BaselineController
from rthm_mj.aero.drivetrain import RigidDrivetrain
from rthm_mj.aero.operating_point import operating_point
from rthm_mj.aero.preview import RotorSnapshot, preview_thrust
from rthm_mj.aero.rotor_geometry import ElementPoints
from rthm_mj.aero.step_jit import CompiledStep


@dataclass(frozen=True)
class AeroSample:
    """One step's output (full scale), evaluated at ``time_s`` (the start of the step).

    ``thrust_N``/``torque_Nm``: aerodynamic rotor thrust along the shaft (OpenFAST RtAeroFxh) and torque;
    ``power_W`` = torque x rotor speed; ``hub_wind_mps``: the undisturbed hub-height wind (not minus the hub
    velocity); ``gen_torque_Nm``: generator torque on the high-speed shaft.
    """

    thrust_N: float
    torque_Nm: float
    power_W: float
    rotor_speed_rpm: float
    pitch_deg: float
    hub_wind_mps: float
    gen_torque_Nm: float
    time_s: float


class AeroSubstructure:
    """NREL 5 MW rotor in a wind field, stepped in full-scale time.

    - ``pitch_control=False``: the pitch stays at the steady operating-point pitch of the wind's mean speed (the
      paper's 18 m/s test without pitch control: at 0 deg the rotor would overspeed); the torque law still runs.
    - ``fixed_rpm``: the rotor turns at this speed (no drivetrain dynamics); the pitch stays at the operating-point
      pitch; ``gen_torque_Nm`` reports the torque that holds the speed (aero torque / N).
    - ``initial``: an ``OperatingPoint`` (or any object with ``rotor_speed_rpm`` and ``pitch_deg``) to start from;
      default: the steady operating point at the wind's mean speed.
    - ``compiled``: a step's numerics (element points, wind, inflow, BEM) in one compiled call where it applies
      (``rthm_mj.aero.step_jit``: numba, a ``WindField``), and the controller's step compiled
      (``BaselineController``); the same numbers to the last bit as ``False``, the Python path around the
      compiled BEM that the tests compare it with.
    """

    #: what a step changes (saved and restored by ``rthm_mj.aero.preview.RotorSnapshot``; the parts declare theirs)
    SNAPSHOT_STATE = ("time_s", "last_torque_Nm")
    #: rewritten before every use, so not state (the snapshot test lets these move)
    SNAPSHOT_SCRATCH = ("_u",)

    def __init__(
        self,
        turbine,
        wind,
        dt_s: float,
        *,
        pitch_control: bool = True,
        fixed_rpm: float | None = None,
        initial=None,
        azimuth0_rad: float = 0.0,
        compiled: bool = True,
    ):
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and 0.0 < dt_s <= 1.0):
            raise ValueError(f"dt_s must be in (0, 1] s (full scale), got {dt_s}")
        for name in ("u_at", "hub_u"):
            if not callable(getattr(wind, name, None)):
                raise ValueError(f"wind object must provide {name}(...)")
        mean = float(wind.mean_mps)
        if not (math.isfinite(mean) and 0.0 < mean <= 60.0):
            raise ValueError(f"wind.mean_mps must be in (0, 60] m/s, got {mean}")
        if fixed_rpm is not None and not (math.isfinite(fixed_rpm) and 0.0 <= fixed_rpm <= 30.0):
            raise ValueError(f"fixed_rpm must be in [0, 30] rpm, got {fixed_rpm}")
        self.turbine = turbine
        self.wind = wind
        self.dt_s = float(dt_s)
        self.pitch_control = bool(pitch_control) and fixed_rpm is None
        self.fixed_rpm = None if fixed_rpm is None else float(fixed_rpm)
        self.azimuth0_rad = float(azimuth0_rad)
        self.initial = initial if initial is not None else operating_point(turbine, mean)
        for name in ("rotor_speed_rpm", "pitch_deg"):
            if not math.isfinite(getattr(self.initial, name, math.nan)):
                raise ValueError(f"initial.{name} must be a finite number")
        self.rotor = RotorBEM(turbine, n_sets=1)
        self.drivetrain = RigidDrivetrain(turbine.drivetrain)
        self.controller = BaselineController(
            turbine.controller, self.dt_s, pitch_control=self.pitch_control, compiled=bool(compiled)
        )
        n = self.rotor._r.size
        self._u = np.empty(n)
        self._psi_offsets = self.rotor.blade_azimuths(0.0).copy()
        self._psi_offsets.flags.writeable = False  # a constant (a snapshot keeps it by reference)
        self._points = ElementPoints(turbine, self.rotor._r)
        uvw_at = getattr(wind, "uvw_at", None)
        self._uvw_at = uvw_at if callable(uvw_at) else None
        self._use_compiled = bool(compiled)
        self.reset()

    @property
    def initial_thrust_N(self) -> float:
        """Thrust at time 0 in the initial state (operating point of the mean wind, tower at rest), in this wind
        field (with its shear), to preload the tower before the first step."""
        return self._initial_thrust

    def reset(self) -> None:
        """Back to the initial state: time 0, initial rotor speed and pitch, azimuth ``azimuth0_rad``."""
        rpm0 = self.fixed_rpm if self.fixed_rpm is not None else float(self.initial.rotor_speed_rpm)
        omega0 = rpm0 * math.pi / 30.0
        pitch0 = math.radians(float(self.initial.pitch_deg))
        self.drivetrain.reset(omega0, self.azimuth0_rad)
        n_gear = self.turbine.drivetrain.gearbox_ratio
        gen_t0 = getattr(self.initial, "gen_torque_Nm", None)
        self.controller.reset(omega0 * n_gear, pitch0, gen_t0)
        self.time_s = 0.0
        self.last_torque_Nm = math.nan  # no step yet
        self._gather = None  # ((time, azimuth), y, (u, v, w) at the elements) of the last wind gather
        self._trig_cache = None  # (azimuth, sin, cos) of the blades' azimuths at the last ``_trig``
        self.rotor.reset_warm_start()
        # the compiled step (None where it does not apply), built here: a rotor or wind replaced before a reset
        self._compiled = CompiledStep.build(self._points, self.wind, self.rotor) if self._use_compiled else None
        sin_psi, cos_psi = self._trig()
        vx, vy = self._inflow(0.0, omega0, sin_psi, cos_psi)
        self._initial_thrust = self.rotor.loads(vx, vy, pitch0, warm=False)[0]

    def _gather_wind(self, sin_psi: np.ndarray, cos_psi: np.ndarray):
        """The wind (u, v, w; v = w = None for a wind with ``u_at`` only) at every element at ``time_s``."""
        x, y, z = self._points.at(sin_psi, cos_psi)
        if self._uvw_at is not None:
            u, v, w = (np.asarray(c, dtype=float) for c in self._uvw_at(self.time_s, y, z, x_m=x))
        else:
            u = np.asarray(self.wind.u_at(self.time_s, y, z, x_m=x), dtype=float)
            v = w = None
        if u.shape != y.shape:
            raise ValueError(f"the wind returned shape {u.shape}, expected {y.shape}")
        # A negative longitudinal speed is physical in strong turbulence (a gust reversing the flow at a point):
        # the BEM gives such elements reversed inflow without induction (aero.bem), so only non-finite is refused.
        if not math.isfinite(u.sum()):  # NaN and inf propagate through the sum: one reduction checks all
            raise ValueError(f"wind field has non-finite speed at t = {self.time_s:.6g} s")
        return y, (u, v, w)

    def _inflow(self, v_hub: float, omega: float, sin_psi: np.ndarray, cos_psi: np.ndarray):
        """Axial and tangential inflow of every element at ``time_s``: the wind where the element is, minus the
        hub's fore-aft velocity ``v_hub``, projected on the element (``ElementPoints.inflow``, as AeroDyn). A wind
        with ``uvw_at`` (a full field) gives all three components; one with ``u_at`` only (steady, step) gives u."""
        key = (self.time_s, self.drivetrain.azimuth_rad)
        if self._gather is not None and self._gather[0] == key:
            # the same instant and azimuth as the last gather (a look-ahead's step, then the real one): the same
            # wind, reused (a tuple: not part of the state a snapshot saves and restores)
            y, (u, v, w) = self._gather[1], self._gather[2]
        else:
            y, (u, v, w) = self._gather_wind(sin_psi, cos_psi)
            copies = tuple(None if c is None else c.copy() for c in (u, v, w))  # a wind may reuse its buffers
            self._gather = (key, y, copies)
        np.subtract(u, v_hub, out=self._u)
        if v is None:
            return self.rotor.inflow_from_trig(self._u, omega, sin_psi, cos_psi)
        if v.shape != y.shape or w.shape != y.shape or not math.isfinite(float(v.sum() + w.sum())):
            raise ValueError(f"the wind's v and w must be finite with shape {y.shape} at t = {self.time_s:.6g} s")
        return self._points.inflow(self._u, v, w, omega, sin_psi, cos_psi)

    def _trig(self) -> tuple[np.ndarray, np.ndarray]:
        """sin and cos of every blade's azimuth now (shared: not to be written to). The look-ahead of one step and
        the step after it are at the same azimuth: computed once for both (a tuple: a cache keyed by the azimuth,
        not state)."""
        az = self.drivetrain.azimuth_rad
        cached = self._trig_cache
        if cached is not None and cached[0] == az:
            return cached[1], cached[2]
        psi = self._psi_offsets + az
        sin_psi, cos_psi = np.sin(psi), np.cos(psi)
        self._trig_cache = (az, sin_psi, cos_psi)
        return sin_psi, cos_psi

    @staticmethod
    def _hub_velocity(hub_velocity_mps) -> float:
        v_hub = float(hub_velocity_mps)
        if not math.isfinite(v_hub) or abs(v_hub) > 50.0:
            raise ValueError(f"hub_velocity_mps must be finite and within +-50 m/s, got {hub_velocity_mps}")
        return v_hub

    def step(self, hub_velocity_mps: float) -> AeroSample:
        """Advance one step with the tower-top fore-aft velocity ``hub_velocity_mps`` (m/s, full scale, downwind +)."""
        v_hub = self._hub_velocity(hub_velocity_mps)
        omega = self.drivetrain.omega_rad_s
        pitch = self.controller.pitch_rad
        thrust, torque = self._loads_now(v_hub, omega, pitch)
        gen_torque = self._advance(omega, torque)
        self.last_torque_Nm = torque  # held by the cheap look-ahead (``coast``)
        sample = AeroSample(
            thrust_N=thrust,
            torque_Nm=torque,
            power_W=torque * omega,
            rotor_speed_rpm=omega * 30.0 / math.pi,
            pitch_deg=math.degrees(pitch),
            hub_wind_mps=float(self.wind.hub_u(self.time_s)),
            gen_torque_Nm=gen_torque,
            time_s=self.time_s,
        )
        self.time_s += self.dt_s
        return sample

    def prime(self) -> None:
        """Run a step's compiled code once, so that the first exchange of a loop does not carry the load of that
        code from numba's disk cache (the step kernel ~17 ms, the controller's ~3 ms, the first time in a
        process): one step inside a snapshot, after which the rotor is exactly as it was (its state, warm start
        and counters restored; the wind gather it leaves is keyed by the same instant and azimuth)."""
        snap = self.snapshot()
        try:
            self.step(0.0)
        finally:
            self.restore(snap)

    def _loads_now(self, v_hub: float, omega: float, pitch: float) -> tuple[float, float]:
        """Rotor thrust and torque at ``time_s`` in the present state, hub moving at ``v_hub`` (BEM, warm)."""
        sin_psi, cos_psi = self._trig()
        cs, rotor = self._compiled, self.rotor
        if cs is not None and cs.rotor is rotor and cs.wind is self.wind and rotor.phi is not None:
            out = cs.loads(self.time_s, v_hub, omega, pitch, sin_psi, cos_psi)
            if out is not None:
                return out
            # not the plain case (a point outside the field, a reversed inflow, a secant that needs the bracketed
            # solve): the path below names the error or solves it, as without the compiled step
        vx, vy = self._inflow(v_hub, omega, sin_psi, cos_psi)
        thrust, torque, _, _, _ = rotor.loads(vx, vy, pitch, warm=True)
        return thrust, torque

    def loads_ahead(self, hub_velocity_mps: float) -> tuple[float, float]:
        """(thrust N, torque N m) that ``step(hub_velocity_mps)`` would return now, without the step's advance of
        the controller, drivetrain and clock; the BEM's warm start does move on (the look-ahead's last lead,
        inside a snapshot: ``rthm_mj.aero.preview``)."""
        v_hub = self._hub_velocity(hub_velocity_mps)
        return self._loads_now(v_hub, self.drivetrain.omega_rad_s, self.controller.pitch_rad)

    def thrust_ahead(self, hub_velocity_mps: float) -> float | None:
        """The thrust (N) that ``loads_ahead(hub_velocity_mps)`` gives, with nothing moved (the warm start kept),
        by the compiled step; None where that does not apply (the look-ahead then takes a snapshot around
        ``loads_ahead``). The look-ahead of one step (``rthm_mj.aero.preview``) needs no snapshot then."""
        cs, rotor = self._compiled, self.rotor
        if cs is None or cs.rotor is not rotor or cs.wind is not self.wind or rotor.phi is None:
            return None
        v_hub = self._hub_velocity(hub_velocity_mps)
        sin_psi, cos_psi = self._trig()
        omega, pitch = self.drivetrain.omega_rad_s, self.controller.pitch_rad
        out = cs.loads(self.time_s, v_hub, omega, pitch, sin_psi, cos_psi, False)
        return None if out is None else out[0]

    def _advance(self, omega: float, torque: float) -> float:
        """Controller and drivetrain over one step under the aerodynamic ``torque``; returns the generator torque."""
        dtr = self.drivetrain
        n_gear = self.turbine.drivetrain.gearbox_ratio
        if self.fixed_rpm is not None:
            dtr.azimuth_rad = (dtr.azimuth_rad + self.dt_s * omega) % (2.0 * math.pi)
            return torque / n_gear * self.turbine.drivetrain.gearbox_efficiency
        gen_torque, _ = self.controller.step(omega * n_gear)
        dtr.step(torque, gen_torque, self.dt_s)
        return gen_torque

    # -- look-ahead (rthm_mj.aero.preview): the state is explicit, so it can be saved, run ahead and put back --
    def snapshot(self) -> RotorSnapshot:
        """The rotor's whole state (time, drivetrain, controller, BEM warm start) for ``restore``."""
        return RotorSnapshot.of(self)

    def restore(self, snap: RotorSnapshot) -> None:
        """Put back a state taken by ``snapshot`` (the rotor then steps exactly as it would have from it)."""
        snap.apply(self)

    def coast(self, torque_Nm: float) -> None:
        """One step of the controller and drivetrain under a given aerodynamic torque, without the BEM (the
        cheap form of the look-ahead, see ``rthm_mj.aero.preview``)."""
        self._advance(self.drivetrain.omega_rad_s, float(torque_Nm))
        self.time_s += self.dt_s

    def preview(self, leads, hub_velocity_mps: float, hub_acceleration_mps2: float = 0.0, *, exact=False, mode_hz=None):
        """Thrust (N) ``leads`` steps after the last step's sample, the rotor left untouched: see
        ``rthm_mj.aero.preview.preview_thrust``."""
        return preview_thrust(self, leads, hub_velocity_mps, hub_acceleration_mps2, exact=exact, mode_hz=mode_hz)
