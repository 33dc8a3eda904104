"""Linear stability of the hybrid loop on the exchange clock: closed-loop poles, tower-mode damping, critical
delay per compensator, delay margin, noise gain.

The loop, linearised about the load case's operating point (model scale, SI, model-scale time):

* the rotor: a change v of the tower-top velocity changes the thrust by -c_aero v (the relative wind falls as
  the top moves downwind), c_aero = dT/dV_rel from the BEM at the operating point's rotor speed and pitch
  (quasi-steady: the rotor speed and the pitch respond far slower than the tower mode); at model scale
  c = c_aero / lambda^2.5 (damping, N s/m); its previews (``preview-inverse``) likewise, at the extrapolated
  velocity (``rthm_mj.stability_loop``);
* the rate sensors as the test reads them (``rate_sensors``; the default "derived": the tower-top velocity and
  acceleration differentiated from the displacement by the rig's 7-sample cubic Savitzky-Golay filter, its lag
  and gain at every frequency included: ``rthm_mj.stability_loop.rate_sensor_model``);
* the exchange: the velocity read at t_k gives the desired force f_{k+1} = -c v_k, the compensator's command
  c_{k+1} = B(q^-1) / A(q^-1) f_{k+1} (``Compensator.linear_filter``: its identified parameters; for
  ``preview-inverse`` ``linear_lookahead``: the desired force and the previews through the rational form of its
  inverse) is held over [t_k, t_k + dt) (zero-order hold);
* the loading system: transport delay tau, first-order force lag T, and the rod + link + tower mechanics from the
  MuJoCo model linearised as ``rthm_mj.tower.modal`` does (M, K, C of the fore-aft plane with the rod's slide;
  the link's stiffness and damping are in K and C) (against MuJoCo's semi-implicit Euler at 0.5 ms the sampled
  model's load cell differs by 0.5 % RMS for a 0-8 Hz command, tests/test_stability.py);
* the reference: the ideal loading system applies (f_k + f_{k+1}) / 2 over [t_k, t_k + dt) on the reference
  tower alone, no delay.

The continuous plant x' = A x + B u(t - tau) with u held over each exchange is sampled exactly (the modified
z-transform: tau = N dt + eps splits each exchange into the parts driven by u_{k-N-1} and u_{k-N}), so the
discrete poles hold the ZOH, the delay and every mode's aliasing. The loop is stable when every pole of the
closed-loop matrix lies inside the unit circle.

Critical delay: the smallest transport delay in the allowed range (0 to 0.2 s, whole physics steps) at which the
loop is unstable, with the compensator identified on the loading system with that delay (as a lab re-identifies
after a change of its rig), found on a coarse grid and refined by bisection on the physics-step grid. A loop that
goes unstable and stable again within one coarse step would be missed (the grid step is reported). A compensator
that cannot be built at a delay (its identification refused: e.g. an unstable fitted model) is no loop there: the
report lists those delays. The tower mode of a loop is the pole pair near the rig's first frequency that a force
on the rig excites most at the tower top (``tower_mode_of``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import mujoco
import numpy as np
import scipy.linalg
from scipy import signal

from rthm_mj.aero.bem import rotor_loads
from rthm_mj.aero.operating_point import operating_point
from rthm_mj.aero.turbine import load_turbine
from rthm_mj.compensation.registry import NEEDS_BROADBAND
from rthm_mj.config import TestConfig
from rthm_mj.errors import RthmError
from rthm_mj.identify import identify_loading_system
from rthm_mj.stability_loop import feedback_path, ideal_velocity, loop_matrix, rate_sensor_model
from rthm_mj.tower import names
from rthm_mj.tower.build import TowerModel
from rthm_mj.tower.modal import linearise
from rthm_mj.virtual_test import SCALE, make_compensator, make_physical, make_tower

#: the transport delays a configuration may take (TestConfig.transport_delay_s), model-scale s
DELAY_RANGE_S = (0.0, 0.2)


# ---------------------------------------------------------------------------------------------- aero damping
@dataclass(frozen=True)
class AeroDamping:
    """Linearised rotor at the operating point of the mean wind (full scale): thrust slope dT/dV_rel at fixed
    rotor speed and pitch, and the damping ratio it adds to the reference tower's first fore-aft mode."""

    wind_mps: float
    rotor_speed_rpm: float
    pitch_deg: float
    thrust_N: float
    dT_dV_N_per_mps: float
    zeta_added: float

    def as_dict(self) -> dict:
        return {
            "dT_dV_kN_per_mps": self.dT_dV_N_per_mps / 1e3,
            "zeta_added": self.zeta_added,
            "wind_mps": self.wind_mps,
            "rotor_speed_rpm": self.rotor_speed_rpm,
            "pitch_deg": self.pitch_deg,
            "thrust_kN": self.thrust_N / 1e3,
        }


def thrust_slope(turbine, wind_mps: float, rpm: float, pitch_deg: float, dv_mps: float = 0.05) -> float:
    """dT/dV_rel (N per m/s, full scale) by a central difference of the steady BEM thrust in the hub velocity
    (the relative wind is wind - hub velocity) at fixed rotor speed and pitch. The thrust is smooth in V on
    this scale: the truncation error is O(dv^2 T''') ~ 1e-5 relative at dv = 0.05 m/s."""
    t_up = rotor_loads(turbine, wind_mps, rpm, pitch_deg, hub_velocity_mps=-dv_mps).thrust_N
    t_dn = rotor_loads(turbine, wind_mps, rpm, pitch_deg, hub_velocity_mps=dv_mps).thrust_N
    return float((t_up - t_dn) / (2.0 * dv_mps))


def aero_damping(cfg: TestConfig, *, turbine=None) -> AeroDamping:
    """The rotor's aerodynamic damping at the operating point of ``cfg.wind_mps`` (no shear, uniform)."""
    turbine = load_turbine() if turbine is None else turbine
    op = operating_point(turbine, cfg.wind_mps)
    c_full = thrust_slope(turbine, cfg.wind_mps, op.rotor_speed_rpm, op.pitch_deg)
    ref = rig_model(make_tower(cfg, cfg.reference_tower, with_loading=False))
    c_model = c_full / SCALE.factor("damping")
    zeta_added = ref.mode_zeta(c_model) - ref.mode_zeta(0.0)
    return AeroDamping(cfg.wind_mps, op.rotor_speed_rpm, op.pitch_deg, op.thrust_N, c_full, zeta_added)


# ------------------------------------------------------------------------------------------ the linear rig
@dataclass
class RigModel:
    """Continuous-time linear model of the rig (model scale): x' = A x + B u, tower-top velocity v = Cv x, load
    cell f = Cf x (None for the tower alone). u is the motor command (with hardware; its delay and lag are
    outside A/inside A: the lag is a state) or the ideal force on the top block (tower alone)."""

    A: np.ndarray
    B: np.ndarray
    Cv: np.ndarray
    Cf: np.ndarray | None
    f1_hz: float  # first fore-aft frequency (undamped, with the hardware when attached)
    attached: bool
    n_dof: int = 0  # fore-aft dofs: the state is [q (n_dof), v (n_dof)] (+ the lag's force)
    lag_s: float = 0.0
    dt_physics_s: float = 0.0  # MuJoCo's step (sample_rig integrates as MuJoCo does)
    minv_damping: np.ndarray | None = None  # M^-1 D, D the dofs' own damping (implicit in MuJoCo's Euler)
    Cx: np.ndarray | None = None  # tower-top displacement x = Cx state (what the derived rate sensor differentiates)

    def mode_zeta(self, c_top: float) -> float:
        """Damping ratio of the first fore-aft mode of the tower alone with a dashpot c_top (N s/m) on the top
        block (continuous time: u = -c_top v)."""
        if self.attached:
            raise RthmError("mode_zeta is for the tower alone (its input is the force on the top block)")
        return _zeta_near(np.linalg.eigvals(self.A - c_top * np.outer(self.B, self.Cv)), 2.0 * math.pi * self.f1_hz)


def _zeta_near(s: np.ndarray, w1: float) -> float:
    s = s[s.imag > 0]
    k = int(np.argmin(np.abs(np.abs(s) - w1)))
    return float(-s[k].real / abs(s[k]))


def rig_model(tm: TowerModel) -> RigModel:
    """Linearise the tower (and its loading hardware) of ``tm`` about rest, fore-aft plane only."""
    m = tm.model
    lin = linearise(m)
    idx = lin.fa
    M, K, C = lin.plane("fa")
    n = idx.size
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jac, None, m.site(names.TOP_SITE).id)
    j_top = jac[0, idx]
    minv = np.linalg.inv(M)
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    f1 = math.sqrt(w2[0]) / (2.0 * math.pi)
    if not tm.attached:
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ K, -minv @ C]])
        B = np.concatenate([np.zeros(n), minv @ j_top])
        Cv = np.concatenate([np.zeros(n), j_top])
        Cx = np.concatenate([j_top, np.zeros(n)])
        dmp = minv @ np.diag(m.dof_damping[idx])
        return RigModel(A, B, Cv, None, f1, False, n, 0.0, float(m.opt.timestep), dmp, Cx)
    b = np.zeros(m.nv)
    b[m.joint(names.ROD_SLIDE).dofadr[0]] = m.actuator_gear[m.actuator(names.MOTOR).id, 0]
    b = b[idx]
    ten = m.tendon(names.LINK_TENDON).id
    j_l = np.array(d.ten_J).reshape(m.ntendon, m.nv)[ten, idx]
    k_l, c_l = float(m.tendon_stiffness[ten]), float(m.tendon_damping[ten])
    lag = tm.loading.force_lag_s
    Cv = np.concatenate([np.zeros(n), j_top])
    Cx = np.concatenate([j_top, np.zeros(n)])
    Cf = np.concatenate([-k_l * j_l, -c_l * j_l])  # link compression: pushes the tower downwind
    if lag > 0:
        A = np.zeros((2 * n + 1, 2 * n + 1))
        A[:n, n : 2 * n] = np.eye(n)
        A[n : 2 * n, :n] = -minv @ K
        A[n : 2 * n, n : 2 * n] = -minv @ C
        A[n : 2 * n, 2 * n] = minv @ b
        A[2 * n, 2 * n] = -1.0 / lag
        B = np.zeros(2 * n + 1)
        B[2 * n] = 1.0 / lag
        Cv, Cf, Cx = np.append(Cv, 0.0), np.append(Cf, 0.0), np.append(Cx, 0.0)
    else:
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ K, -minv @ C]])
        B = np.concatenate([np.zeros(n), minv @ b])
    dmp = minv @ np.diag(m.dof_damping[idx])
    return RigModel(A, B, Cv, Cf, f1, True, n, lag, float(m.opt.timestep), dmp, Cx)


# ---------------------------------------------------------------------------------- sampling and the loop
class _Modal:
    """x' = A x + B u in the eigenbasis of A (diagonalisable: distinct modes), for many exact samplings:
    e^{At} = V e^{Lt} V^-1 and int_0^t e^{As} ds B = V diag((e^{lt} - 1) / l) V^-1 B."""

    def __init__(self, A: np.ndarray, B: np.ndarray):
        lam, V = np.linalg.eig(A)
        self.lam, self.V, self.Vinv = lam, V, np.linalg.inv(V)
        self.Bm = self.Vinv @ B

    def phi_gamma(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        e = np.exp(self.lam * t)
        small = np.abs(self.lam * t) < 1e-8
        integ = np.where(small, t, (e - 1.0) / np.where(small, 1.0, self.lam))
        phi = (self.V * e) @ self.Vinv
        gam = self.V @ (integ * self.Bm)
        return phi.real, gam.real


def sample_delayed(A: np.ndarray, B: np.ndarray, dt: float, tau: float, modal: _Modal | None = None):
    """Exact sampling of x' = A x + B u(t - tau), u held over each period dt:
    x_{k+1} = Phi x_k + G1 u_{k-N-1} + G0 u_{k-N} with tau = N dt + eps, 0 <= eps < dt,
    G0 = int_0^{dt-eps} e^{As} ds B, G1 = e^{A(dt-eps)} int_0^{eps} e^{As} ds B. Returns (Phi, G0, G1, N).
    (Checked against scipy.linalg.expm of the augmented matrix, Van Loan's method, in the tests.)"""
    if not (math.isfinite(tau) and tau >= 0):
        raise ValueError(f"tau must be >= 0, got {tau}")
    md = _Modal(A, B) if modal is None else modal
    N = int(math.floor(tau / dt + 1e-12))
    eps = tau - N * dt
    phi, _ = md.phi_gamma(dt)
    phi_a, g_a = md.phi_gamma(dt - eps)
    g_b = md.phi_gamma(eps)[1] if eps > 0 else np.zeros(B.shape)
    return phi, g_a, phi_a @ g_b, N


def sample_rig(rig: RigModel, dt: float, tau: float):
    """Sampling of the rig as MuJoCo integrates it: semi-implicit Euler at the physics step h with the dofs' own
    damping D implicit (MuJoCo's Euler: (M + h D)(v+ - v) = h f(q, v), then q+ = q + h v+), the force lag exact
    over the step (``filterexact``), the command delayed by tau (whole physics steps) and held over the exchange.
    Returns (Phi, G0, G1, N) as ``sample_delayed``. Against MuJoCo's own steps it agrees to 2e-4 RMS for a
    15-35 Hz command, where the exact sampling of the continuous model is 8 % off (tests/test_stability.py)."""
    h = rig.dt_physics_s
    n_sub = int(round(dt / h))
    if n_sub < 1 or abs(n_sub * h - dt) > 1e-9 * dt:
        raise ValueError(f"dt_exchange ({dt}) must be a whole multiple of the physics step {h}")
    nd = int(round(tau / h))
    if abs(nd * h - tau) > 1e-6 * h + 1e-12:
        raise ValueError(f"transport delay {tau} s must be a whole number of physics steps ({h} s)")
    n, size = rig.n_dof, rig.A.shape[0]
    P = np.eye(size)
    G = np.zeros(size)
    implicit = np.eye(n) if rig.minv_damping is None else np.linalg.inv(np.eye(n) + h * rig.minv_damping)
    P[n : 2 * n] += h * implicit @ rig.A[n : 2 * n]
    G[n : 2 * n] = h * implicit @ rig.B[n : 2 * n]
    P[:n] = np.eye(size)[:n] + h * P[n : 2 * n]
    G[:n] = h * G[n : 2 * n]
    if rig.lag_s > 0:
        e = math.exp(-h / rig.lag_s)
        P[2 * n] = 0.0
        P[2 * n, 2 * n] = e
        G[2 * n] = 1.0 - e
    m, j0 = divmod(nd, n_sub)
    powers = [np.eye(size)]
    for _ in range(n_sub):
        powers.append(P @ powers[-1])
    # substep j of an exchange acts with the command of m + 1 exchanges ago when j < j0, else of m ago
    g1 = sum((powers[n_sub - 1 - j] @ G for j in range(j0)), np.zeros(size))
    g0 = sum((powers[n_sub - 1 - j] @ G for j in range(j0, n_sub)), np.zeros(size))
    return powers[n_sub], g0, g1, m


class LinearRig:
    """The sampled linear rig as a ``Rig`` (``rthm_mj.hybrid``): set_command / advance / read, one exchange at a
    time, from ``sample_delayed``. Used to identify the loading system on the linear model (as
    ``identify_loading_system`` does on the MuJoCo rig, milliseconds instead of seconds) and to check the linear
    model against MuJoCo. ``reset(preload_N)`` starts in static equilibrium under a constant command. Load-cell
    noise as ``PhysicalSubstructure`` (Gaussian, seeded, one draw per sample)."""

    def __init__(
        self,
        rig: RigModel,
        dt_exchange: float,
        tau: float,
        *,
        force_noise_N: float = 0.0,
        seed: int = 0,
        modal: _Modal | None = None,
    ):
        if not rig.attached:
            raise RthmError("LinearRig needs the model with its loading hardware")
        self.rig = rig
        self.dt_exchange = float(dt_exchange)
        self.phi, self.g0, self.g1, self.N = sample_rig(rig, self.dt_exchange, tau)
        self.force_noise_N = float(force_noise_N)
        self.seed = int(seed)
        self._x_unit = -np.linalg.solve(rig.A, rig.B)  # static state per unit constant command
        self.reset()

    def reset(self, preload_N: float = 0.0) -> None:
        f = float(preload_N)
        self.x = f * self._x_unit
        self.u = np.full(self.N + 2, f)  # u[0] = the command being set, u[j] = the one j exchanges ago
        self.t = 0.0
        self._rng = np.random.default_rng(self.seed)
        self._read()

    def set_command(self, force_N: float) -> None:
        self.u[0] = float(force_N)

    def advance(self) -> None:
        u = self.u
        self.x = self.phi @ self.x + (self.g0 * u[self.N] + self.g1 * u[self.N + 1])
        u[1:] = u[:-1]
        self.t += self.dt_exchange
        self._read()

    def _read(self) -> None:
        f = float(self.rig.Cf @ self.x)
        if self.force_noise_N > 0:
            f += self.force_noise_N * self._rng.standard_normal()
        self._sample = (self.t, f, float(self.rig.Cv @ self.x))

    def read(self):
        t, f, v = self._sample
        return _LinearSample(t, f, v)


@dataclass(frozen=True)
class _LinearSample:
    time_s: float
    load_cell_N: float
    top_vel_mps: float


def closed_loop(
    A: np.ndarray,
    B: np.ndarray,
    Cv: np.ndarray,
    dt: float,
    tau: float,
    gain: float,
    filt: tuple[np.ndarray, np.ndarray] | None = None,
    *,
    ideal: bool = False,
    modal: _Modal | None = None,
    sampled=None,
) -> np.ndarray:
    """The closed-loop matrix of the sampled loop with velocity feedback f_{k+1} = -gain Cv x_k through the filter
    ``filt`` = (b, a) in q^-1 (the compensator; None = identity), the command held over [t_k, t_k + dt) and
    delayed by tau. ``ideal``: the reference's ideal loading, u over [t_k, t_k + dt) = (f_k + f_{k+1}) / 2,
    no filter. ``sampled``: (Phi, G0, G1, N) from ``sample_rig`` instead of the exact sampling of (A, B)."""
    phi, g0, g1, N = sample_delayed(A, B, dt, tau, modal) if sampled is None else sampled
    n = A.shape[0]
    if ideal:
        # state [x_k, v_{k-1}]: u_k = -gain (Cv x_k + v_{k-1}) / 2
        top = phi - 0.5 * gain * np.outer(g0, Cv)
        out = np.zeros((n + 1, n + 1))
        out[:n, :n] = top
        out[:n, n] = -0.5 * gain * g0
        out[n, :n] = Cv
        return out
    b, a = (np.ones(1), np.ones(1)) if filt is None else filt
    path = feedback_path((np.asarray(b, float), np.asarray(a, float)), gain, ideal_velocity(Cv), dt)
    return loop_matrix((phi, g0, g1, N), path)


def spectral_radius(Acl: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


def mode_of(poles_z: np.ndarray, f_hz: float, dt: float) -> tuple[float, float]:
    """(frequency Hz, damping ratio) of the discrete pole pair nearest f_hz: s = ln(z) / dt."""
    z = poles_z[poles_z.imag > 1e-12]
    if z.size == 0:
        return math.nan, math.nan
    s = np.log(z) / dt
    k = int(np.argmin(np.abs(s.imag - 2.0 * math.pi * f_hz)))
    return float(abs(s[k]) / (2.0 * math.pi)), float(-s[k].real / abs(s[k]))


def tower_mode_of(Acl: np.ndarray, rig: RigModel, dt: float, band: float = 0.3) -> tuple[float, float, np.ndarray]:
    """(frequency Hz, damping ratio, poles) of the closed loop's tower mode: among the pole pairs within +-``band``
    of the rig's first frequency, the one the loop shows most, by the modal residue from a force on the rig (its
    input B) to the tower-top displacement Cx. Nearest in frequency alone can pick a compensator pole that the rig
    cancels: ``preview-inverse``'s inverse has a pole on the rig's antiresonance (|z| = 0.998 near the tower
    mode, zeta ~0.01), which is neither excited by the rotor nor seen at the tower top."""
    # left and right eigenvectors (no inverse of V: the delay line and an FIR's shift register give a defective
    # eigenvalue 0, V singular)
    lam, VL, V = scipy.linalg.eig(Acl, left=True, right=True)
    n = rig.A.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):  # the delay line's poles at z = 0: s = -inf
        s = np.log(lam.astype(complex)) / dt
    f = np.abs(s.imag) / (2.0 * math.pi)
    pick = np.flatnonzero((lam.imag > 1e-12) & (np.abs(f - rig.f1_hz) <= band * rig.f1_hz))
    if pick.size == 0 or rig.Cx is None:
        hz, zeta = mode_of(lam, rig.f1_hz, dt)
        return hz, zeta, lam
    wv = np.abs(np.sum(VL[:, pick].conj() * V[:, pick], axis=0))  # w_i^H v_i: the residue's normalisation
    residue = np.abs(rig.Cx @ V[:n, pick]) * np.abs(VL[:n, pick].conj().T @ rig.B) / np.maximum(wv, 1e-300)
    k = int(pick[np.argmax(residue)])
    return float(abs(s[k]) / (2.0 * math.pi)), float(-s[k].real / abs(s[k])), lam


def filter_noise_gain(filt, n: int = 2048) -> float:
    """2-norm of the filter's impulse response (white-noise gain; inf if it is unstable)."""
    b, a = filt
    if np.any(np.abs(np.roots(a)) >= 1.0) if np.size(a) > 1 else False:
        return math.inf
    x = np.zeros(n)
    x[0] = 1.0
    return float(np.sqrt(np.sum(signal.lfilter(b, a, x) ** 2)))


def first_unstable(is_unstable, grid: np.ndarray, step: float) -> float | None:
    """Smallest value of ``grid`` (ascending) where ``is_unstable`` holds, refined by bisection down to ``step``
    between it and the grid point before; None if it holds nowhere."""
    prev = None
    for g in grid:
        if is_unstable(float(g)):
            if prev is None:
                return float(g)
            lo, hi = prev, float(g)  # stable at lo, unstable at hi
            while hi - lo > step * 1.5:
                mid = lo + step * round((hi - lo) / (2 * step))
                if is_unstable(mid):
                    hi = mid
                else:
                    lo = mid
            return hi
        prev = float(g)
    return None


# -------------------------------------------------------------------------------------------- the report
@dataclass
class CompensatorStability:
    name: str
    critical_delay_s: float | None
    delay_margin_s: float | None
    tower_mode_zeta: float | None
    tower_mode_hz: float | None
    spectral_radius: float | None
    noise_gain: float | None
    poles_z: np.ndarray | None = None
    note: str | None = None
    #: frequency (Hz, model scale) of the pole that leaves the unit circle first, at the critical delay
    critical_mode_hz: float | None = None
    #: the delays of the search (s) at which the compensator could not be built (its identification refused)
    refused_s: tuple[float, ...] = ()

    def as_dict(self, with_poles: bool = False) -> dict:
        ms = lambda v: None if v is None else v * 1e3
        out = {
            "critical_delay_ms": ms(self.critical_delay_s),
            "critical_mode_hz": self.critical_mode_hz,
            "delay_margin_ms": ms(self.delay_margin_s),
            "tower_mode_zeta": self.tower_mode_zeta,
            "tower_mode_hz": self.tower_mode_hz,
            "spectral_radius": self.spectral_radius,
            "noise_gain": self.noise_gain,
        }
        if self.refused_s:
            out["refused_delays_ms"] = [round(t * 1e3, 6) for t in self.refused_s]
        if self.note:
            out["note"] = self.note
        if with_poles and self.poles_z is not None:
            out["poles_z"] = [[float(p.real), float(p.imag)] for p in self.poles_z if p.imag >= 0]
        return out


@dataclass
class StabilityReport:
    config: TestConfig
    aero: AeroDamping
    configured_delay_s: float
    reference_zeta: float
    reference_hz: float
    reference_poles_z: np.ndarray
    compensators: dict[str, CompensatorStability] = field(default_factory=dict)
    grid_step_s: float = 0.0

    def as_dict(self, with_poles: bool = False) -> dict:
        ref = {"tower_mode_zeta": self.reference_zeta, "tower_mode_hz": self.reference_hz}
        if with_poles:
            ref["poles_z"] = [[float(p.real), float(p.imag)] for p in self.reference_poles_z if p.imag >= 0]
        return {
            "aero_damping": self.aero.as_dict(),
            "compensators": {k: v.as_dict(with_poles) for k, v in self.compensators.items()},
            "reference": ref,
            "load_case": self.config.name,
            "configured_delay_ms": self.configured_delay_s * 1e3,
            "delay_range_ms": [DELAY_RANGE_S[0] * 1e3, DELAY_RANGE_S[1] * 1e3],
            "search_grid_ms": self.grid_step_s * 1e3,
        }


class _Loop:
    """The test's loop at a given transport delay: the rig linearised once (the delay is not in M, K, C), the
    identification re-run on the MuJoCo rig with that delay (cached) for the compensators that use it."""

    def __init__(self, cfg: TestConfig, c_model: float, offset_N: float, *, mujoco_identification: bool = False):
        self.cfg = cfg
        self.c = c_model
        self.offset_N = offset_N
        self.mujoco_identification = mujoco_identification
        self.tower = make_tower(cfg, cfg.tower, with_loading=True)
        self.rig = rig_model(self.tower)
        self.modal = _Modal(self.rig.A, self.rig.B)
        self.h = float(self.tower.model.opt.timestep)
        self.sensors = rate_sensor_model(self.rig.A, self.rig.Cv, self.rig.Cx, cfg.dt_exchange_s, cfg.rate_sensors)
        self._ident: dict[tuple[int, bool], object] = {}

    def identification(self, tau: float, broadband: bool = False):
        """The test's identification (sine delay test + multisine, and the PRBS record for the compensators that
        fit a loading-system model: ``identify_loading_system``) about the mean force with the load cell's noise,
        on the rig with transport delay ``tau``: on the sampled linear rig (default; the plant is linear, so this
        is the same experiment in milliseconds) or on MuJoCo."""
        key = (round(tau / self.h), bool(broadband))
        if key not in self._ident:
            cfg = self.cfg
            delay = key[0] * self.h
            if self.mujoco_identification:
                tm = make_tower(cfg.replace(transport_delay_s=delay), cfg.tower, with_loading=True)
                phys = make_physical(cfg, tm, noisy=True)
            else:
                phys = LinearRig(
                    self.rig, cfg.dt_exchange_s, delay, force_noise_N=cfg.force_noise_N, seed=cfg.seed, modal=self.modal
                )
            self._ident[key] = identify_loading_system(
                phys,
                offset_N=self.offset_N,
                excitation_s=cfg.identification_s,
                seed=cfg.seed,
                prbs_order=cfg.prbs_order if broadband else None,
                prbs_amplitude_N=cfg.prbs_amplitude_N,
            )
        return self._ident[key]

    def compensator(self, name: str, tau: float):
        """The compensator ``name`` as the test builds it after identifying the rig with delay ``tau``."""
        ident = self.identification(tau, name in NEEDS_BROADBAND) if name != "none" else None
        comp = make_compensator(with_compensator(self.cfg, name), ident)
        comp.reset()
        return comp

    def compensator_filter(self, name: str, tau: float):
        """(compensator, its linear description: ``linear_lookahead()`` where it takes previews, else
        ``linear_filter()``; None when it has none)."""
        comp = self.compensator(name, tau)
        lookahead = getattr(comp, "linear_lookahead", None)
        return comp, (lookahead() if lookahead is not None else comp.linear_filter())

    def matrix(self, name: str, tau: float) -> np.ndarray:
        comp, filt = self.compensator_filter(name, tau)
        if filt is None:
            raise _NoLinearForm(name)
        r = self.rig
        dt = self.cfg.dt_exchange_s
        path = feedback_path(filt, self.c, self.sensors, dt, mode_hz=getattr(comp, "preview_mode_hz", None))
        return loop_matrix(sample_rig(r, dt, tau), path)


class _NoLinearForm(Exception):
    pass


def with_compensator(cfg: TestConfig, name: str) -> TestConfig:
    """``cfg`` with compensator ``name``: its ``compensator_params`` belong to ``cfg.compensator`` and go only with
    it (another compensator gets its defaults)."""
    if name == cfg.compensator:
        return cfg
    return cfg.replace(compensator=name, compensator_params={})


def analyse(
    cfg: TestConfig,
    compensators,
    *,
    grid_step_s: float = 0.01,
    with_critical: bool = True,
    mujoco_identification: bool = False,
) -> StabilityReport:
    """The stability report of ``cfg`` for the named compensators (see the module docstring)."""
    aero = aero_damping(cfg)
    c = aero.dT_dV_N_per_mps / SCALE.factor("damping")
    dt = cfg.dt_exchange_s
    ref_rig = rig_model(make_tower(cfg, cfg.reference_tower, with_loading=False))
    ref_z = np.linalg.eigvals(
        closed_loop(ref_rig.A, ref_rig.B, ref_rig.Cv, dt, 0.0, c, ideal=True, sampled=sample_rig(ref_rig, dt, 0.0))
    )
    ref_hz, ref_zeta = mode_of(ref_z, ref_rig.f1_hz, dt)
    loop = _Loop(cfg, c, aero.thrust_N / SCALE.factor("force"), mujoco_identification=mujoco_identification)
    tau0 = loop.tower.loading.transport_delay_s
    report = StabilityReport(cfg, aero, tau0, ref_zeta, ref_hz, ref_z, grid_step_s=grid_step_s)
    h = loop.h
    grid = np.arange(DELAY_RANGE_S[0], DELAY_RANGE_S[1] + 0.5 * h, grid_step_s)
    for name in compensators:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # large noise gains at long delays are reported, not warned
            try:
                Acl = loop.matrix(name, tau0)
            except ValueError as exc:  # e.g. "poly" without its order
                report.compensators[name] = CompensatorStability(
                    name, None, None, None, None, None, None, note=f"cannot build the compensator: {exc}"
                )
                continue
            except _NoLinearForm:
                report.compensators[name] = CompensatorStability(
                    name,
                    None,
                    None,
                    None,
                    None,
                    None,
                    None,
                    note="the command is not a linear filter of the desired"
                    " force (it feeds back the measured force): no linear analysis",
                )
                continue
            hz, zeta, z = tower_mode_of(Acl, loop.rig, dt)
            filt = loop.compensator_filter(name, tau0)[1]
            ng = filter_noise_gain(filt) if isinstance(filt, tuple) else filt.noise_gain
            crit = crit_hz = None
            refused: list[float] = []
            if with_critical:
                crit = first_unstable(lambda t, c=name, r=refused: _unstable(loop, c, t, r), grid, h)
            if crit is not None:
                zc = np.linalg.eigvals(loop.matrix(name, crit))
                crit_hz = float(abs(np.angle(zc[np.argmax(np.abs(zc))])) / (2.0 * math.pi * dt))
        note = None
        if refused:
            lo, hi = min(refused) * 1e3, max(refused) * 1e3
            where = (
                f"at {lo:g} ms" if len(refused) == 1 else f"at {len(refused)} of the delays searched ({lo:g}-{hi:g} ms)"
            )
            note = (
                f"the compensator cannot be built {where} (its identification is refused there); "
                "the critical delay is the smallest delay at which it builds and the loop is unstable"
            )
        report.compensators[name] = CompensatorStability(
            name,
            crit,
            None if crit is None else crit - tau0,
            zeta,
            hz,
            float(np.max(np.abs(z))),
            ng,
            z,
            note,
            crit_hz,
            tuple(sorted(refused)),
        )
    return report


def _unstable(loop: _Loop, name: str, tau: float, refused: list[float]) -> bool:
    """Whether the loop with compensator ``name`` is unstable at delay ``tau``; a compensator that cannot be built
    there (its identification refused, e.g. an unstable fitted model) is no loop: not unstable, noted in
    ``refused``."""
    try:
        return spectral_radius(loop.matrix(name, tau)) >= 1.0
    except ValueError:
        refused.append(tau)
        return False
