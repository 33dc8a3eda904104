"""The physical substructure of the virtual RTHM test: the tuned MuJoCo tower with (or without) its loading
hardware, advanced one exchange at a time and read through its sensors. Model scale, SI, model-scale time.

One exchange (``dt_exchange``, default 0.01 s) is a whole number of physics steps (dm_control's habit:
a control step that is not a multiple of the physics step is refused). The motor command is held over the
exchange (zero-order hold); the actuator adds its transport delay and force-loop lag inside MuJoCo (actuator
``delay``/``nsample`` and ``dyntype="filterexact"``). Sensors are sampled at the end of each exchange; noise,
when configured, is Gaussian, seeded, drawn once per exchange and added to the load cell and displacement.

Rate sensors (``rate_sensors``): as in the paper's rig, the tower-top velocity and acceleration can come from the
displacement measurement itself (``"derived"``): the first and second derivative at the newest sample of the
least-squares cubic through the last ``RATE_WINDOW`` = 7 noisy displacement samples (a Savitzky-Golay
differentiator, Savitzky & Golay 1964; exact on any cubic: at the 3 Hz tower mode and the 100 Hz exchange the
velocity's gain is 1.0065 and its phase +0.7 deg, the acceleration's 1.12 and -2.7 deg), with the noise this
carries (the displacement noise times 1.52 / dt for the velocity, 1.24 / dt^2 for the acceleration).
``"ideal"``: MuJoCo's own noise-free velocity and acceleration sensors.

``apply_ideal_force`` is the reference simulation's ideal loading system: the force acts straight on the top block
at hub height (``xfrc_applied`` at its centre of mass) with no delay, no dynamics and no noise; the "load cell"
then reads that force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from rthm_mj.errors import ConfigError, RthmError
from rthm_mj.tower import mj_timers, names
from rthm_mj.tower.build import TowerModel
from rthm_mj.tower.modal import linearise
from rthm_mj.tower.stepped import stepped_model

RATE_SENSORS = ("derived", "ideal")
#: which bending planes the rig simulates: "fore-aft" (the side-side hinges removed: every load of the test is
#: fore-aft, and the side-side plane then stays exactly at rest, ``rthm_mj.tower.planar``) or "both"
PLANES = ("fore-aft", "both")
DEFAULT_PLANES = "fore-aft"
RATE_WINDOW = 7  # samples of the displacement differentiator (cubic fit)
RATE_DEGREE = 3


def _differentiator(window: int, degree: int = RATE_DEGREE) -> tuple[np.ndarray, np.ndarray]:
    """Weights (oldest..newest) of d/dt and d2/dt2 (per step, per step^2) at the newest sample of the least-squares
    polynomial of ``degree`` through ``window`` samples."""
    t = np.arange(-(window - 1), 1, dtype=float)  # newest at t = 0
    P = np.linalg.pinv(np.vander(t, degree + 1, increasing=True))  # rows: c0, c1, c2, ... of sum c_j t^j
    return P[1].copy(), 2.0 * P[2]


_NO_SENSOR = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_NO_CONSTRAINT = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
_NO_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def _unconstrained(m: mujoco.MjModel) -> bool:
    """True when no constraint can ever become active in ``m``: no equality, no joint or tendon limit, no friction
    loss, no contact (disabled, or no geom that collides). The constraint stage then only copies the smooth
    acceleration, so skipping it (mjDSBL_CONSTRAINT) leaves every number as it was."""
    no_contact = bool(m.opt.disableflags & _NO_CONTACT) or not np.any((m.geom_contype | m.geom_conaffinity) != 0)
    return (
        m.neq == 0
        and not np.any(m.jnt_limited)
        and not np.any(m.tendon_limited)
        and not np.any(m.dof_frictionloss)
        and not np.any(m.tendon_frictionloss)
        and no_contact
    )


@dataclass(frozen=True, slots=True)
class Sensors:
    """One sample at the end of an exchange (model scale): time (s), link force at the load cell (N, positive
    pushing the tower downwind, +x), fore-aft tower-top displacement (m), velocity (m/s) and acceleration
    (m/s^2) of the top-block centre."""

    time_s: float
    load_cell_N: float
    top_disp_m: float
    top_vel_mps: float
    top_acc_mps2: float
    #: fore-aft bending moment at the tower base (N m, model scale, positive when the top is pushed downwind),
    #: noise-free: see ``PhysicalSubstructure.base_moment_Nm``
    base_moment_Nm: float = math.nan


def _nonneg(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ConfigError(f"{name} must be a finite number >= 0, got {value}")
    return v


class PhysicalSubstructure:
    """Drive a :class:`~rthm_mj.tower.build.TowerModel` one exchange at a time.

    ``force_noise_N`` and ``disp_noise_m`` are the standard deviations of the load-cell and displacement noise;
    ``seed`` seeds them (``reset`` restarts the same sequence). ``planes``: see ``PLANES`` (default
    ``DEFAULT_PLANES``); ``model`` is the model stepped, ``tower_model`` the one given."""

    def __init__(
        self,
        tower_model: TowerModel,
        dt_exchange: float = 0.01,
        *,
        force_noise_N: float = 0.0,
        disp_noise_m: float = 0.0,
        seed: int = 0,
        rate_sensors: str = "ideal",
        planes: str | None = None,
    ):
        if not isinstance(tower_model, TowerModel):
            raise ConfigError(f"tower_model must be a TowerModel (from build_tower), got {type(tower_model).__name__}")
        planes = DEFAULT_PLANES if planes is None else planes
        if planes not in PLANES:
            raise ConfigError(f"planes must be one of {', '.join(PLANES)}, got {planes!r}")
        self.planes = planes
        self.tower_model = tower_model
        stepped = stepped_model(tower_model, fore_aft=planes == "fore-aft")
        self.model = m = stepped.model
        self.dt_physics = float(m.opt.timestep)
        dt_exchange = float(dt_exchange)
        if not (math.isfinite(dt_exchange) and dt_exchange > 0):
            raise ConfigError(f"dt_exchange must be a finite number > 0 s, got {dt_exchange}")
        n = dt_exchange / self.dt_physics
        self.n_substeps = int(round(n))
        if self.n_substeps < 1 or abs(n - self.n_substeps) > 1e-9 * max(n, 1.0):
            raise ConfigError(
                f"dt_exchange ({dt_exchange} s) must be a whole multiple of the physics step {self.dt_physics} s"
            )
        self.dt_exchange = dt_exchange
        self.force_noise_N = _nonneg("force_noise_N", force_noise_N)
        self.disp_noise_m = _nonneg("disp_noise_m", disp_noise_m)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ConfigError(f"seed must be an integer, got {seed!r}")
        self.seed = int(seed)
        if rate_sensors not in RATE_SENSORS:
            raise ConfigError(f"rate_sensors must be one of {', '.join(RATE_SENSORS)}, got {rate_sensors!r}")
        self.rate_sensors = rate_sensors
        self._dv, self._da = _differentiator(RATE_WINDOW)
        self._dv /= dt_exchange
        self._da /= dt_exchange**2
        self._xhist = np.zeros(2 * RATE_WINDOW)  # doubled ring of displacement samples
        self._xpos = 0
        self.attached = tower_model.attached
        self.data = mujoco.MjData(m)
        # what the substeps skip: the sensors (read once, after the exchange) and, where none can arise, the
        # constraint stage
        self._skip = _NO_SENSOR | (_NO_CONSTRAINT if _unconstrained(m) else 0)
        self._opt = m.opt  # the options' wrapper, kept (forming it costs ~1 us, every exchange reads the flags)

        # everything is read by name, once
        self._adr_disp = m.sensor(names.SENSOR_TOP_DISP).adr[0]  # x = fore-aft
        self._adr_vel = m.sensor(names.SENSOR_TOP_VEL).adr[0]
        self._adr_acc = m.sensor(names.SENSOR_TOP_ACC).adr[0]
        self._block = m.body(names.TOP_BLOCK_BODY).id
        self._seg0 = m.body(names.segment_body(0)).id
        self._base_point = None  # world position of the tower base (set after the first forward pass)
        if self.attached:
            self._adr_cell = m.sensor(names.SENSOR_LOAD_CELL).adr[0]  # x component
            self._motor = m.actuator(names.MOTOR).id
            self._nsample = int(m.actuator_history[self._motor, 0])
            self.force_limit_N = float(m.actuator_ctrlrange[self._motor, 1])
        # views into MjData's buffers (fixed for its life: mj_resetData works in place), made once instead of at
        # every exchange (each attribute read of MjData makes a new array object)
        d = self.data
        self._sensordata = d.sensordata
        self._cfrc_seg0 = d.cfrc_int[self._seg0]
        self._com_seg0 = d.subtree_com[m.body_rootid[self._seg0]]
        self._xpos_bodies = d.xpos[1:]
        self.body_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, m.nbody))
        self._K = None  # joint-space stiffness, for the static preload (computed on first use)
        self.n_saturated = 0
        self.reset()

    # --- state ---
    def reset(self, preload_N: float = 0.0) -> None:
        """Back to t = 0 at rest. With ``preload_N`` (model scale) the tower starts in static equilibrium under
        that constant top force: for the attached model the motor command, its delay history and its lag state
        all hold the force and the link is compressed by it; for the tower alone the ideal force acts."""
        f = float(preload_N)
        if not math.isfinite(f):
            raise ConfigError(f"preload_N must be finite, got {preload_N}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._rng = np.random.default_rng(self.seed)
        self.n_saturated = 0
        self._ideal_N = 0.0
        if f != 0.0:
            if self.attached:
                f = self._clamp(f)
                d.ctrl[self._motor] = f
                if m.actuator_dyntype[self._motor] != mujoco.mjtDyn.mjDYN_NONE:
                    d.act[m.actuator_actadr[self._motor]] = f
                if self._nsample > 0:
                    mujoco.mj_initCtrlHistory(m, d, self._motor, None, np.full((self._nsample, 1), f))
            else:
                self._ideal_N = f
                d.xfrc_applied[self._block, 0] = f
            self._settle()
        mujoco.mj_forward(m, d)
        self._xpos = -1  # the differentiator's history starts at rest at the first sample
        self._sample()

    def _settle(self, tol_N: float = 1e-11, max_iter: int = 30) -> None:
        """Newton iterations on the static residual qfrc_smooth(q) = 0 with the linearised stiffness."""
        m, d = self.model, self.data
        if self._K is None:
            self._K = linearise(m).K
        for _ in range(max_iter):
            mujoco.mj_forward(m, d)
            r = d.qfrc_smooth
            if float(np.max(np.abs(r))) < tol_N:
                return
            d.qpos[:] += np.linalg.solve(self._K, r)
        raise RthmError(f"static preload did not converge (residual {float(np.max(np.abs(d.qfrc_smooth))):.3g} N)")

    # --- inputs ---
    def _clamp(self, f: float) -> float:
        lim = self.force_limit_N
        if f > lim or f < -lim:
            self.n_saturated += 1
            return lim if f > 0 else -lim
        return f

    def set_command(self, force_N: float) -> None:
        """Motor force command (model scale, N) for the next exchange. Beyond the actuator's force limit the
        command saturates (``n_saturated`` counts it)."""
        if not self.attached:
            raise RthmError(
                "set_command needs the loading hardware: build the tower with LoadingParams "
                "(the tower alone takes apply_ideal_force)"
            )
        f = float(force_N)
        if not math.isfinite(f):
            raise RthmError(f"motor command must be finite, got {force_N}")
        self.data.ctrl[self._motor] = self._clamp(f)

    def apply_ideal_force(self, force_N: float) -> None:
        """The ideal loading system: ``force_N`` (model scale, +x) straight onto the top block's centre (hub
        height) for the next exchange, no delay, no dynamics."""
        if self.attached:
            raise RthmError("apply_ideal_force is for the tower alone: build the tower with loading=None")
        f = float(force_N)
        if not math.isfinite(f):
            raise RthmError(f"ideal force must be finite, got {force_N}")
        self._ideal_N = f
        self.data.xfrc_applied[self._block, 0] = f

    @property
    def substep_disableflags(self) -> int:
        """The ``mjtDisableBit`` flags ``advance`` adds over the substeps (the sensors; the constraint stage where
        none can arise): for a benchmark that steps the same model as this rig does."""
        return self._skip

    # --- time ---
    def advance(self) -> None:
        """One exchange: ``n_substeps`` physics steps in one call, then one forward pass so that every sensor (the
        acceleration too) belongs to the state at the end of the exchange. The sensors are read only then, so the
        substeps skip them (mjDSBL_SENSOR: nothing in the dynamics reads a sensor, the state is bit-identical;
        tests/test_physical_speed.py); this and the single call save ~15 % of the physics time. A model in which
        no constraint can arise (the tower: no contact, limit, friction loss or equality) skips the constraint
        stage too (mjDSBL_CONSTRAINT; bit-identical, ~7 % of a step). MuJoCo's stage timers are paused over
        the exchange (``rthm_mj.tower.mj_timers``: bit-identical, ~18 % of the physics)."""
        self._physics()
        self._sample()

    def _physics(self) -> None:
        """The exchange's physics steps and forward pass (``advance`` without its sample)."""
        m, d, opt = self.model, self.data, self._opt
        flags = opt.disableflags
        clock = mj_timers.pause()  # MuJoCo's stage timers: 18 % of the rig's steps, read by nothing
        try:
            opt.disableflags = flags | self._skip
            try:
                mujoco.mj_step(m, d, self.n_substeps)
            finally:
                opt.disableflags = flags
            mujoco.mj_forward(m, d)
        finally:
            mj_timers.resume(clock)

    def drive(self, commands) -> np.ndarray:
        """Open loop: each of ``commands`` (motor force, model scale, N) held over one exchange, as
        ``set_command`` then ``advance``; returns the load-cell reading (noise included) at the end of each
        exchange. The rig ends exactly as after those calls (state, noise sequence, saturation count, the
        derived-rate history and ``read()``); only the readings nobody asked for in between (displacement rates,
        base moment) are not formed, which saves ~10 us of Python an exchange (an identification record of
        5600 exchanges, the oracle's pulse response of 4096)."""
        if not self.attached:
            raise RthmError("drive needs the loading hardware: build the tower with LoadingParams")
        c = np.asarray(commands, dtype=float)
        if c.ndim != 1:
            raise RthmError(f"commands must be a 1-D sequence of forces, got shape {c.shape}")
        if not np.all(np.isfinite(c)):
            k = int(np.flatnonzero(~np.isfinite(c))[0])
            raise RthmError(f"motor command must be finite, got {c[k]} at exchange {k}")
        out = np.empty(c.size)
        if c.size == 0:
            return out
        derived = self.rate_sensors == "derived"
        last = c.size - 1
        for k in range(last):
            self.set_command(float(c[k]))
            self._physics()
            f, x = self._draw()  # ``_sample``'s draws, without the rates and the base moment
            if derived:
                self._push(float(x))
            out[k] = f
        self.set_command(float(c[last]))  # the last exchange in full: read() is its sample
        self.advance()
        out[last] = self._sensors.load_cell_N
        return out

    def _draw(self):
        """The load cell and the displacement at the end of the exchange with their noise (drawn in this order);
        sets ``load_cell_clean_N``."""
        s = self._sensordata
        f = s[self._adr_cell] if self.attached else self._ideal_N
        self.load_cell_clean_N = float(f)
        if self.force_noise_N > 0.0 and self.attached:
            f += self.force_noise_N * self._rng.standard_normal()
        x = s[self._adr_disp]
        if self.disp_noise_m > 0.0:
            x += self.disp_noise_m * self._rng.standard_normal()
        return f, x

    def _sample(self) -> None:
        f, x = self._draw()
        if self.rate_sensors == "derived":
            v, a = self._rates(float(x))
        else:
            s = self._sensordata
            v, a = float(s[self._adr_vel]), float(s[self._adr_acc])
        self._sensors = Sensors(float(self.data.time), float(f), float(x), v, a, self.base_moment_Nm())

    def _push(self, x: float) -> None:
        """The newest displacement sample into the differentiator's history."""
        w, h = RATE_WINDOW, self._xhist
        if self._xpos < 0:  # at rest: every earlier sample equals this one
            h.fill(x)
            self._xpos = 0
        self._xpos = (self._xpos + 1) % w
        h[self._xpos] = h[self._xpos + w] = x

    def _rates(self, x: float) -> tuple[float, float]:
        """Velocity and acceleration from the newest displacement sample and the ones before it."""
        self._push(x)
        w = RATE_WINDOW
        win = self._xhist[self._xpos + 1 : self._xpos + 1 + w]  # oldest .. newest
        return float(self._dv.dot(win)), float(self._da.dot(win))  # BLAS ddot, as @ of two vectors

    def base_moment_Nm(self) -> float:
        """Fore-aft bending moment at the tower base (N m, model scale; positive when the top is pushed +x).

        From MuJoCo's interaction force between the static base and the first flexible segment (``cfrc_int``,
        the Newton-Euler balance of everything above it: applied and link forces, gravity, inertia), moved from
        its reference point c (the tree's centre of mass) to the base point p: tau_p = tau_c + (c - p) x f. The
        welded bottom half segment between the base and the first hinge is static and on the axis, so it adds
        nothing. The moment the base exerts on the tower is -M; a static tip force F at height L gives
        M = F L + the gravity (P-delta) share. Needs the acceleration stage (``mj_rnePostConstraint``), which
        the acceleration sensor runs in every forward pass."""
        if self._base_point is None:
            self._base_point = self.data.xpos[self.model.body(names.BASE_BODY).id].copy()
        f = self._cfrc_seg0  # views of d.cfrc_int[seg0] and d.subtree_com[root of seg0]
        c = self._com_seg0
        p = self._base_point
        # y component of tau_c + (c - p) x f_lin, with f = [torque(3), force(3)]
        tau_y = f[1] + (c[2] - p[2]) * f[3] - (c[0] - p[0]) * f[5]
        return float(-tau_y)

    # --- outputs ---
    def read(self) -> Sensors:
        """The sensor sample at the end of the last exchange (or of the reset)."""
        return self._sensors

    def body_positions(self, out: np.ndarray | None = None) -> np.ndarray:
        """World positions (m, model scale) of the bodies named in ``body_names``, shape (n_bodies, 3); written
        into ``out`` when given (no allocation)."""
        xpos = self._xpos_bodies
        if out is None:
            return xpos.copy()
        out[...] = xpos
        return out

    def body_position(self, name: str) -> np.ndarray:
        """World position (m) of one body by name."""
        return self.data.xpos[self.model.body(name).id].copy()
