"""NREL 5 MW baseline variable-speed, collective-pitch controller (Jonkman et al. 2009, NREL/TP-500-38060, ch. 7,
and the DISCON source it documents).

- Generator speed: 1st-order low-pass, alpha = exp(-dt * corner) (0.25 Hz corner).
- Generator torque: regions 1 (0), 1.5 (linear from cut-in), 2 (k w^2), 2.5 (linear with 10 % slip to rated),
  3 (constant power P_rated / w); torque <= VS_MaxTq and |dT/dt| <= VS_MaxRat.
- Pitch: gain-scheduled PI on the filtered speed error, GK = 1 / (1 + theta / KK), the integral of the error
  clamped so that GK*KI*int stays within the pitch limits (anti-windup), command clamped to [min, max] and its
  rate to +-8 deg/s. The blade pitch follows the command (no actuator dynamics, as ElastoDyn with DISCON).
Full-scale SI units, radians. Pure numerics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property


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


class BaselineController:
    """Discrete baseline controller, called once per rotor step ``dt_s``.

    ``pitch_control=False`` holds the blade pitch at its initial value (the paper's 18 m/s test "without pitch
    control": the pitch stays at the steady operating value for the mean wind, the torque law still runs).
    """

    #: what a step changes (``rthm_mj.aero.preview.RotorSnapshot``)
    SNAPSHOT_STATE = ("gen_speed_filt_rad_s", "pitch_rad", "int_speed_err", "gen_torque_Nm")

    def __init__(self, params: ControllerParams, dt_s: float, *, pitch_control: bool = True):
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"controller dt_s must be > 0, got {dt_s}")
        self.p = params
        self.dt_s = float(dt_s)
        self.pitch_control = bool(pitch_control)
        self._alpha = math.exp(-self.dt_s * params.corner_freq_rad_s)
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
