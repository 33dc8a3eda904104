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


def shifted_pulse(model: RationalModel, advance: float, n: int = 2048) -> np.ndarray:
    """``n`` samples of the pulse response of ``model`` made faster by ``advance`` exchanges (0 <= advance <= 1):
    the sampled response read between its samples, h'_k = (1 - a) h_k + a h_{k+1} (a shorter transport delay)."""
    h = model.pulse_response(n + 1)
    return (1.0 - advance) * h[:-1] + advance * h[1:]


class FirRig:
    """Command c_k -> load cell m_k = f0 + sum_j h_j (c_{k-j} - f0) + noise (the identification's pairing)."""

    def __init__(self, h: np.ndarray, f0: float, noise: float, seed: int):
        self.h = h
        self.f0 = f0
        self.past = np.zeros(h.size)  # newest first
        self.noise = noise
        self.rng = np.random.default_rng(seed)

    def step(self, c: float) -> float:
        self.past[1:] = self.past[:-1]
        self.past[0] = c - self.f0
        return self.f0 + float(self.h @ self.past) + self.noise * self.rng.standard_normal()
