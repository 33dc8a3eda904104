"""Fit a loading-system model to a lab's identification record: pure numerics (numpy/scipy).

Model (the loading-system models of compensation.loading, continuous time):

    m(t) = G * [ e^{-s tau} L(s) u ](t) + b + noise,   L(s) = 1 / (T s + 1)  or  wn^2 / (s^2 + 2 zeta wn s + wn^2)

u(t) is the command as the rig applied it between samples: held (``hold="zoh"``: c_k from t_k + offset until the
next sample) or linear between samples (``"foh"``). ``command_offset_s`` places the command samples on the
measured clock (0 for a CSV whose rows pair c(t_k) with m(t_k); ``-dt`` for ``rthm identify``'s record, whose
command[k] is held over [t_{k-1}, t_k]).

Fitting: the gain G and offset b enter linearly and are solved by least squares for each (tau, lag) (variable
projection); (tau, lag) by bounded nonlinear least squares (scipy.optimize.least_squares) from several starts
spread along the cross-correlation delay, the best kept. The model response is exact for the hold: the lag
filter is discretised exactly for a piecewise-constant or piecewise-linear input on a grid fine enough to place
the fractional delay by linear interpolation of the (held) input (``oversample`` points per sample).

Quality: NRMSE = sqrt(sum r^2 / sum (m - mean m)^2) * 100 over the fitted samples (r the residual), the
magnitude-squared coherence of command and measurement (Welch), and the measured frequency response (H1 =
S_cm / S_cc) beside the fitted one. The noise level is that of the residual's white part: std(second difference
of the residual) / sqrt(6), which is the std of white noise and suppresses a slow model mismatch (a structure's
resonance in the record) by (2 sin(pi f dt))^2; NRMSE keeps the whole residual. With a displacement
record, the stiffness the force works against is the least-squares slope of F = k x + c x' + F0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from rthm_mj.compensation.dsp import correlate_full, welch_pair

MIN_SAMPLES = 200
MIN_PERIOD_TOL = 0.01  # relative deviation of a sampling interval from the median that counts as a gap/jitter


def check_record(t, command, measured, displacement=None, *, names=("time", "command", "measured", "displacement")):
    """Validate an identification record; returns float arrays (t, c, m, x or None) and the sampling interval.
    Raises ValueError naming the column (and the sample, counted from 1) at fault."""
    arrays = [t, command, measured] + ([displacement] if displacement is not None else [])
    out = []
    for name, a in zip(names, arrays, strict=False):
        try:
            v = np.asarray(a, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"column {name!r} is not numeric") from None
        if v.ndim != 1:
            raise ValueError(f"column {name!r} must be one-dimensional")
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ValueError(f"column {name!r} holds a non-finite value (NaN or inf) at sample {int(bad[0]) + 1}")
        out.append(v)
    n = out[0].size
    for name, v in zip(names, out, strict=False):
        if v.size != n:
            raise ValueError(f"column {name!r} has {v.size} samples, {names[0]!r} has {n}")
    if n < MIN_SAMPLES:
        raise ValueError(f"record too short: {n} samples, need at least {MIN_SAMPLES}")
    dts = np.diff(out[0])
    if np.any(dts <= 0):
        k = int(np.flatnonzero(dts <= 0)[0])
        raise ValueError(f"column {names[0]!r} is not strictly increasing at sample {k + 2} (t = {out[0][k + 1]!r})")
    dt = float(np.median(dts))
    off = np.flatnonzero(np.abs(dts - dt) > MIN_PERIOD_TOL * dt)
    if off.size:
        k = int(off[0])
        raise ValueError(
            f"column {names[0]!r} is not uniformly sampled: interval {dts[k]:.6g} s at sample {k + 2} "
            f"(t = {out[0][k + 1]:.6g} s) against the median {dt:.6g} s (a gap or jitter > 1 %)"
        )
    c = out[1]
    if np.std(c) <= 1e-9 * max(1.0, float(np.max(np.abs(c)))):
        raise ValueError(f"column {names[1]!r} has no excitation (constant command): nothing to identify")
    if np.std(out[2]) == 0.0:
        raise ValueError(f"column {names[2]!r} is constant: the measurement does not respond")
    x = out[3] if len(out) > 3 else None
    return out[0], c, out[2], x, dt


def _lag_filter_coeffs(lag, h: float, hold: str):
    """(b, a) of the lag discretised at step h for a zoh or foh input; lag = ("first", T) or ("second", fn, z)."""
    if lag[0] == "first":
        T = lag[1]
        if T <= 0:
            return np.array([1.0]), np.array([1.0])
        A = np.array([[-1.0 / T]])
        B = np.array([[1.0 / T]])
    else:
        wn = 2.0 * math.pi * lag[1]
        z = lag[2]
        A = np.array([[0.0, 1.0], [-wn * wn, -2.0 * z * wn]])
        B = np.array([[0.0], [wn * wn]])
    C = np.zeros((1, A.shape[0]))
    C[0, 0] = 1.0
    from scipy import signal  # here, not at import: the run path does not need scipy.signal (compensation.dsp)

    num, den = signal.ss2tf(*signal.cont2discrete((A, B, C, np.zeros((1, 1))), h, method=hold)[:4])
    return np.atleast_1d(num[0]), den


def model_response(t, command, tau: float, lag, *, hold: str = "zoh", command_offset_s: float = 0.0, oversample=None):
    """The unit-gain model's response at the measured times ``t`` (uniform) to ``command``. ``oversample``: fine
    grid points per sample (default 8 at or above 2 ms sampling, else 2: the fine grid stays at or below 1 ms)."""
    dt = float(t[1] - t[0])
    if oversample is None:
        oversample = 8 if dt >= 0.002 else 2
    h = dt / oversample
    n = t.size
    # the applied input on the fine grid, starting at the first command instant
    tc = t + command_offset_s
    tf = tc[0] + h * np.arange((n - 1) * oversample + 1)
    if hold == "zoh":
        idx = np.minimum(((tf - tc[0]) / dt + 1e-9).astype(int), n - 1)
        u = command[idx]
    else:
        u = np.interp(tf, tc, command)
    b, a = _lag_filter_coeffs(lag, h, hold)
    from scipy import signal

    zi = signal.lfilter_zi(b, a) * u[0]  # at rest under the first command
    y, _ = signal.lfilter(b, a, u, zi=zi)
    # delay: y evaluated at t - tau (linear interpolation on the fine grid; before the record: at rest)
    return np.interp(t - tau, tf, y, left=y[0])


@dataclass
class ActuatorFit:
    """A fitted loading system (the record's time and force units)."""

    transport_delay_s: float
    lag: tuple  # ("first", T) or ("second", fn_hz, zeta)
    gain: float
    offset: float
    noise_std: float
    fit_nrmse_percent: float
    dt_s: float
    n_samples: int
    hold: str
    xcorr_delay_s: float
    freq_hz: np.ndarray = field(repr=False)
    frf_measured: np.ndarray = field(repr=False)
    frf_fitted: np.ndarray = field(repr=False)
    coherence: np.ndarray = field(repr=False)
    coherence_band_hz: tuple[float, float] = (0.0, 0.0)
    coherence_median: float = math.nan
    stiffness_N_per_m: float | None = None
    damping_Ns_per_m: float | None = None

    @property
    def force_lag_s(self) -> float:
        """First-order time constant; for a second-order lag its low-frequency equivalent 2 zeta / wn."""
        if self.lag[0] == "first":
            return float(self.lag[1])
        return 2.0 * self.lag[2] / (2.0 * math.pi * self.lag[1])

    def lag_description(self) -> str:
        if self.lag[0] == "first":
            return f"first order T = {self.lag[1] * 1e3:.2f} ms"
        return f"second order fn = {self.lag[1]:.2f} Hz, zeta = {self.lag[2]:.3f}"

    def summary(self) -> dict:
        out = {
            "transport_delay_s": self.transport_delay_s,
            "force_lag_s": self.force_lag_s,
            "lag_order": 1 if self.lag[0] == "first" else 2,
            "gain": self.gain,
            "offset": self.offset,
            "noise_std": self.noise_std,
            "fit_nrmse_percent": self.fit_nrmse_percent,
            "coherence_median": self.coherence_median,
            "coherence_band_hz": list(self.coherence_band_hz),
            "xcorr_delay_s": self.xcorr_delay_s,
            "dt_s": self.dt_s,
            "n_samples": self.n_samples,
            "hold": self.hold,
        }
        if self.lag[0] == "second":
            out["lag_natural_frequency_hz"] = self.lag[1]
            out["lag_damping_ratio"] = self.lag[2]
        if self.stiffness_N_per_m is not None:
            out["stiffness_N_per_m"] = self.stiffness_N_per_m
            out["damping_Ns_per_m"] = self.damping_Ns_per_m
        return out


def _xcorr_delay(m, c, dt, max_lag):
    a = m - m.mean()
    b = c - c.mean()
    cc = correlate_full(a, b)
    lags = np.arange(-(a.size - 1), a.size)
    sel = (lags >= 0) & (lags <= max_lag)
    return float(lags[sel][int(np.argmax(cc[sel]))]) * dt


def fit_actuator(
    t,
    command,
    measured,
    displacement=None,
    *,
    order: int = 1,
    hold: str = "zoh",
    command_offset_s: float = 0.0,
    max_delay_s: float = 0.5,
    skip_s: float | None = None,
) -> ActuatorFit:
    """Fit delay + lag (+ gain, offset) to a record; see the module docstring. ``order`` 1 or 2."""
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    if hold not in ("zoh", "foh"):
        raise ValueError(f"hold must be 'zoh' or 'foh', got {hold!r}")
    t, c, m, x, dt = check_record(t, command, measured, displacement)
    n = t.size
    span = t[-1] - t[0]
    max_delay = min(max_delay_s, 0.25 * span)
    d0 = _xcorr_delay(m, c, dt, int(max_delay / dt)) + command_offset_s
    skip = int(round((skip_s if skip_s is not None else min(0.1 * span, 4.0 * max(d0, 5 * dt))) / dt))
    sel = slice(skip, n)
    msel = m[sel]

    def solve_linear(y):
        Phi = np.column_stack([y[sel], np.ones(n - skip)])
        coef, *_ = np.linalg.lstsq(Phi, msel, rcond=None)
        return coef, msel - Phi @ coef

    def lag_of(theta):
        return ("first", theta[1]) if order == 1 else ("second", theta[1], theta[2])

    def resid(theta):
        y = model_response(t, c, theta[0], lag_of(theta), hold=hold, command_offset_s=command_offset_s)
        return solve_linear(y)[1]

    nyq = 0.5 / dt
    if order == 1:
        lo, hi = [0.0, 1e-6], [max_delay, 2.0]
        D = max(d0, 2.0 * dt)  # the integer cross-correlation peak can fall a sample short of delay + lag
        starts = [[f * g * D, (1 - f) * g * D + 1e-4] for f in (0.3, 0.6, 0.9) for g in (1.0, 1.5)]
    else:
        lo, hi = [0.0, 0.05, 0.05], [max_delay, nyq, 5.0]
        starts = []
        for f in (0.3, 0.6, 0.9):
            rest = max((1 - f) * d0, dt)  # 2 zeta / wn ~ the lag's share of the delay, zeta 0.7
            starts.append([f * d0, min(max(1.4 / (2 * math.pi * rest), 0.1), 0.9 * nyq), 0.7])
    best = None
    for s in starts:
        s = np.clip(s, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
        try:
            sol = optimize.least_squares(resid, s, bounds=(lo, hi), x_scale="jac", xtol=1e-10, ftol=1e-12)
        except ValueError:
            continue
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None:
        raise ValueError("the fit failed from every start: check the record's columns")
    theta = best.x
    lag = lag_of(theta)
    y = model_response(t, c, theta[0], lag, hold=hold, command_offset_s=command_offset_s)
    (gain, offset), r = solve_linear(y)
    den = float(np.sum((msel - msel.mean()) ** 2))
    nrmse = float(np.sqrt(np.sum(r * r) / den) * 100.0) if den > 0 else math.inf
    # frequency-domain view: H1 and coherence (Welch), and the fitted model with its hold
    nper = int(min(n - skip, max(256, 2 ** int(math.log2(max((n - skip) // 8, 256))))))
    f, pcc, pcm, coh = welch_pair(c[sel], m[sel], 1 / dt, nper)
    keep = (f > 0) & (pcc > 1e-12 * pcc.max())
    f, h1, coh = f[keep], pcm[keep] / pcc[keep], coh[keep]
    s = 2j * math.pi * f
    lag_tf = (
        1 / (lag[1] * s + 1)
        if order == 1
        else (2 * math.pi * lag[1]) ** 2 / (s * s + 2 * lag[2] * 2 * math.pi * lag[1] * s + (2 * math.pi * lag[1]) ** 2)
    )
    hold_tf = np.exp(-s * dt / 2) * np.sinc(f * dt) if hold == "zoh" else np.sinc(f * dt) ** 2
    fitted = gain * lag_tf * np.exp(-s * (theta[0] - command_offset_s)) * hold_tf
    excited = pcc[keep] > 1e-3 * pcc[keep].max()
    band = (float(f[excited].min()), float(f[excited].max())) if np.any(excited) else (0.0, 0.0)
    fit = ActuatorFit(
        transport_delay_s=float(theta[0]),
        lag=tuple(float(v) if i else v for i, v in enumerate(lag)),
        gain=float(gain),
        offset=float(offset),
        noise_std=float(np.std(np.diff(r, 2)) / math.sqrt(6.0)),
        fit_nrmse_percent=nrmse,
        dt_s=dt,
        n_samples=n,
        hold=hold,
        xcorr_delay_s=d0,
        freq_hz=f,
        frf_measured=h1,
        frf_fitted=fitted,
        coherence=coh,
        coherence_band_hz=band,
        coherence_median=float(np.median(coh[excited])) if np.any(excited) else math.nan,
    )
    if x is not None:
        v = np.gradient(x, dt)
        Phi = np.column_stack([x[sel], v[sel], np.ones(n - skip)])
        if np.linalg.matrix_rank(Phi) < 3:
            raise ValueError("column 'displacement' does not move: no stiffness to fit")
        (k, cdamp, _), *_ = np.linalg.lstsq(Phi, m[sel], rcond=None)
        fit.stiffness_N_per_m = float(k)
        fit.damping_Ns_per_m = float(cdamp)
    return fit
