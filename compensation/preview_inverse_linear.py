"""``preview-inverse`` as a linear filter, for a linear stability analysis of the loop it closes.

The compensator's command is linear in its targets (``compensation.preview_inverse``, D = ``lead_steps``):

    c_{i+1} = sum_{n=0}^{N-1} g_n F_{i+1+D-n},    F_{i+1-m} = f_{i+1-m} (m >= 0),   F_{i+1+D-n} (n < D) previews,

the previews being the rotor's thrust of lead L made at exchange i, P^L_i (``refresh``: every lead 1..D made
anew at each exchange, at n = D - L; otherwise only lead D, made at exchange i - n). So

    c_{i+1} = R(q^-1) f_{i+1} + sum_L S_L(q^-1) P^L_i

with S_L the first D taps of g (FIR) and R the rest. The N-tap FIR g itself (4096 taps by default) is replaced by a
rational filter G = Num / Den with the same impulse response (so that a closed loop through it has a state of a
few tens, not thousands): the exact inverse of the fitted loading model, G = q^(D - nk) A / B, where that is causal
and stable (nk <= D, every zero of B inside the unit circle: what the regularised FIR converges to as lambda -> 0
and N -> inf), else an output-error fit (``fit_rational``) of G to g's frequency response. ``fir_error`` is the
relative 2-norm of the difference of the two impulse responses over the N taps (1.5e-5 on the LC2 rig's model).

How the previews depend on the tower motion (the rotor's linearised thrust, the velocity extrapolation of
``rthm_mj.aero.preview``) belongs to the loop, not to the compensator: the caller closes that part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rthm_mj.compensation.dsp import lfilter
from rthm_mj.compensation.loading_fit import fit_rational


@dataclass(frozen=True)
class LookAheadFilter:
    """c_{i+1} = [sum_m desired[m] f_{i+1-m} + sum_L sum_m preview[L][m] P^L_{i-m} - sum_{j>=1} a_j c_{i+1-j}]
    with a[0] = 1 (polynomials in q^-1); P^L_i the preview of lead L made at exchange i."""

    desired: np.ndarray
    preview: dict[int, np.ndarray]
    a: np.ndarray
    fir_error: float
    noise_gain: float
    form: str  # "exact inverse" or "fitted"


def _impulse(num: np.ndarray, den: np.ndarray, n: int) -> np.ndarray:
    x = np.zeros(n)
    x[0] = 1.0
    return lfilter(num, den, x)


def _error(rational, g: np.ndarray) -> float:
    """Relative 2-norm of the rational filter's impulse response against the FIR g, over g's taps."""
    num, den = rational
    return float(np.linalg.norm(_impulse(num, den, g.size) - g) / (np.linalg.norm(g) or 1.0))


def _exact_inverse(model, lead: int) -> tuple[np.ndarray, np.ndarray] | None:
    """q^(lead - nk) A / B normalised to B[0] = 1, or None where it is not causal and stable."""
    b, a, nk = np.asarray(model.b, float), np.asarray(model.a, float), int(model.nk)
    if nk > lead or b.size == 0 or b[0] == 0.0:
        return None
    if b.size > 1 and np.any(np.abs(np.roots(b)) >= 1.0):
        return None
    num = np.concatenate([np.zeros(lead - nk), a]) / b[0]
    return num, b / b[0]


def _fitted_inverse(g: np.ndarray, model, lead: int) -> tuple[np.ndarray, np.ndarray]:
    """An output-error rational fit of g's frequency response: poles where the model has zeros, numerator long
    enough for the look-ahead and the model's poles."""
    n_grid = 4096
    w = np.pi * np.arange(1, n_grid) / n_grid
    G = np.polyval(g[::-1], np.exp(-1j * w))
    fit = fit_rational(w, G, nb=len(model.a) - 1 + lead + model.nk, na=len(model.b) - 1, nk=0, iterations=30)
    return fit.b, fit.a


def lookahead_filter(comp) -> LookAheadFilter:
    """The linear description of a ``PreviewInverseCompensator`` at its identified parameters."""
    g = np.asarray(comp.g, float)
    D = int(comp.lead_steps)
    candidates = []
    exact = _exact_inverse(comp.model, D)
    if exact is not None:
        candidates.append(("exact inverse", *exact))
    if exact is None or _error(exact, g) > 1e-3:
        candidates.append(("fitted", *_fitted_inverse(g, comp.model, D)))
    stable = [c for c in candidates if c[2].size == 1 or np.all(np.abs(np.roots(c[2])) < 1.0)]
    if not stable:
        raise ValueError("preview-inverse: no stable rational form of its inverse FIR")
    form, num, den = min(stable, key=lambda c: _error(c[1:], g))
    err = _error((num, den), g)
    # split off the first D taps (the previews): Num = P Den + q^D N_R, P = the first D taps of the impulse response
    p = _impulse(num, den, D) if D > 0 else np.zeros(0)
    size = max(num.size, p.size + den.size - 1, D + 1)
    rest = np.zeros(size)
    rest[: num.size] += num
    rest[: p.size + den.size - 1] -= np.convolve(p, den)
    desired = rest[D:]
    if comp.refresh:  # lead L sits at n = D - L, made now
        preview = {lead: np.array([p[D - lead]]) for lead in range(1, D + 1)}
    else:  # lead D made n exchanges ago sits at n
        preview = {D: p.copy()}
    preview = {lead: np.convolve(s, den) for lead, s in preview.items()}  # over the common denominator
    return LookAheadFilter(desired, preview, den.copy(), err, float(np.linalg.norm(g)), form)
