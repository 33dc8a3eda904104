"""Froude scaling between full scale (prototype) and model scale, lambda = length ratio (default 90).

Every quantity exchanged in the hybrid loop passes through this module, once, here.
Froude similarity keeps g and the density of the fluid: with length ratio lambda,

    length L -> lambda, time T -> sqrt(lambda), mass M -> lambda^3,

and every other factor follows from the quantity's dimensions M^a L^b T^c:
    factor = lambda^(3a + b + c/2)      (full / model).
So velocity (L T^-1) scales by lambda^0.5, acceleration by 1, force (M L T^-2) by lambda^3, moment by
lambda^4, frequency by lambda^-0.5, power (M L^2 T^-3) by lambda^3.5, mass moment of inertia by lambda^5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rthm_mj.errors import ConfigError

#: Dimensional exponents (mass, length, time) of each quantity the loop exchanges.
DIMENSIONS: dict[str, tuple[int, int, int]] = {
    "length": (0, 1, 0),
    "time": (0, 0, 1),
    "mass": (1, 0, 0),
    "velocity": (0, 1, -1),
    "acceleration": (0, 1, -2),
    "force": (1, 1, -2),
    "moment": (1, 2, -2),
    "frequency": (0, 0, -1),
    "power": (1, 2, -3),
    "inertia": (1, 2, 0),
    "stiffness": (1, 0, -2),  # N/m
    "damping": (1, 0, -1),  # N s/m
}


@dataclass(frozen=True)
class FroudeScale:
    """Froude scaling with length ratio ``lam`` (full / model). ``to_full`` and ``to_model`` convert."""

    lam: float = 90.0

    def __post_init__(self):
        if not (math.isfinite(self.lam) and self.lam > 0):
            raise ConfigError(f"scale.lambda must be a finite number > 0, got {self.lam}")

    def factor(self, quantity: str) -> float:
        """Full-scale value divided by model-scale value for ``quantity`` (see DIMENSIONS)."""
        try:
            a, b, c = DIMENSIONS[quantity]
        except KeyError:
            raise ConfigError(f"unknown quantity {quantity!r}; known: {', '.join(DIMENSIONS)}") from None
        return self.lam ** (3 * a + b + 0.5 * c)

    def to_full(self, quantity: str, model_value):
        """Model-scale value -> full-scale value."""
        return model_value * self.factor(quantity)

    def to_model(self, quantity: str, full_value):
        """Full-scale value -> model-scale value."""
        return full_value / self.factor(quantity)


FROUDE_90 = FroudeScale(90.0)
