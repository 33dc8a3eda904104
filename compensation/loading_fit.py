"""A loading-system model fitted to an identification record, and its inverse. Pure numerics (numpy/scipy).

The rig, seen from the compensator, is one linear SISO system: motor command c -> load-cell force m (the tower
is driven only by the actuator, so the tower mode, the rod and the link are all inside it; the mode with the
rod attached and the one without give the resonance / antiresonance pair of the command-to-load-cell response).

1. Excitation: a maximum-length binary sequence (``mls``, a PRBS from a linear-feedback shift register), held
   over each exchange and repeated; its spectrum is flat up to the exchange Nyquist frequency.
2. ``periodic_frf``: the frequency response on the sequence's own lines, the first period(s) dropped (the
   start-up transient), the others averaged (the load-cell noise falls as 1 / sqrt(periods)); no leakage.
3. ``fit_rational``: H(z) = z^-nk B(z^-1) / A(z^-1) by frequency-domain least squares, iterated as
   Sanathanan & Koerner (1963) so that the error it minimises is the output error (H_meas - B/A), not the
   equation error A H_meas - B (which under-weights the resonances).
4. ``inverse_fir``: the regularised inverse with a look-ahead of ``lead`` samples, g = argmin ||h * g - delta_lead||
   designed in the frequency domain on a fine grid: G = conj(H) e^{-j w lead} / (|H|^2 + lambda). Zeros of
   the model outside the unit circle need no special care: their inverse is the anti-causal part of g, kept
   within the look-ahead (the preview supplies the future targets) and otherwise truncated, like ZPETC
   (Tomizuka 1987) without factorising B.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rthm_mj.compensation.dsp import lfilter

# feedback taps (exponents of the primitive polynomial; Xilinx XAPP052's table) of maximum-length LFSRs
_MLS_TAPS = {7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1), 13: (13, 4, 3, 1)}


def mls(order: int, seed: int = 1) -> np.ndarray:
    """One period (2^order - 1 samples) of a maximum-length sequence of +-1 (``order`` 7..13), from a Galois
    linear-feedback shift register. ``seed`` picks the register's start state (any nonzero state gives a cyclic
    shift of the same sequence)."""
    if order not in _MLS_TAPS:
        raise ValueError(f"mls order must be one of {sorted(_MLS_TAPS)}, got {order!r}")
    n = 2**order - 1
    mask = 0
    for t in _MLS_TAPS[order]:
        mask |= 1 << (t - 1)
    state = (int(seed) % n) + 1  # nonzero
    out = np.empty(n)
    for i in range(n):
        bit = state & 1
        out[i] = 1.0 if bit else -1.0
        state >>= 1
        if bit:
            state ^= mask
    return out


def periodic_frf(u, y, period: int, skip: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Frequency response y/u on the lines k = 1 .. period/2 of a periodic excitation (``period`` samples, whole
    periods in the record), the first ``skip`` periods dropped and the rest averaged. Returns (w, H): w in rad per
    sample (0 < w <= pi)."""
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError("u and y must be 1-D arrays of equal length")
    n_per = u.size // period
    if n_per - skip < 1:
        raise ValueError(f"record of {u.size} samples holds {n_per} periods of {period}, need more than {skip}")
    sl = slice(skip * period, n_per * period)
    U = np.fft.rfft(u[sl].reshape(-1, period).mean(axis=0))
    Y = np.fft.rfft(y[sl].reshape(-1, period).mean(axis=0))
    k = np.arange(1, U.size)
    return 2.0 * np.pi * k / period, Y[k] / U[k]


@dataclass(frozen=True)
class RationalModel:
    """H(z) = z^-nk (b0 + b1 z^-1 + ...) / (1 + a1 z^-1 + ...), sampled at the exchange period."""

    b: np.ndarray
    a: np.ndarray  # a[0] == 1
    nk: int

    def response(self, w) -> np.ndarray:
        """Frequency response at w (rad per sample)."""
        z1 = np.exp(-1j * np.asarray(w, dtype=float))
        return z1**self.nk * np.polyval(self.b[::-1], z1) / np.polyval(self.a[::-1], z1)

    def pulse_response(self, n: int) -> np.ndarray:
        x = np.zeros(n)
        x[0] = 1.0
        return lfilter(np.concatenate([np.zeros(self.nk), self.b]), self.a, x)

    def poles(self) -> np.ndarray:
        return np.roots(self.a)

    def zeros(self) -> np.ndarray:
        return np.roots(self.b) if self.b.size > 1 else np.array([])

    @property
    def stable(self) -> bool:
        return bool(np.all(np.abs(self.poles()) < 1.0))


def fit_rational(w, H, *, nb: int, na: int, nk: int, iterations: int = 10, weight=None) -> RationalModel:
    """Fit z^-nk B/A (B of nb + 1, A of na + 1 coefficients) to the frequency response H at w (rad per sample).

    Sanathanan-Koerner iteration: each pass solves the linear least squares of (A H - z^-nk B) / A_prev, which at
    convergence is the output error H - z^-nk B / A, weighted by ``weight`` (default 1)."""
    w = np.asarray(w, dtype=float)
    H = np.asarray(H, dtype=complex)
    if w.shape != H.shape or w.ndim != 1:
        raise ValueError("w and H must be 1-D arrays of equal length")
    if min(nb, na, nk) < 0 or w.size < nb + na + 2:
        raise ValueError(f"orders nb={nb}, na={na}, nk={nk} need >= 0 and fewer parameters than {w.size} lines")
    W = np.ones(w.size) if weight is None else np.asarray(weight, dtype=float)
    z1 = np.exp(-1j * w)
    Zb = z1[:, None] ** (nk + np.arange(nb + 1))[None, :]
    Za = z1[:, None] ** np.arange(1, na + 1)[None, :]
    a = np.concatenate([[1.0], np.zeros(na)])
    for _ in range(iterations):
        den = np.polyval(a[::-1], z1)
        s = W / np.abs(den)
        # unknowns x = [b_0..b_nb, a_1..a_na]: Zb b - H Za a = H (the a_0 = 1 term moved right)
        M = np.hstack([Zb, -H[:, None] * Za]) * s[:, None]
        rhs = H * s
        A_ri = np.vstack([M.real, M.imag])
        r_ri = np.concatenate([rhs.real, rhs.imag])
        x, *_ = np.linalg.lstsq(A_ri, r_ri, rcond=None)
        a_new = np.concatenate([[1.0], x[nb + 1 :]])
        b = x[: nb + 1]
        if np.allclose(a_new, a, rtol=0, atol=1e-12):
            a = a_new
            break
        a = a_new
    return RationalModel(b=np.asarray(b, dtype=float), a=a, nk=int(nk))


def inverse_fir(response, *, lead: int, taps: int, regularisation: float = 1e-4, grid: int = 1 << 15) -> np.ndarray:
    """FIR g (``taps`` samples) with h * g ~ delta_lead for a system whose frequency response is
    ``response(w)`` (w in rad per sample): G = conj(H) e^{-j w lead} / (|H|^2 + lambda |H|_max^2) on ``grid``
    points, transformed back and cut to [0, taps). ``lead`` is the look-ahead the inverse may use (samples)."""
    if not (isinstance(lead, int) and 0 <= lead < taps):
        raise ValueError(f"lead must be an integer in [0, taps), got {lead!r}")
    if not regularisation >= 0.0:
        raise ValueError(f"regularisation must be >= 0, got {regularisation}")
    w = 2.0 * np.pi * np.arange(grid // 2 + 1) / grid
    Hg = response(w)
    lam = regularisation * float(np.max(np.abs(Hg))) ** 2
    G = np.conj(Hg) * np.exp(-1j * w * lead) / (np.abs(Hg) ** 2 + lam)
    g = np.fft.irfft(G, grid)
    return g[:taps].copy()


def inverse_error(h: np.ndarray, g: np.ndarray, lead: int) -> float:
    """Relative 2-norm error of h * g against delta_lead (0 = exact inverse with that look-ahead)."""
    e = np.convolve(h, g)
    e[lead] -= 1.0
    return float(np.linalg.norm(e))


def dominant_mode_hz(model: RationalModel, dt: float) -> float | None:
    """Frequency (Hz) of the model's most lightly damped oscillatory pole pair (largest |z| with Im z > 0), or
    None if it has none."""
    p = model.poles()
    p = p[p.imag > 1e-9]
    if p.size == 0:
        return None
    z = p[np.argmax(np.abs(p))]
    return float(np.angle(z) / (2.0 * np.pi * dt))


def delay_of(model: RationalModel) -> float:
    """Low-frequency group delay of the model (samples): -d phase / d w at w -> 0."""
    w = np.array([1e-4, 2e-4])
    ph = np.unwrap(np.angle(model.response(w)))
    return float(-(ph[1] - ph[0]) / (w[1] - w[0]))


__all__ = [
    "RationalModel",
    "delay_of",
    "fit_rational",
    "fit_steiglitz_mcbride",
    "inverse_error",
    "inverse_fir",
    "mls",
    "periodic_frf",
]


def fit_steiglitz_mcbride(u, y, *, nb: int, na: int, nk: int, iterations: int = 12) -> RationalModel:
    """Fit y = z^-nk B/A u in the time domain from a record that starts at rest (zero initial conditions), by the
    Steiglitz-McBride iteration (1965): least squares of the equation error on u and y prefiltered by 1 / A_prev,
    which at convergence minimises the output error (unbiased under white output noise, unlike plain ARX)."""
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError("u and y must be 1-D arrays of equal length")
    if min(nb, na, nk) < 0 or u.size < 4 * (nb + na + nk + 1):
        raise ValueError(f"record of {u.size} samples too short for orders nb={nb}, na={na}, nk={nk}")
    n = u.size
    a = np.concatenate([[1.0], np.zeros(na)])
    b = np.zeros(nb + 1)
    for _ in range(iterations):
        if not np.all(np.abs(np.roots(a)) < 1.0):  # keep the prefilter stable (reflect unstable poles)
            r = np.roots(a)
            r = np.where(np.abs(r) >= 1.0, 1.0 / np.conj(r), r)
            a = np.real(np.poly(r))
        uf = lfilter([1.0], a, u)
        yf = lfilter([1.0], a, y)
        cols = []
        for j in range(nb + 1):
            cols.append(np.concatenate([np.zeros(nk + j), uf[: n - nk - j]]))
        for j in range(1, na + 1):
            cols.append(-np.concatenate([np.zeros(j), yf[: n - j]]))
        X = np.column_stack(cols)
        # normal equations with the columns scaled to unit norm (a 15 x 15 solve; LAPACK's least squares on the
        # 4095 x 15 matrix is no more accurate here and far slower when the BLAS threads contend)
        sc = np.linalg.norm(X, axis=0)
        sc[sc == 0.0] = 1.0
        Xs = X / sc
        x = np.linalg.solve(Xs.T @ Xs, Xs.T @ yf) / sc
        b_new, a_new = x[: nb + 1], np.concatenate([[1.0], x[nb + 1 :]])
        done = np.allclose(a_new, a, rtol=0, atol=1e-10) and np.allclose(b_new, b, rtol=0, atol=1e-10)
        a, b = a_new, b_new
        if done:
            break
    return RationalModel(b=np.asarray(b, dtype=float), a=a, nk=int(nk))
