"""The reference tower's exchange as the linear map of MuJoCo's own step about the preloaded equilibrium.

The reference simulation applies an ideal force to the reference tower (no loading hardware, no noise). Over one
exchange MuJoCo's step (semi-implicit Euler, 0.5 ms, ``n_substeps`` of them, the force held) is a map
(s_k, f_k) -> s_{k+1} of the joint state s = (q - q_eq, qdot) and of the force; the sensors read after the
exchange (tower-top displacement, velocity, acceleration, base moment) and the body positions are functions y of
the same (s_k, f_k). ``LinearReferenceTower`` replaces both by their first-order Taylor expansion about the static
equilibrium under the preload f0 (an exact fixed point: ``PhysicalSubstructure.reset`` settles it to 1e-11 N):

    s_{k+1} = A s_k + B (f_k - f0),      y_{k+1} = y_eq + C s_k + D (f_k - f0),

A, B, C, D by central differences of MuJoCo's exchange itself (the same 20 substeps the MuJoCo reference takes),
so the integrator's discretisation (its half-step lead of the response to a force, which the test and the
reference share) is kept exactly; only the geometric terms of second order in the tower's rotations are dropped
(sin, cos of the hinge angles in the mass matrix, gravity and the sensor positions). Their size is the rotation
itself times a constant of order 0.1: on LC1-LC5 (380 s) the linear reference's outputs differ from MuJoCo's by
< 1e-4 of their fluctuation (``tests/test_linear_reference.py``, ``benchmarks/bench_linear_reference.py``).
An exchange then costs one 20 x 20 matrix-vector product instead of 20 MuJoCo steps (~25x less).

Model scale, SI. ``reference_solver = "mujoco"`` in the test configuration runs MuJoCo's step instead.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.errors import ConfigError, RthmError
from rthm_mj.physical import PhysicalSubstructure, Sensors

#: central-difference steps: joint angles (rad) and rates (rad/s) about the equilibrium, and the force (N, model
#: scale). Truncation error ~ step^2 x the third derivative, round-off ~ 1e-16 / step: 1e-7 rad keeps both
#: below 1e-8 of the entries (measured: the matrices at 1e-6 and 1e-7 agree to 1e-9 of their largest entry).
STATE_STEP = 1e-7
FORCE_STEP = 1e-4
#: the outputs of one exchange: the four sensor values the reference records, then the body positions
_N_SENSORS = 4


class LinearReferenceTower:
    """A rig (``rthm_mj.hybrid.Rig``) for the reference run: the linearised exchange of ``phys`` (a noise-free
    ``PhysicalSubstructure`` of the tower alone with ideal rate sensors, reset with its preload) about its present
    state, which must be the static equilibrium under the preload. ``phys`` is used to build the map only; its
    data are left at the equilibrium."""

    def __init__(self, phys: PhysicalSubstructure):
        if phys.attached:
            raise ConfigError("the linear reference is for the tower alone (ideal loading system)")
        if phys.force_noise_N or phys.disp_noise_m or phys.rate_sensors != "ideal":
            raise ConfigError("the linear reference needs a noise-free rig with ideal rate sensors")
        self.dt_exchange = phys.dt_exchange
        self.body_names = phys.body_names
        self._phys = phys
        m, d = phys.model, phys.data
        self._dt_physics = float(m.opt.timestep)
        self._n_substeps = phys.n_substeps
        s0 = phys.read()
        self._f0 = float(s0.load_cell_N)  # the ideal force held at the reset: the preload
        self._q_eq, self._v_eq = d.qpos.copy(), d.qvel.copy()
        if d.qpos.size != d.qvel.size:
            raise ConfigError("the linear reference needs a tower of hinge joints (nq = nv)")
        if float(np.max(np.abs(self._v_eq), initial=0.0)) != 0.0:
            raise RthmError("the linear reference must start at rest")
        self.A, self.B, self.C, self.D, self.y_eq = self._linearise()
        self._time0 = float(s0.time_s)
        phys.reset(preload_N=self._f0)  # back to the equilibrium the map starts from
        self.reset_state(s0)

    # --- the map ---
    def _exchange(self, s: np.ndarray, f: float) -> tuple[np.ndarray, np.ndarray]:
        phys, nv = self._phys, self._q_eq.size
        d = phys.data
        d.time = 0.0
        d.qpos[:] = self._q_eq + s[:nv]
        d.qvel[:] = s[nv:]
        phys.apply_ideal_force(f)
        phys.advance()
        r = phys.read()
        y = np.concatenate(
            ([r.top_disp_m, r.top_vel_mps, r.top_acc_mps2, r.base_moment_Nm], phys.body_positions().ravel())
        )
        return np.concatenate((d.qpos - self._q_eq, d.qvel)), y

    def _linearise(self):
        n = 2 * self._q_eq.size
        zero = np.zeros(n)
        x_eq, y_eq = self._exchange(zero, self._f0)
        if float(np.max(np.abs(x_eq))) > 1e-9:
            raise RthmError(f"the linear reference must start at equilibrium (drift {np.max(np.abs(x_eq)):.3g})")
        A = np.empty((n, n))
        C = np.empty((y_eq.size, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = STATE_STEP
            xp, yp = self._exchange(e, self._f0)
            xm, ym = self._exchange(-e, self._f0)
            A[:, j] = (xp - xm) / (2.0 * STATE_STEP)
            C[:, j] = (yp - ym) / (2.0 * STATE_STEP)
        xp, yp = self._exchange(zero, self._f0 + FORCE_STEP)
        xm, ym = self._exchange(zero, self._f0 - FORCE_STEP)
        B = (xp - xm) / (2.0 * FORCE_STEP)
        D = (yp - ym) / (2.0 * FORCE_STEP)
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(C))):
            raise RthmError("the linear reference's matrices are not finite")
        return A, B, C, D, y_eq

    # --- the rig ---
    def reset_state(self, sample: Sensors) -> None:
        """At the equilibrium, with ``sample`` (the rig's reading after its reset) as the latest reading."""
        self._s = np.zeros(self.A.shape[0])
        self._f = self._f0
        self._time = self._time0
        self._sensors = sample
        self._bodies = self._phys.body_positions()

    def set_command(self, force_N: float) -> None:
        raise RthmError("the linear reference tower has no loading system: use apply_ideal_force")

    def apply_ideal_force(self, force_N: float) -> None:
        """The ideal force (model scale, +x) on the top block for the next exchange."""
        f = float(force_N)
        if not math.isfinite(f):
            raise RthmError(f"ideal force must be finite, got {force_N}")
        self._f = f

    def advance(self) -> None:
        """One exchange: the state and the readings at its end."""
        u = self._f - self._f0
        s = self._s
        y = self.y_eq + self.C @ s + self.D * u
        self._s = self.A @ s + self.B * u
        t = self._time
        for _ in range(self._n_substeps):  # MuJoCo's clock: one addition per physics step (the same floats)
            t += self._dt_physics
        self._time = t
        self._bodies = y[_N_SENSORS:].reshape(-1, 3)
        self._sensors = Sensors(t, self._f, float(y[0]), float(y[1]), float(y[2]), float(y[3]))

    def read(self) -> Sensors:
        """The reading at the end of the last exchange."""
        return self._sensors

    def body_positions(self, out: np.ndarray | None = None) -> np.ndarray:
        """World positions (m, model scale) of the bodies of ``body_names``, linearised like the sensors."""
        if out is None:
            return self._bodies.copy()
        out[...] = self._bodies
        return out
