"""The signal processing of the run path (a linear filter, cross-correlation, Welch spectra) without importing
``scipy.signal``, whose import costs ~0.5 s of every process (it pulls ``scipy.stats`` in; scipy 1.17 also parses
every function's docstring then): ``rthm run``, each ``rthm table`` and ``rthm sweep`` worker.

Each function computes what its ``scipy.signal`` namesake computes, in the same floating-point operations, so
the results are bit for bit those of scipy 1.17 (tests/test_dsp.py compares them on the shapes the package uses):

- ``lfilter(b, a, x)``: direct form II transposed, normalised by ``a[0]``; a FIR filter (``a`` of length one) as
  ``np.convolve``, as scipy does. The recursion is a compiled kernel (``compensation.compiled``); without numba it
  is scipy's own ``lfilter`` (the reference the kernel is tested against), imported then.
- ``correlate_full(a, b)``: ``scipy.signal.correlate(a, b, "full", method="fft")``, the zero-padded real FFTs of
  ``scipy.fft`` at ``next_fast_len``.
- ``welch`` and ``welch_pair`` (``fs``, ``nperseg``; periodic Hann window, half overlap, each segment's mean
  removed, density scaling, one-sided, mean over segments): scipy's ``ShortTimeFFT`` path of ``welch``, ``csd``
  and ``coherence``; ``welch_pair`` gives all three of two records from one transform of each (scipy's three
  calls transform the first record three times and the second twice).
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sp_fft

from rthm_mj.compensation.compiled import available, njit


@njit
def _df2t(b, a, x):  # pragma: no cover - compiled; the same loop as scipy's C filter (lfilter.c.src)
    n = b.size
    z = np.zeros(n - 1)
    y = np.empty(x.size)
    for k in range(x.size):
        xn = x[k]
        yn = z[0] + b[0] * xn
        for j in range(n - 2):
            z[j] = z[j + 1] + xn * b[j + 1] - yn * a[j + 1]
        z[n - 2] = xn * b[n - 1] - yn * a[n - 1]
        y[k] = yn
    return y


def lfilter(b, a, x) -> np.ndarray:
    """``scipy.signal.lfilter(b, a, x)`` of 1-D float arrays, from rest (no initial state)."""
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    x = np.asarray(x, dtype=float)
    if b.ndim != 1 or a.ndim != 1 or x.ndim != 1 or b.size == 0 or a.size == 0:
        raise ValueError(f"lfilter needs 1-D b, a and x, got shapes {b.shape}, {a.shape}, {x.shape}")
    if a[0] == 0.0:
        raise ValueError("lfilter: a[0] must not be zero")
    if a.size == 1:  # scipy's FIR path
        bn = b / a[0]
        return np.convolve(bn, x)[: x.size]
    if not available():
        from scipy.signal import lfilter as scipy_lfilter

        return scipy_lfilter(b, a, x)
    n = max(a.size, b.size)
    bn, an = np.zeros(n), np.zeros(n)
    bn[: b.size], an[: a.size] = b, a
    bn /= a[0]
    an /= a[0]
    return _df2t(bn, an, x)


def correlate_full(a, b) -> np.ndarray:
    """``scipy.signal.correlate(a, b, mode="full", method="fft")`` of two real 1-D arrays (index len(b) - 1 is
    zero lag)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)[::-1]
    shape = a.size + b.size - 1
    fshape = [sp_fft.next_fast_len(shape, True)]
    sp1 = sp_fft.rfftn(a, fshape, axes=[0])
    sp2 = sp_fft.rfftn(b, fshape, axes=[0])
    return sp_fft.irfftn(sp1 * sp2, fshape, axes=[0])[:shape].copy()


def hann_periodic(n: int) -> np.ndarray:
    """The periodic (DFT-even) Hann window of ``n`` samples, as ``scipy.signal.get_window("hann", n)``."""
    if n <= 1:
        return np.ones(n)
    fac = np.linspace(-np.pi, np.pi, n + 1, dtype=np.float64)
    return (0.5 + 0.5 * np.cos(fac))[:-1]  # scipy's sum of cosine terms: 0 + 0.5 cos(0) is exactly 0.5


def _segments(x: np.ndarray, nperseg: int, hop: int, n_seg: int) -> np.ndarray:
    """The ``n_seg`` segments of ``x`` (rows), each with its mean removed."""
    idx = np.arange(n_seg)[:, None] * hop + np.arange(nperseg)
    s = x[idx]
    return s - np.mean(s, axis=-1, keepdims=True)


def _spectra(x: np.ndarray, y: np.ndarray | None, fs: float, nperseg: int):
    """(f, X, Y or None, nperseg): the windowed, density-scaled one-sided spectra of each segment
    (``ShortTimeFFT``'s)."""
    n = x.size  # y, where given, is of the same length (welch_pair)
    nperseg = int(nperseg)
    if nperseg < 1:
        raise ValueError(f"nperseg must be a positive integer, got {nperseg}")
    if n < nperseg:
        nperseg = n  # as scipy (which warns)
    win = hann_periodic(nperseg)
    T = 1.0 / fs
    fac = 1 / np.sqrt(sum(win**2) / T)  # the built-in sum, in order, as ShortTimeFFT's
    win = win * fac
    noverlap = nperseg // 2
    hop = nperseg - noverlap
    n_seg = (n - noverlap) // hop
    X = sp_fft.rfft(_segments(x, nperseg, hop, n_seg) * win, n=nperseg, axis=-1)
    Y = None if y is None else sp_fft.rfft(_segments(y, nperseg, hop, n_seg) * win, n=nperseg, axis=-1)
    f = sp_fft.rfftfreq(nperseg, T)
    return f, X, Y, nperseg


def _one_sided_mean(P: np.ndarray, nperseg: int) -> np.ndarray:
    """The one-sided doubling and the mean over the segments, with the segments along the last, contiguous axis
    as scipy holds them (numpy's pairwise sum then adds them in the same order)."""
    P = np.ascontiguousarray(P.T)
    P[1 : -1 if nperseg % 2 == 0 else None, :] *= 2
    return P.mean(axis=-1) if P.shape[-1] > 1 else P.reshape(P.shape[:-1])


def _power(X: np.ndarray, nperseg: int) -> np.ndarray:
    return _one_sided_mean(X.real**2 + X.imag**2, nperseg).astype(complex).real


def welch(x, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """(f, Pxx): ``scipy.signal.welch(x, fs=fs, nperseg=nperseg)`` (periodic Hann, half overlap, constant
    detrend, density, one-sided, mean)."""
    f, X, _, m = _spectra(np.asarray(x, dtype=float), None, fs, nperseg)
    return f, _power(X, m)


def welch_pair(x, y, fs: float, nperseg: int) -> tuple[np.ndarray, ...]:
    """(f, Pxx, Pxy, Cxy) of two records of one length: ``scipy.signal``'s ``welch(x)``, ``csd(x, y)`` (conj(X) Y)
    and ``coherence(x, y)`` = |Pxy|^2 / Pxx / Pyy with the settings of ``welch``, from one transform of each."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"welch_pair needs two 1-D records of one length, got shapes {x.shape} and {y.shape}")
    f, X, Y, m = _spectra(x, y, fs, nperseg)
    pxx, pyy = _power(X, m), _power(Y, m)
    pxy = _one_sided_mean(Y * X.conj(), m).astype(complex)
    return f, pxx, pxy, np.abs(pxy) ** 2 / pxx / pyy
