"""Performance indicators of a hybrid test against its reference simulation (paper Section 5, eq. 19).

Definitions used here (the paper's wording is loose; these are what we compute, everywhere):

* synchronisation error   e(t) = (x_test(t) - x_ref(t)) / max|x_ref| * 100   [%]
* J1 = max_t e(t)   (largest over-shoot of the test above the reference)                          [%]
* J2 = min_t e(t)   (largest under-shoot; negative when the test ever falls below the reference)  [%]
* J3 = NRMSE = sqrt( sum (x_ref - x_test)^2 / sum x_ref^2 ) * 100, eq. (19) with f = reference     [%]
* delay: the whole-sample shift that maximises the cross-correlation of the two (mean-removed) signals,
  refined to sub-sample resolution by a least-squares fit of the shift; positive when the test lags.
* PSD: Welch's method (Hann window, 50 % overlap).

Both signals must be sampled on the same time base (the hybrid loop records them so).
For a sine x_ref = sin(2 pi f t) and a pure delay tau, J3 = 200 sin(pi f tau) % exactly (over whole periods).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import interpolate, optimize

from rthm_mj.compensation.dsp import correlate_full, welch


@dataclass(frozen=True)
class SyncMetrics:
    """J1, J2, J3 (percent) and the cross-correlation delay (seconds, in the signals' time scale)."""

    J1_percent: float
    J2_percent: float
    J3_percent: float
    delay_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def _pair(test, ref) -> tuple[np.ndarray, np.ndarray]:
    test = np.asarray(test, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if test.shape != ref.shape or test.ndim != 1:
        raise ValueError(f"test and reference must be 1-D arrays of equal length, got {test.shape} and {ref.shape}")
    if test.size < 2:
        raise ValueError("need at least 2 samples")
    if not (np.all(np.isfinite(test)) and np.all(np.isfinite(ref))):
        raise ValueError("test and reference must be finite (no NaN/inf)")
    return test, ref


def sync_error_percent(test, ref) -> np.ndarray:
    """(test - ref) / max|ref| in percent, sample by sample."""
    test, ref = _pair(test, ref)
    scale = np.max(np.abs(ref))
    if scale == 0.0:
        raise ValueError("reference is identically zero: the synchronisation error is undefined")
    return (test - ref) / scale * 100.0


def nrmse_percent(test, ref) -> float:
    """J3, eq. (19): sqrt(sum (ref - test)^2 / sum ref^2) in percent."""
    test, ref = _pair(test, ref)
    den = float(np.sum(ref * ref))
    if den == 0.0:
        raise ValueError("reference is identically zero: NRMSE is undefined")
    return float(np.sqrt(np.sum((ref - test) ** 2) / den) * 100.0)


def xcorr_delay(test, ref, dt: float, max_lag_s: float | None = None) -> float:
    """Delay of ``test`` behind ``ref`` (s) from the peak of their cross-correlation.

    ``max_lag_s`` bounds the search (default: a quarter of the record). Sub-sample resolution: the shift
    within one sample of the integer peak that minimises the mean squared difference between the test and the
    cubic-spline-interpolated, shifted reference.
    """
    test, ref = _pair(test, ref)
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    a = test - test.mean()
    b = ref - ref.mean()
    if not (np.any(a) and np.any(b)):
        return 0.0
    n = a.size
    max_lag = n // 4 if max_lag_s is None else max(1, min(n - 2, int(round(max_lag_s / dt))))
    cc = correlate_full(a, b)  # index n-1 is zero lag
    lags = np.arange(-(n - 1), n)
    sel = np.abs(lags) <= max_lag
    cc, lags = cc[sel], lags[sel]
    # The integer peak from the raw (biased) sum: its triangular envelope prefers the shortest lag among the
    # equal peaks of a periodic signal. The sub-sample refinement uses the unbiased estimate (divided by the
    # overlap length), whose peak the envelope does not pull towards zero lag.
    k0 = int(lags[int(np.argmax(cc))])
    # Sub-sample refinement: the shift s in [k0 - 1, k0 + 1] (samples) that minimises the mean squared
    # difference between the test and the reference shifted by s (cubic-spline interpolated), over the samples
    # where both exist. A parabola through the correlation peak is biased here: the peaks of low-frequency
    # signals are so flat that the correlation's triangular envelope moves them by whole samples.
    spline = interpolate.CubicSpline(np.arange(n), b)
    idx = np.arange(n, dtype=float)
    lo, hi = k0 - 1.0, k0 + 1.0
    valid = (idx - hi >= 0) & (idx - lo <= n - 1)

    def mismatch(s: float) -> float:
        r = spline(idx[valid] - s)
        return float(np.mean((a[valid] - r) ** 2))

    res = optimize.minimize_scalar(mismatch, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4})
    shift = float(res.x)
    return shift * dt


def sync_metrics(test, ref, dt: float, max_lag_s: float | None = None) -> SyncMetrics:
    """J1, J2, J3 and delay of ``test`` against ``ref`` (see the module docstring)."""
    e = sync_error_percent(test, ref)
    return SyncMetrics(
        J1_percent=float(e.max()),
        J2_percent=float(e.min()),
        J3_percent=nrmse_percent(test, ref),
        delay_s=xcorr_delay(test, ref, dt, max_lag_s),
    )


def psd(x, dt: float, segment_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD by Welch (Hann, 50 % overlap). Returns (frequency in Hz, PSD in unit^2/Hz).

    ``segment_s`` is the segment length (default: an eighth of the record, at least 256 samples).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 16:
        raise ValueError("psd needs a 1-D signal of at least 16 samples")
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    nper = x.size // 8 if segment_s is None else int(round(segment_s / dt))
    nper = int(min(x.size, max(nper, min(256, x.size))))
    f, p = welch(x, 1.0 / dt, nper)  # Hann, half overlap, each segment's mean removed
    return f, p
