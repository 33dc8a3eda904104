"""Loading-system models shared by the compensator tests (not a test module)."""

from __future__ import annotations

import numpy as np

from rthm_mj.compensation.loading_fit import RationalModel


def rig_like_model(dt_s: float) -> RationalModel:
    """A loading system like the rig's at exchange step ``dt_s``: one step of dead time, a force-loop lag (pole
    0.5), a resonance at 3.07 Hz (|z| 0.99) and an antiresonance at 3.15 Hz (|z| 0.985), unit static gain."""
    p1 = 0.99 * np.exp(2j * np.pi * 3.07 * dt_s)
    z1 = 0.985 * np.exp(2j * np.pi * 3.15 * dt_s)
    a = np.real(np.poly([0.5, p1, np.conj(p1)]))
    b = np.real(np.poly([z1, np.conj(z1)]))
    b *= np.sum(a) / np.sum(b)
    return RationalModel(b=b, a=a, nk=1)
