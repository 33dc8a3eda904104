"""A second-order low-pass prefilter for the identification data of the adaptive compensator.

A linear model such as (A1) holds for the filtered signals as well as for the raw ones (the filter commutes with
a time-invariant model), so filtering every signal of the regression by the same L(q) changes only how the fit
weighs the frequencies where the model cannot follow the system: the asymptotic misfit is distributed by the
spectrum of the *filtered* equation error (Ljung, *System Identification*, 2nd ed., 1999, Sec. 8.5 and 14.4,
"prefiltering"; Soderstrom & Stoica 1989, Sec. 7.6). Butterworth (scipy.signal.butter), Direct Form II transposed,
one sample at a time; unit DC gain, started in steady state.
"""

from __future__ import annotations

import numpy as np


class LowPass:
    """Second-order Butterworth low-pass with cut-off ``cutoff`` (same time unit as ``dt``; 0 < cutoff < Nyquist)."""

    def __init__(self, dt: float, cutoff: float, order: int = 2):
        nyq = 0.5 / dt
        if not 0.0 < cutoff < nyq:
            raise ValueError(f"prefilter_hz must be in (0, {nyq:g}) (below the exchange Nyquist), got {cutoff}")
        # scipy.signal imported here, not with the package: its import alone is ~0.7 s (``rthm --help``)
        from scipy.signal import butter, lfilter_zi

        b, a = butter(order, cutoff / nyq)
        self.b = np.zeros(3)
        self.a = np.zeros(3)
        self.b[: b.size] = b / a[0]
        self.a[: a.size] = a / a[0]
        if order == 1:
            self.b, self.a = self.b[:2], self.a[:2]
        self._zi = lfilter_zi(self.b, self.a)
        self._s = np.zeros(self.b.size - 1)

    def reset(self, x0: float) -> None:
        """Steady state at the constant input x0 (the output is then x0)."""
        self._s[:] = self._zi * x0

    def step(self, x: float) -> float:
        b, a, s = self.b, self.a, self._s
        y = b[0] * x + s[0]
        if b.size == 2:
            s[0] = b[1] * x - a[1] * y
            return float(y)
        s[0] = b[1] * x - a[1] * y + s[1]
        s[1] = b[2] * x - a[2] * y
        return float(y)

    def filter(self, x) -> np.ndarray:
        """A whole record, from steady state at its first sample (the state is not changed)."""
        from scipy.signal import lfilter

        x = np.asarray(x, dtype=float)
        y, _ = lfilter(self.b, self.a, x, zi=self._zi * x[0])
        return y
