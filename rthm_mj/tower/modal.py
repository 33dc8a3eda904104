"""Modal analysis of the MuJoCo tower: linearisation about the straight, unloaded equilibrium and a free-decay
simulation as an independent check.

Linearisation (model scale, SI): M from MuJoCo's joint-space inertia (``mj_fullM``, armature included); K and C
by central finite differences of the generalised force f(q, v) = qfrc_passive - qfrc_bias (joint and tendon
springs/dampers, gravity) about q = 0, v = 0:  K = -df/dq, C = -df/dv. Gravity's geometric (P-delta) stiffness
is in K. The undamped modes solve the generalised eigenproblem K phi = w^2 M phi; damped modes come from the
state matrix [[0, I], [-M^-1 K, -M^-1 C]] with zeta = -Re(s) / |s|.

The fore-aft (FA) plane holds the ``fa_*`` hinges (and the actuator rod's slide); side-side (SS) the ``ss_*``
hinges. At q = 0 the planes decouple, so each is solved on its own, which keeps the degenerate FA/SS pairs apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from rthm_mj.errors import RthmError
from rthm_mj.tower import mj_timers, names


@dataclass(frozen=True)
class Linearisation:
    """Full joint-space matrices (nv x nv) and the dof indices of the two bending planes."""

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    fa: np.ndarray
    ss: np.ndarray

    def plane(self, which: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, K, C) restricted to the dofs of plane ``"fa"`` or ``"ss"``."""
        idx = self._idx(which)
        ix = np.ix_(idx, idx)
        return self.M[ix], self.K[ix], self.C[ix]

    def _idx(self, which: str) -> np.ndarray:
        if which not in ("fa", "ss"):
            raise ValueError(f"plane must be 'fa' or 'ss', got {which!r}")
        return self.fa if which == "fa" else self.ss


def plane_dofs(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Dof indices of the fore-aft plane (fa_* hinges, rod slide) and of the side-side plane (ss_* hinges)."""
    fa, ss = [], []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if name is None:
            raise RthmError(f"joint {j} of the tower model has no name")
        if name.startswith("fa_") or name == names.ROD_SLIDE:
            fa.append(model.jnt_dofadr[j])
        elif name.startswith("ss_"):
            ss.append(model.jnt_dofadr[j])
        else:
            raise RthmError(f"joint {name!r} belongs to neither bending plane")
    return np.array(fa, dtype=int), np.array(ss, dtype=int)


def _generalised_force(model, data, out: np.ndarray) -> None:
    mujoco.mj_forward(model, data)
    np.subtract(data.qfrc_passive, data.qfrc_bias, out=out)


def linearise(model: mujoco.MjModel, *, eps: float = 1e-6) -> Linearisation:
    """Linearise about q = 0, v = 0 with zero actuator force. ``eps`` is the finite-difference step (rad for
    hinges, m for slides); with central differences the truncation error is O(eps^2) (gravity terms only, the
    springs are linear) and the round-off about 1e-16 |f| / eps."""
    if model.nq != model.nv:
        raise RthmError("the tower model must have only hinge and slide joints (nq == nv)")
    nv = model.nv
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, M)
    K = np.zeros((nv, nv))
    C = np.zeros((nv, nv))
    fp, fm = np.zeros(nv), np.zeros(nv)
    for j in range(nv):
        for arr, out in ((data.qpos, K), (data.qvel, C)):
            arr[j] = eps
            _generalised_force(model, data, fp)
            arr[j] = -eps
            _generalised_force(model, data, fm)
            arr[j] = 0.0
            out[:, j] = -(fp - fm) / (2.0 * eps)
    # K is the Hessian of the potential energy and C = c I + tendon terms: both symmetric up to round-off
    K = 0.5 * (K + K.T)
    C = 0.5 * (C + C.T)
    fa, ss = plane_dofs(model)
    return Linearisation(M, K, C, fa, ss)


def undamped_modes(M: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies (Hz, ascending) and M-orthonormal mode shapes (columns) of K phi = w^2 M phi.
    A non-positive eigenvalue means the chain buckles under gravity: RthmError."""
    w2, phi = scipy.linalg.eigh(K, M)
    if w2[0] <= 0.0:
        raise RthmError(f"the tower is unstable (buckles under gravity): lowest eigenvalue w^2 = {w2[0]:.3g} s^-2")
    return np.sqrt(w2) / (2.0 * math.pi), phi


def damped_modes(M: np.ndarray, K: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies |s| / (2 pi) (Hz, ascending) and damping ratios -Re(s) / |s| of the state matrix
    A = [[0, I], [-M^-1 K, -M^-1 C]]; one entry per oscillatory pair (Im s > 0) or real root."""
    n = M.shape[0]
    minv_k = np.linalg.solve(M, K)
    minv_c = np.linalg.solve(M, C)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-minv_k, -minv_c]])
    s = np.linalg.eigvals(A)
    s = s[s.imag >= 0.0]
    s = s[np.argsort(np.abs(s))]
    return np.abs(s) / (2.0 * math.pi), -s.real / np.abs(s)


@dataclass(frozen=True)
class ModalResult:
    """Frequencies (Hz) and damping ratios of both bending planes, from the linearisation."""

    f_fa_hz: np.ndarray  # undamped natural frequencies, fore-aft, ascending
    f_ss_hz: np.ndarray
    zeta_fa: np.ndarray  # damping ratios of the damped modes, in the order of their |s|
    zeta_ss: np.ndarray
    omega_max_rad_s: float  # highest natural circular frequency of the model (sets the stable time step)
    mode_fa1: np.ndarray  # first fore-aft mode shape (nv vector, zeros outside the plane)


def modal_analysis(model: mujoco.MjModel, lin: Linearisation | None = None) -> ModalResult:
    lin = linearise(model) if lin is None else lin
    out = {}
    for p in ("fa", "ss"):
        M, K, C = lin.plane(p)
        f, phi = undamped_modes(M, K)
        fd, z = damped_modes(M, K, C)
        out[p] = (f, z, phi)
    omega_max = 2.0 * math.pi * max(out["fa"][0][-1], out["ss"][0][-1])
    shape = np.zeros(model.nv)
    shape[lin.fa] = out["fa"][2][:, 0]
    return ModalResult(out["fa"][0], out["ss"][0], out["fa"][1], out["ss"][1], omega_max, shape)


@dataclass(frozen=True)
class MassReport:
    """Total mass (kg) of the tower (tube + flange + block) and its centre-of-mass height above SWL (m)."""

    mass_kg: float
    com_z_m: float


def tower_mass(model: mujoco.MjModel, segments: int) -> MassReport:
    """Mass and centre of mass of the tower bodies of a compiled model, read by name (loading hardware excluded)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    ids = [model.body(n).id for n in names.tower_bodies(segments)]
    m = model.body_mass[ids]
    return MassReport(float(m.sum()), float(m @ data.xipos[ids, 2] / m.sum()))


@dataclass(frozen=True)
class FreeDecay:
    """Free vibration of the tower top released from the first-mode shape."""

    f1_hz: float  # natural frequency f_d / sqrt(1 - zeta^2) from the mean zero-crossing period
    f1_damped_hz: float  # f_d from the mean zero-crossing period
    zeta1: float  # from the logarithmic decrement of successive peaks
    n_crossings: int
    n_peaks: int


def _crossing_times(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    s = np.signbit(x)
    k = np.nonzero(s[1:] != s[:-1])[0]
    return t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])  # linear interpolation


def _peaks(x: np.ndarray) -> np.ndarray:
    """Values of the local maxima of x refined by a parabola through the three samples around each."""
    k = np.nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0))[0] + 1
    a, b, c = x[k - 1], x[k], x[k + 1]
    den = a - 2 * b + c
    off = np.where(den != 0, 0.5 * (a - c) / np.where(den != 0, den, 1.0), 0.0)
    return b - 0.25 * (a - c) * off


def log_decrement_zeta(peaks: np.ndarray) -> float:
    """Damping ratio from successive peak amplitudes: delta = -slope of ln(peak) per cycle (least squares),
    zeta = delta / sqrt(4 pi^2 + delta^2)."""
    if peaks.size < 3:
        raise RthmError(f"free decay: {peaks.size} peaks found, need at least 3")
    slope = np.polyfit(np.arange(peaks.size), np.log(peaks), 1)[0]
    delta = -slope
    return float(delta / math.sqrt(4.0 * math.pi**2 + delta * delta))


def free_decay(
    model: mujoco.MjModel,
    *,
    plane: str = "fa",
    amplitude_m: float = 1e-3,
    periods: float = 12.0,
    lin: Linearisation | None = None,
) -> FreeDecay:
    """Release the tower from its first-mode shape of ``plane`` (top-block displacement ``amplitude_m``, model
    scale, small enough to stay linear), integrate with MuJoCo at the model's own time step for ``periods``
    periods, and measure the frequency from the zero crossings of the top displacement and the damping from
    the logarithmic decrement of its peaks."""
    if not (math.isfinite(amplitude_m) and 0 < amplitude_m <= 0.02):
        raise ValueError(f"amplitude_m must be in (0, 0.02] m, got {amplitude_m}")
    if not (math.isfinite(periods) and 3 <= periods <= 1000):
        raise ValueError(f"periods must be in [3, 1000], got {periods}")
    lin = linearise(model) if lin is None else lin
    M, K, _ = lin.plane(plane)
    f, phi = undamped_modes(M, K)
    shape = np.zeros(model.nv)
    shape[lin._idx(plane)] = phi[:, 0]
    axis = 0 if plane == "fa" else 1
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)
    site = model.site(names.TOP_SITE).id
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, site)
    data.qpos[:] = shape * (amplitude_m / float(jacp[axis] @ shape))
    x0 = float(data.site_xpos[site, axis])  # rest position (q = 0)
    dt = model.opt.timestep
    n = int(math.ceil(periods / (f[0] * dt)))
    t = np.empty(n)
    x = np.empty(n)
    clock = mj_timers.pause()
    try:
        for k in range(n):
            mujoco.mj_step(model, data)  # site_xpos is from the forward pass at the start of this step
            t[k] = data.time - dt
            x[k] = data.site_xpos[site, axis] - x0
    finally:
        mj_timers.resume(clock)
    if not np.all(np.isfinite(x)):
        raise RthmError("free decay diverged (non-finite tower-top displacement)")
    tc = _crossing_times(t, x)
    if tc.size < 4:
        raise RthmError(f"free decay: {tc.size} zero crossings, need at least 4")
    fd = (tc.size - 1) / (2.0 * (tc[-1] - tc[0]))
    pk = _peaks(x)
    zeta = log_decrement_zeta(pk)
    return FreeDecay(float(fd / math.sqrt(1.0 - zeta * zeta)), float(fd), zeta, int(tc.size), int(pk.size))
