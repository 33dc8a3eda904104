"""Rigid drivetrain of the rotor: one rotational degree of freedom (the low-speed shaft).

J dOmega/dt = Q_aero - N * T_gen / eta with J = J_rotor + N^2 J_gen (Jonkman et al. 2009, sec. 5; the generator
inertia about the high-speed shaft is reflected through the gearbox ratio N = 97 squared). The ElastoDyn
drivetrain torsional spring (8.68e8 N m/rad, damper 6.2e6 N m s/rad) is deliberately not modelled: with rigid
blades its free-free mode sqrt(k (1/J_rotor + 1/(N^2 J_gen))) is at 2.2 Hz (test_aero_control), which a rotor
stepped every ~0.095 s full scale (omega dt = 1.3) could not integrate accurately with an explicit step, and the
thrust the hybrid loop needs does not depend on it.
Explicit state, ``reset()``; full-scale SI units, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DrivetrainParams:
    gearbox_ratio: float = 97.0
    gearbox_efficiency: float = 1.0
    generator_inertia_kg_m2: float = 534.116  # about the high-speed shaft
    rotor_inertia_kg_m2: float = 38677041.0  # 3 blades + hub about the low-speed shaft
    hub_inertia_kg_m2: float = 115926.0  # informative: already contained in rotor_inertia_kg_m2

    def __post_init__(self):
        for name in ("gearbox_ratio", "generator_inertia_kg_m2", "rotor_inertia_kg_m2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"drivetrain.{name} must be > 0, got {v}")
        if not (0.0 < self.gearbox_efficiency <= 1.0):
            raise ValueError(f"drivetrain.gearbox_efficiency must be in (0, 1], got {self.gearbox_efficiency}")

    @property
    def total_inertia_kg_m2(self) -> float:
        """Inertia about the low-speed shaft: J_rotor + N^2 J_gen (about 4.37e7 kg m^2 for the NREL 5 MW)."""
        return self.rotor_inertia_kg_m2 + self.gearbox_ratio**2 * self.generator_inertia_kg_m2


class RigidDrivetrain:
    """Rotor speed and azimuth integrated with semi-implicit Euler (speed first, then azimuth with the new speed)."""

    #: what a step or a reset changes (``rthm_mj.aero.preview.RotorSnapshot``)
    SNAPSHOT_STATE = ("omega_rad_s", "azimuth_rad", "_omega0", "_az0")

    def __init__(self, params: DrivetrainParams, omega_rad_s: float = 0.0, azimuth_rad: float = 0.0):
        self.params = params
        self._j = params.total_inertia_kg_m2
        self._omega0 = float(omega_rad_s)
        self._az0 = float(azimuth_rad)
        self.reset()

    def reset(self, omega_rad_s: float | None = None, azimuth_rad: float | None = None) -> None:
        if omega_rad_s is not None:
            self._omega0 = float(omega_rad_s)
        if azimuth_rad is not None:
            self._az0 = float(azimuth_rad)
        if not (math.isfinite(self._omega0) and self._omega0 >= 0.0):
            raise ValueError(f"rotor speed must be finite and >= 0 rad/s, got {self._omega0}")
        self.omega_rad_s = self._omega0
        self.azimuth_rad = self._az0

    def shaft_torque_Nm(self, gen_torque_Nm: float) -> float:
        """Generator torque seen on the low-speed shaft: N * T_gen / eta."""
        p = self.params
        return p.gearbox_ratio * gen_torque_Nm / p.gearbox_efficiency

    def step(self, aero_torque_Nm: float, gen_torque_Nm: float, dt_s: float) -> float:
        """Advance one step; returns the new rotor speed (rad/s). The rotor does not turn backwards (speed >= 0)."""
        acc = (aero_torque_Nm - self.shaft_torque_Nm(gen_torque_Nm)) / self._j
        self.omega_rad_s = max(0.0, self.omega_rad_s + dt_s * acc)
        self.azimuth_rad = (self.azimuth_rad + dt_s * self.omega_rad_s) % (2.0 * math.pi)
        return self.omega_rad_s
