"""A loading-system model that is always usable: dead time from the record, a stable fit with its fallbacks, and
the look-ahead its inverse needs. Pure numerics (numpy/scipy); builds on ``compensation.loading_fit``.

Found on random rigs (the stress benchmark, issue 9): the output-error fit with a fixed one-step dead time
(``nk = 1``) assumes h_0 = 0, but a rig whose transport delay plus lag is well below one exchange answers within
the exchange of the command (h_0 = 0.5-0.9 with 3-6.5 ms transport delay); the fit then has no way to represent
it and its poles leave the unit circle (|z| 1.03-1.64). And a rig with a long loop delay (40 ms transport + 20 ms
lag: 5-6 exchanges of dead time) cannot be inverted with a one-step look-ahead (inverse error ~100 %): the
inverse then drives the actuator away from the desired force and the interlocks stop the test.

1. ``dead_time``: the first sample of the pulse response of a least-squares FIR fitted to the record that reaches
   ``DEAD_TIME_FRACTION`` of the largest (the PRBS is white: the FIR's leading taps are the cross-correlation).
   The rule is borderline where the pulse response straddles an exchange boundary: found by the robustness
   study (LC2, 20 rigs), a rig with 8.5-9 ms transport delay and ~6 ms lag has a first tap of 3-9 % of the peak,
   read as a one-exchange dead time; the fit at nk = 1 then cannot represent that tap, its output error on the
   record is 3.5-16 % against 1.0-1.5 % at nk = 0, and preview-inverse's thrust J3 was 2.7-8.0 % instead of
   ~0.6 % (the model, not the look-ahead: nk = 1 with a look-ahead of 3 did as badly as with 1). So the read dead
   time and its two neighbours are all fitted and a neighbour is kept where its output error on the record is
   clearly smaller (``DEAD_TIME_MARGIN``).
2. ``fit_stable``: the Steiglitz-McBride output-error fit at that dead time; if it is unstable, the stable
   candidates (its unstable poles reflected into the unit circle with the numerator refitted; lower orders of
   the denominator; a long FIR, stable by construction) are compared by their output error on the record and
   the best is kept. What was done is said in the returned ``FitInfo`` (recorded in ``metrics.json``).
3. ``choose_lead``: the shortest look-ahead whose regularised inverse is within ``LEAD_TOLERANCE`` (or twice the
   best reachable error, if larger) of an exact inverse: 1 on the design rig, the dead time (or more, where the
   model has zeros outside the unit circle) elsewhere.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from rthm_mj.compensation.dsp import lfilter
from rthm_mj.compensation.loading_fit import RationalModel, fit_steiglitz_mcbride

#: taps of the FIR that reads the dead time (it must reach past the longest dead time: 64 exchanges = 0.64 s at
#: 100 Hz, beyond the 0.2 s + 0.2 s transport delay and lag a configuration may have)
DEAD_TIME_TAPS = 64
#: a tap of the pulse response counts as "answered" from this fraction of the largest tap on (the FIR's taps carry
#: ~1e-4 N/N of noise at 2 mN on a +-0.2 N PRBS of 4095 samples; the leading tap of a fractional delay is >= 0.1
#: of the peak on every rig of the stress benchmark that answers within its first sample)
DEAD_TIME_FRACTION = 0.1
#: a neighbour of the dead time read off the record (one exchange less or more) replaces it where its fit's output
#: error is below this fraction of the read one's. Both fits have the same number of parameters, so the one that
#: reproduces the record better is the better model; the margin keeps the read one where the two are equivalent
#: (a leading tap that is truly zero: the design rig's two fits differ by < 2 %), while a real leading tap below
#: the 10 % rule (3-9 % of the peak on the robustness study's rigs at 8.5-9 ms) costs the one-exchange-later fit
#: 3-16x its output error
DEAD_TIME_MARGIN = 0.9
#: the FIR fallback's length: the tower mode (|z| = 0.998) rings over ~500 exchanges, a FIR shorter than that
#: misses its decay; 512 parameters on a 4095-sample record leave 1/8 of the samples' noise in the fit
FIR_FALLBACK_TAPS = 512
#: inverse error (relative 2-norm of h * g - delta_D) accepted for a look-ahead: 0.5 %
LEAD_TOLERANCE = 5e-3
#: longest automatic look-ahead (exchanges beyond the dead time searched)
LEAD_SEARCH = 24


@dataclass(frozen=True)
class FitInfo:
    """How the model was obtained: ``method`` "steiglitz-mcbride" (the fit as asked), "reflected" (its unstable
    poles reflected, numerator refitted), "steiglitz-mcbride na=N" (a lower denominator order) or "fir" (the
    FIR fallback); ``unstable_fit_max_pole`` the largest |pole| of the rejected fit (0 if none was rejected);
    ``output_error`` the rms of (measured - model) over the rms of the measured record (both about the offset);
    ``nk_read`` the dead time read off the record (None where nk was given; ``nk`` differs from it where a
    neighbour fitted the record better)."""

    method: str
    nk: int
    nb: int
    na: int
    output_error: float
    unstable_fit_max_pole: float
    nk_read: int | None = None  # the dead time ``dead_time`` read off the record (None: nk was given)

    def as_dict(self) -> dict:
        return asdict(self)


def _fir_ls(u: np.ndarray, y: np.ndarray, taps: int, nk: int = 0) -> np.ndarray:
    """Least-squares FIR y_k = sum_j h_j u_{k-nk-j} (j < taps) from a record starting at rest (normal equations
    of the Toeplitz regressor, built by correlation: O(N taps))."""
    from scipy.linalg import solve_toeplitz  # scipy imported where used: ``rthm --help`` stays fast

    n = u.size
    taps = min(taps, n // 4)
    # autocorrelation r_uu[j] and cross-correlation r_yu[j] over the record (zero before the start)
    full = np.fft.rfft(u, 2 * n)
    r_uu = np.fft.irfft(np.abs(full) ** 2, 2 * n)[:taps]
    r_yu = np.fft.irfft(np.fft.rfft(y, 2 * n) * np.conj(full), 2 * n)[nk : nk + taps]
    # windowed Toeplitz approximation of X^T X (the exact one differs by end effects of < taps / N)
    return solve_toeplitz(r_uu * (1.0 + 1e-9 * (np.arange(taps) == 0)), r_yu)


def dead_time(u, y) -> int:
    """Dead time (whole samples) of the record's pulse response (see the module docstring)."""
    h = _fir_ls(np.asarray(u, float), np.asarray(y, float), DEAD_TIME_TAPS)
    peak = float(np.max(np.abs(h)))
    if not peak > 0.0:
        return 0
    return int(np.argmax(np.abs(h) >= DEAD_TIME_FRACTION * peak))


def output_error(model: RationalModel, u: np.ndarray, y: np.ndarray) -> float:
    """rms(y - model u) / rms(y) on a record from rest (inf for an unstable model)."""
    if not model.stable:
        return float("inf")
    yh = lfilter(np.concatenate([np.zeros(model.nk), model.b]), model.a, u)
    return float(np.sqrt(np.mean((y - yh) ** 2) / max(np.mean(y * y), 1e-300)))


def _refit_numerator(a: np.ndarray, u: np.ndarray, y: np.ndarray, nb: int, nk: int) -> RationalModel:
    """B for a fixed (stable) A: y = z^-nk B / A u is linear in B (least squares on u filtered by 1 / A)."""
    uf = lfilter([1.0], a, u)
    n = u.size
    X = np.column_stack([np.concatenate([np.zeros(nk + j), uf[: n - nk - j]]) for j in range(nb + 1)])
    b, *_ = np.linalg.lstsq(X, y, rcond=None)
    return RationalModel(b=np.asarray(b, float), a=np.asarray(a, float), nk=nk)


def _reflect(a: np.ndarray) -> np.ndarray:
    r = np.roots(a)
    r = np.where(np.abs(r) >= 1.0, 0.999 / np.conj(r), r)  # strictly inside (a pole at |z| = 1 would not decay)
    return np.real(np.poly(r))


def fit_stable(u, y, *, nb: int, na: int, nk: int | None = None) -> tuple[RationalModel, FitInfo]:
    """A stable z^-nk B / A fitted to the record, with what was done (``FitInfo``). ``nk=None``: the dead time
    ``dead_time`` reads and its two neighbours are each fitted, and a neighbour replaces the read one only where
    its output error on the record is below ``DEAD_TIME_MARGIN`` times the read one's (see the module docstring)."""
    u = np.asarray(u, float)
    y = np.asarray(y, float)
    if nk is not None:
        return _fit_stable_at(u, y, nb, na, int(nk))
    read = dead_time(u, y)
    chosen = _fit_stable_at(u, y, nb, na, read)
    for k in (read - 1, read + 1):
        if 0 <= k < DEAD_TIME_TAPS:
            other = _fit_stable_at(u, y, nb, na, k)
            if other[1].output_error < DEAD_TIME_MARGIN * chosen[1].output_error:
                chosen = other
    model, info = chosen
    return model, replace(info, nk_read=read)


def _fit_stable_at(u: np.ndarray, y: np.ndarray, nb: int, na: int, k: int) -> tuple[RationalModel, FitInfo]:
    """``fit_stable`` at a given dead time ``k``."""
    model = fit_steiglitz_mcbride(u, y, nb=nb, na=na, nk=k)
    if model.stable:
        return model, FitInfo("steiglitz-mcbride", k, nb, na, output_error(model, u, y), 0.0)
    worst = float(np.max(np.abs(model.poles())))
    candidates = [("reflected", _refit_numerator(_reflect(model.a), u, y, nb, k))]
    for lower in range(na - 2, 0, -2):
        candidates.append((f"steiglitz-mcbride na={lower}", fit_steiglitz_mcbride(u, y, nb=nb, na=lower, nk=k)))
    h = _fir_ls(u, y, FIR_FALLBACK_TAPS, nk=k)
    candidates.append(("fir", RationalModel(b=h, a=np.array([1.0]), nk=k)))
    scored = [(output_error(m, u, y), name, m) for name, m in candidates]
    err, name, best = min((s for s in scored if np.isfinite(s[0])), key=lambda s: s[0])
    return best, FitInfo(name, k, best.b.size - 1, best.a.size - 1, err, worst)


def choose_lead(design, *, first: int, last: int) -> tuple[int, np.ndarray, float]:
    """The shortest look-ahead D in [first, last] whose inverse ``design(D) -> (g, error)`` is within
    ``LEAD_TOLERANCE`` of exact, or within twice the best error found where none is (see the module docstring).
    Returns (D, g, error)."""
    found = []
    for D in range(first, last + 1):
        g, err = design(D)
        found.append((D, g, err))
        if err <= LEAD_TOLERANCE:
            return D, g, err
    best = min(f[2] for f in found)
    return next(f for f in found if f[2] <= 2.0 * best)
