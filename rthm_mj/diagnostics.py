"""Where a test's force-tracking error comes from: analyses of one run's record (model scale, exchange clock).

* ``tracking_criteria``: the RTHS benchmark's tracking indicators for desired vs measured actuator force
  (Silva et al. 2020, "Benchmark control problem for real-time hybrid simulation"): time delay by
  cross-correlation (ms), normalised RMS tracking error and peak tracking error (percent). The benchmark's
  signals are zero-mean displacements; a force here rides on the mean thrust, so both errors are normalised by the
  desired force's variation about its mean (RMS, and peak of |f - mean f|), not by the mean itself.
* ``force_tracking_tf``: the force-tracking transfer function desired -> measured by Welch's cross spectra
  (H1 = Pfm / Pff), gain and delay (-phase / 2 pi f) against frequency.
* ``error_split``: the tracking error e = m - f split exactly into three series that sum to it,
      noise      = m - y                  (the load-cell noise; y: the noise-free load-cell force)
      inversion  = y - T                  (what the loading system did beyond the compensator's own model of it)
      prediction = T - f                  (the compensator's target missing the desired force)
  with T = the compensator's loading-system model applied to its commands (its intended output). A compensator
  that states no model (``none``, ``poly*``, ``adaptive*``, ``atsc``) is taken to assume a pure delay of the
  identified lag tau with unit gain, which is what the extrapolating ones invert. Shares of the error variance are
  cov(part, e) / var(e): they sum to exactly 1 (a part can be negative where it cancels another).
"""

from __future__ import annotations

import numpy as np

from rthm_mj.compensation.dsp import welch_pair
from rthm_mj.metrics import xcorr_delay


def tracking_criteria(desired, measured, dt: float) -> dict:
    """Delay (ms, positive when measured lags), normalised RMS and peak tracking errors (percent)."""
    f = np.asarray(desired, dtype=float)
    m = np.asarray(measured, dtype=float)
    if f.shape != m.shape or f.ndim != 1 or f.size < 16:
        raise ValueError("desired and measured must be 1-D arrays of equal length >= 16")
    dev = f - f.mean()
    rms_dev = float(np.sqrt(np.mean(dev * dev)))
    peak_dev = float(np.max(np.abs(dev)))
    if rms_dev == 0.0:
        raise ValueError("the desired force is constant: tracking errors are undefined")
    e = m - f
    return {
        "delay_ms": xcorr_delay(m, f, dt, max_lag_s=0.2) * 1e3,
        "nrmse_percent": float(np.sqrt(np.mean(e * e)) / rms_dev * 100.0),
        "peak_error_percent": float(np.max(np.abs(e)) / peak_dev * 100.0),
        "rms_error_N": float(np.sqrt(np.mean(e * e))),
    }


def force_tracking_tf(desired, measured, dt: float, segment_s: float = 10.24) -> tuple[np.ndarray, ...]:
    """(f_hz, gain, delay_ms, coherence) of desired -> measured by Welch (Hann, 50 % overlap)."""
    f = np.asarray(desired, dtype=float)
    m = np.asarray(measured, dtype=float)
    # at least 4 segments: with one, the coherence is 1 by construction
    nper = int(max(16, min(round(segment_s / dt), f.size // 4)))
    fs = 1.0 / dt
    fr, pff, pfm, coh = welch_pair(f, m, fs, nper)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = pfm / pff
        delay = -np.angle(h) / (2.0 * np.pi * fr) * 1e3
    return fr[1:], np.abs(h[1:]), delay[1:], coh[1:]


def apply_response(x, response, pad: int = 4096) -> np.ndarray:
    """x (deviation from its first value) through the frequency response ``response(w)`` (w in rad per sample),
    by FFT on a zero-padded grid (the system starts at rest at x[0])."""
    x = np.asarray(x, dtype=float)
    x0 = x[0]
    n = int(2 ** np.ceil(np.log2(x.size + pad)))
    w = 2.0 * np.pi * np.arange(n // 2 + 1) / n
    y = np.fft.irfft(np.fft.rfft(x - x0, n) * response(w), n)[: x.size]
    return y + x0


def error_split(desired, measured, clean, command, response, k0: int = 0) -> dict:
    """Split m - f into prediction, inversion and noise (see the module docstring), over samples k0.. .

    ``clean``: the noise-free load-cell force; ``response``: the compensator's loading-system model (frequency
    response at w rad per sample) applied to ``command`` (same pairing: m_k = sum_j h_j c_{k-j})."""
    f, m, y, c = (np.asarray(a, dtype=float) for a in (desired, measured, clean, command))
    target = apply_response(c, response)
    parts = {"prediction": target - f, "inversion": y - target, "noise": m - y}
    e = (m - f)[k0:]
    var = float(np.mean((e - e.mean()) ** 2))
    out: dict = {"total_rms_N": float(np.sqrt(np.mean(e * e)))}
    for name, p in parts.items():
        p = p[k0:]
        out[f"{name}_rms_N"] = float(np.sqrt(np.mean(p * p)))
        out[f"{name}_share"] = float(np.mean((p - p.mean()) * (e - e.mean())) / var) if var > 0 else float("nan")
    return out


def pure_delay_response(delay_steps: float):
    """Frequency response of a pure (fractional) delay of ``delay_steps`` samples, unit gain."""
    return lambda w: np.exp(-1j * np.asarray(w) * float(delay_steps))
