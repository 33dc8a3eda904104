"""NREL 5 MW baseline variable-speed, collective-pitch controller (Jonkman et al. 2009, NREL/TP-500-38060, ch. 7,
and the DISCON source it documents).

- Generator speed: 1st-order low-pass, alpha = exp(-dt * corner) (0.25 Hz corner).
- Generator torque: regions 1 (0), 1.5 (linear from cut-in), 2 (k w^2), 2.5 (linear with 10 % slip to rated),
  3 (constant power P_rated / w); torque <= VS_MaxTq and |dT/dt| <= VS_MaxRat.
- Pitch: gain-scheduled PI on the filtered speed error, GK = 1 / (1 + theta / KK), the integral of the error
  clamped so that GK*KI*int stays within the pitch limits (anti-windup), command clamped to [min, max] and its
  rate to +-8 deg/s. The blade pitch follows the command (no actuator dynamics, as ElastoDyn with DISCON).
Full-scale SI units, radians. Pure numerics: Python, and the same step compiled (``_step_kernel``, numba where it
runs: ``rthm_mj.aero.compiled``) in the same arithmetic and order, which tests/test_aero_control.py compares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from rthm_mj.aero.compiled import available, njit


@dataclass(frozen=True)
class ControllerParams:
    corner_freq_rad_s: float = 1.570796
    pc_kp_s: float = 0.01882681
    pc_ki: float = 0.008068634
    pc_kk_rad: float = 0.1099965
    pc_min_pitch_rad: float = 0.0
    pc_max_pitch_rad: float = 1.570796
    pc_max_rate_rad_s: float = 0.1396263
    pc_ref_gen_speed_rad_s: float = 122.9096
    vs_cutin_gen_speed_rad_s: float = 70.16224
    vs_rgn2_gen_speed_rad_s: float = 91.21091
    vs_rgn2_k_Nm_per_rad2_s2: float = 2.332287
    vs_rated_gen_speed_rad_s: float = 121.6805
    vs_rated_power_W: float = 5296610.0
    vs_max_torque_Nm: float = 47402.91
    vs_max_torque_rate_Nm_s: float = 15000.0
    vs_slip_percent: float = 10.0
    vs_rgn3_min_pitch_rad: float = 0.01745329

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise ValueError(f"controller.{f.name} must be finite, got {v}")
            if f.name != "pc_min_pitch_rad" and v <= 0.0 and f.name != "vs_rgn3_min_pitch_rad":
                raise ValueError(f"controller.{f.name} must be > 0, got {v}")
        if not (self.vs_cutin_gen_speed_rad_s < self.vs_rgn2_gen_speed_rad_s < self.vs_rated_gen_speed_rad_s):
            raise ValueError(
                "controller speeds must satisfy vs_cutin < vs_rgn2 < vs_rated "
                f"(got {self.vs_cutin_gen_speed_rad_s}, {self.vs_rgn2_gen_speed_rad_s}, "
                f"{self.vs_rated_gen_speed_rad_s})"
            )
        if not (self.pc_min_pitch_rad < self.pc_max_pitch_rad):
            raise ValueError("controller.pc_min_pitch_rad must be < pc_max_pitch_rad")
        if self.transition_gen_speed_rad_s is None:
            raise ValueError(
                "controller: region 2 and 2.5 torque laws do not intersect (vs_rgn2_k too large for vs_slip_percent)"
            )

    # Derived constants, as computed in the DISCON initialisation block (once per parameter set: the torque law
    # reads them at every controller step).
    @cached_property
    def sync_gen_speed_rad_s(self) -> float:
        """VS_SySp = VS_RtGnSp / (1 + 0.01 VS_SlPc): synchronous speed of the region 2.5 induction-machine line."""
        return self.vs_rated_gen_speed_rad_s / (1.0 + 0.01 * self.vs_slip_percent)

    @cached_property
    def slope15_Nm_s(self) -> float:
        """VS_Slope15 = VS_Rgn2K VS_Rgn2Sp^2 / (VS_Rgn2Sp - VS_CtInSp)."""
        w2 = self.vs_rgn2_gen_speed_rad_s
        return self.vs_rgn2_k_Nm_per_rad2_s2 * w2 * w2 / (w2 - self.vs_cutin_gen_speed_rad_s)

    @cached_property
    def slope25_Nm_s(self) -> float:
        """VS_Slope25 = (VS_RtPwr / VS_RtGnSp) / (VS_RtGnSp - VS_SySp)."""
        wr = self.vs_rated_gen_speed_rad_s
        return (self.vs_rated_power_W / wr) / (wr - self.sync_gen_speed_rad_s)

    @cached_property
    def transition_gen_speed_rad_s(self) -> float | None:
        """VS_TrGnSp: where k w^2 meets the region 2.5 line (the smaller root of k w^2 = S25 (w - w_sync))."""
        k, s, ws = self.vs_rgn2_k_Nm_per_rad2_s2, self.slope25_Nm_s, self.sync_gen_speed_rad_s
        disc = s * (s - 4.0 * k * ws)
        if disc < 0.0:
            return None
        return (s - math.sqrt(disc)) / (2.0 * k)


def torque_law_Nm(p: ControllerParams, gen_speed_rad_s: float, pitch_rad: float) -> float:
    """Steady generator-torque law of the baseline controller (no rate limit), DISCON's region logic."""
    w = gen_speed_rad_s
    if w >= p.vs_rated_gen_speed_rad_s or pitch_rad >= p.vs_rgn3_min_pitch_rad:  # region 3
        t = p.vs_rated_power_W / max(w, 1e-6)
    elif w <= p.vs_cutin_gen_speed_rad_s:  # region 1
        t = 0.0
    elif w < p.vs_rgn2_gen_speed_rad_s:  # region 1.5
        t = p.slope15_Nm_s * (w - p.vs_cutin_gen_speed_rad_s)
    elif w < p.transition_gen_speed_rad_s:  # region 2
        t = p.vs_rgn2_k_Nm_per_rad2_s2 * w * w
    else:  # region 2.5
        t = p.slope25_Nm_s * (w - p.sync_gen_speed_rad_s)
    return min(t, p.vs_max_torque_Nm)


def torque_region(p: ControllerParams, gen_speed_rad_s: float, pitch_rad: float) -> str:
    """Name of the torque region ("1", "1.5", "2", "2.5", "3") the steady law is in."""
    w = gen_speed_rad_s
    if w >= p.vs_rated_gen_speed_rad_s or pitch_rad >= p.vs_rgn3_min_pitch_rad:
        return "3"
    if w <= p.vs_cutin_gen_speed_rad_s:
        return "1"
    if w < p.vs_rgn2_gen_speed_rad_s:
        return "1.5"
    if w < p.transition_gen_speed_rad_s:
        return "2"
    return "2.5"


def gain_schedule(p: ControllerParams, pitch_rad: float) -> float:
    """GK = 1 / (1 + theta / PC_KK) (Jonkman 2009 ch. 7: the pitch sensitivity doubles at theta = KK)."""
    return 1.0 / (1.0 + pitch_rad / p.pc_kk_rad)


#: the compiled step's constants, in ``_consts``' order
(_ALPHA, _DT, _RATED_W, _RGN3_PITCH, _RATED_P, _CUTIN_W, _RGN2_W, _SLOPE15, _TRANS_W, _K2, _SLOPE25, _SYNC_W,
 _MAX_T, _MAX_T_RATE, _KK, _REF_W, _KI, _KP, _MIN_P, _MAX_P, _MAX_P_RATE) = range(21)  # fmt: skip


def _consts(p: ControllerParams, alpha: float, dt: float) -> np.ndarray:
    return np.array(
        [
            alpha, dt, p.vs_rated_gen_speed_rad_s, p.vs_rgn3_min_pitch_rad, p.vs_rated_power_W,
            p.vs_cutin_gen_speed_rad_s, p.vs_rgn2_gen_speed_rad_s, p.slope15_Nm_s, p.transition_gen_speed_rad_s,
            p.vs_rgn2_k_Nm_per_rad2_s2, p.slope25_Nm_s, p.sync_gen_speed_rad_s, p.vs_max_torque_Nm,
            p.vs_max_torque_rate_Nm_s, p.pc_kk_rad, p.pc_ref_gen_speed_rad_s, p.pc_ki, p.pc_kp_s,
            p.pc_min_pitch_rad, p.pc_max_pitch_rad, p.pc_max_rate_rad_s,
        ]
    )  # fmt: skip


@njit
def _max(a, b):
    """Python's ``max(a, b)`` (the first unless the second is larger)."""
    return b if b > a else a


@njit
def _min(a, b):
    """Python's ``min(a, b)``."""
    return b if b < a else a


@njit
def _step_kernel(c, gen_speed, filt, pitch, integ, torque, pitch_control):
    """``BaselineController.step`` compiled (``c``: ``_consts``); returns the new (filtered speed, pitch, integral,
    generator torque). Every line is the Python step's, in its order."""
    dt = c[_DT]
    filt = (1.0 - c[_ALPHA]) * gen_speed + c[_ALPHA] * filt
    w = filt
    if w >= c[_RATED_W] or pitch >= c[_RGN3_PITCH]:  # torque_law_Nm
        t_cmd = c[_RATED_P] / _max(w, 1e-6)
    elif w <= c[_CUTIN_W]:
        t_cmd = 0.0
    elif w < c[_RGN2_W]:
        t_cmd = c[_SLOPE15] * (w - c[_CUTIN_W])
    elif w < c[_TRANS_W]:
        t_cmd = c[_K2] * w * w
    else:
        t_cmd = c[_SLOPE25] * (w - c[_SYNC_W])
    t_cmd = _min(t_cmd, c[_MAX_T])
    dt_max = c[_MAX_T_RATE] * dt
    torque += _min(_max(t_cmd - torque, -dt_max), dt_max)
    if pitch_control:
        gk = 1.0 / (1.0 + pitch / c[_KK])  # gain_schedule
        err = w - c[_REF_W]
        integ += err * dt
        lo, hi = c[_MIN_P] / (gk * c[_KI]), c[_MAX_P] / (gk * c[_KI])
        integ = _min(_max(integ, lo), hi)
        cmd = gk * c[_KP] * err + gk * c[_KI] * integ
        cmd = _min(_max(cmd, c[_MIN_P]), c[_MAX_P])
        rate = _min(_max((cmd - pitch) / dt, -c[_MAX_P_RATE]), c[_MAX_P_RATE])
        pitch = _min(_max(pitch + rate * dt, c[_MIN_P]), c[_MAX_P])
    return filt, pitch, integ, torque


class BaselineController:
    """Discrete baseline controller, called once per rotor step ``dt_s``.

    ``pitch_control=False`` holds the blade pitch at its initial value (the paper's 18 m/s test "without pitch
    control": the pitch stays at the steady operating value for the mean wind, the torque law still runs).
    ``compiled`` (default True): ``step`` by the compiled kernel where numba runs (the same numbers, ~0.8 instead of
    ~2.9 us a step, one core); False: the Python step, the reference.
    """

    #: what a step changes (``rthm_mj.aero.preview.RotorSnapshot``)
    SNAPSHOT_STATE = ("gen_speed_filt_rad_s", "pitch_rad", "int_speed_err", "gen_torque_Nm")

    def __init__(self, params: ControllerParams, dt_s: float, *, pitch_control: bool = True, compiled: bool = True):
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"controller dt_s must be > 0, got {dt_s}")
        self.p = params
        self.dt_s = float(dt_s)
        self.pitch_control = bool(pitch_control)
        self._alpha = math.exp(-self.dt_s * params.corner_freq_rad_s)
        self.compiled = bool(compiled) and available()
        self._consts_for = (params, self._alpha, self.dt_s)  # what the compiled step's constants were made for
        self._c = _consts(params, self._alpha, self.dt_s)
        self.reset(params.pc_ref_gen_speed_rad_s, 0.0)

    def reset(self, gen_speed_rad_s: float, pitch_rad: float, gen_torque_Nm: float | None = None) -> None:
        """Start from a (steady) state: filter at the speed, integrator so that the PI output equals the pitch."""
        p = self.p
        if not (p.pc_min_pitch_rad <= pitch_rad <= p.pc_max_pitch_rad):
            raise ValueError(
                f"initial pitch must be in [{p.pc_min_pitch_rad}, {p.pc_max_pitch_rad}] rad, got {pitch_rad}"
            )
        self.gen_speed_filt_rad_s = float(gen_speed_rad_s)
        self.pitch_rad = float(pitch_rad)
        gk = gain_schedule(p, pitch_rad)
        # PI output = GK*KP*err + GK*KI*int; at the steady state err = 0 and the integral carries the pitch.
        self.int_speed_err = pitch_rad / (gk * p.pc_ki)
        self.gen_torque_Nm = (
            torque_law_Nm(p, gen_speed_rad_s, pitch_rad) if gen_torque_Nm is None else float(gen_torque_Nm)
        )

    def step(self, gen_speed_rad_s: float) -> tuple[float, float]:
        """One controller update from the measured generator speed; returns (generator torque N m, pitch rad)."""
        if self.compiled:
            key = self._consts_for
            if key[0] is not self.p or key[1] != self._alpha or key[2] != self.dt_s:  # changed since: made again
                self._consts_for = (self.p, self._alpha, self.dt_s)
                self._c = _consts(self.p, self._alpha, self.dt_s)
            self.gen_speed_filt_rad_s, self.pitch_rad, self.int_speed_err, self.gen_torque_Nm = _step_kernel(
                self._c, float(gen_speed_rad_s), self.gen_speed_filt_rad_s, self.pitch_rad, self.int_speed_err,
                self.gen_torque_Nm, self.pitch_control,
            )  # fmt: skip
            return self.gen_torque_Nm, self.pitch_rad
        p, dt = self.p, self.dt_s
        # generator-speed low-pass filter
        self.gen_speed_filt_rad_s = (1.0 - self._alpha) * gen_speed_rad_s + self._alpha * self.gen_speed_filt_rad_s
        wf = self.gen_speed_filt_rad_s
        # torque: steady law from the filtered speed and the last pitch command, then the rate limit
        t_cmd = torque_law_Nm(p, wf, self.pitch_rad)
        dt_max = p.vs_max_torque_rate_Nm_s * dt
        self.gen_torque_Nm += min(max(t_cmd - self.gen_torque_Nm, -dt_max), dt_max)
        if self.pitch_control:
            gk = gain_schedule(p, self.pitch_rad)
            err = wf - p.pc_ref_gen_speed_rad_s
            self.int_speed_err += err * dt
            lo, hi = p.pc_min_pitch_rad / (gk * p.pc_ki), p.pc_max_pitch_rad / (gk * p.pc_ki)
            self.int_speed_err = min(max(self.int_speed_err, lo), hi)  # anti-windup
            cmd = gk * p.pc_kp_s * err + gk * p.pc_ki * self.int_speed_err
            cmd = min(max(cmd, p.pc_min_pitch_rad), p.pc_max_pitch_rad)
            rate = min(max((cmd - self.pitch_rad) / dt, -p.pc_max_rate_rad_s), p.pc_max_rate_rad_s)
            self.pitch_rad = min(max(self.pitch_rad + rate * dt, p.pc_min_pitch_rad), p.pc_max_pitch_rad)
        return self.gen_torque_Nm, self.pitch_rad
