"""Test helpers for the aero tests: a steady power-law wind obeying the wind protocol of ``aero.wind``.

Used until/unless ``aero.wind.SteadyWind`` is importable; the protocol is ``u_at(t, y, z)``, ``hub_height_m``,
``mean_mps``, ``hub_u(t)``.
"""

from __future__ import annotations

import numpy as np


class PowerLawWind:
    def __init__(self, mean_mps: float, hub_height_m: float = 90.0, shear_exponent: float = 0.2, step=None):
        self.mean_mps = float(mean_mps)
        self.hub_height_m = float(hub_height_m)
        self.shear_exponent = float(shear_exponent)
        self.step = step  # optional (t_s, new_mean_mps): a step change of the hub speed

    def hub_u(self, t_s: float) -> float:
        if self.step is not None and t_s >= self.step[0]:
            return float(self.step[1])
        return self.mean_mps

    def u_at(self, t_s, y_m, z_m):
        z = np.asarray(z_m, dtype=float)
        return self.hub_u(t_s) * (z / self.hub_height_m) ** self.shear_exponent


def steady_wind(mean_mps, shear_exponent=0.2):
    """``aero.wind.SteadyWind`` when the wind package exists, else the local stand-in (same protocol)."""
    try:
        from aero.wind import SteadyWind  # noqa: PLC0415
    except ImportError:
        return PowerLawWind(mean_mps, shear_exponent=shear_exponent)
    return SteadyWind(mean_mps, hub_height_m=90.0, shear_exponent=shear_exponent)
