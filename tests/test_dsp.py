"""``rthm_mj.compensation.dsp`` against ``scipy.signal``: bit for bit on the shapes the package filters,
correlates and averages (the run path no longer imports scipy.signal, ~0.5 s of every process), and the run path
indeed without it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy
from scipy import signal

from rthm_mj.compensation import dsp

RNG = np.random.default_rng(2026)
#: scipy 1.17's welch/csd/coherence run through ShortTimeFFT, whose operations dsp performs (bit for bit there)
SCIPY_SHORT_TIME_FFT = tuple(int(v) for v in scipy.__version__.split(".")[:2]) >= (1, 17)


def _stable_a(na: int) -> np.ndarray:
    roots = 0.9 * RNG.uniform(0.2, 1.0, na - 1) * np.exp(1j * RNG.uniform(0, np.pi, na - 1))
    a = np.real(np.poly(np.concatenate([roots[: (na - 1) // 2], np.conj(roots[: (na - 1) // 2])])))
    return a if a.size == na else np.convolve(a, [1.0, -0.5])[:na]


# (len b, len a): the loading models (3-11 / 3-7), the Steiglitz-McBride prefilters ([1] / 3-7), the preview
# inverse's 514-tap FIR, the adaptive law's 8 / 3, b shorter and longer than a
@pytest.mark.parametrize(
    "nb, na", [(3, 3), (5, 5), (7, 7), (8, 3), (9, 7), (11, 7), (514, 7), (1, 7), (2, 5), (514, 1), (3, 1)]
)
@pytest.mark.parametrize("a0", [1.0, 1.7])
def test_lfilter_is_scipys_bit_for_bit(nb, na, a0):
    b = RNG.standard_normal(nb)
    a = a0 * (_stable_a(na) if na > 1 else np.array([1.0]))
    x = RNG.standard_normal(4095)
    np.testing.assert_array_equal(dsp.lfilter(b, a, x), signal.lfilter(b, a, x))


def test_lfilter_without_numba_is_scipys(monkeypatch):
    monkeypatch.setattr(dsp, "available", lambda: False)
    b, a, x = RNG.standard_normal(4), _stable_a(4), RNG.standard_normal(500)
    np.testing.assert_array_equal(dsp.lfilter(b, a, x), signal.lfilter(b, a, x))


def test_lfilter_propagates_non_finite_as_scipy():
    x = RNG.standard_normal(50)
    x[10] = np.nan
    np.testing.assert_array_equal(dsp.lfilter([1.0], [1.0, -0.5], x), signal.lfilter([1.0], [1.0, -0.5], x))


@pytest.mark.parametrize("b, a, x, match", [([], [1.0], [1.0], "1-D"), ([1.0], [0.0, 1.0], [1.0], "a\\[0\\]")])
def test_lfilter_refuses_bad_coefficients(b, a, x, match):
    with pytest.raises(ValueError, match=match):
        dsp.lfilter(b, a, x)


@pytest.mark.parametrize("n1, n2", [(474, 474), (4006, 4006), (3701, 3701), (100, 37), (1, 1)])
def test_correlate_is_scipys_bit_for_bit(n1, n2):
    a, b = RNG.standard_normal(n1), RNG.standard_normal(n2)
    np.testing.assert_array_equal(dsp.correlate_full(a, b), signal.correlate(a, b, mode="full", method="fft"))


@pytest.mark.parametrize("n", [1, 2, 8, 255, 256, 1024])
def test_hann_is_scipys_periodic_window(n):
    np.testing.assert_array_equal(dsp.hann_periodic(n), signal.get_window("hann", n))


# (record, nperseg, fs): the tracking transfer function (10.24 s at 100 Hz), the identification's H1, the PSD of
# the figures; odd nperseg; a segment longer than the record (shortened to it, as scipy does)
@pytest.mark.parametrize(
    "n, nper, fs", [(474, 118, 100.0), (3707, 1024, 100.0), (4095, 512, 100.0), (3000, 255, 10.54), (300, 512, 100.0)]
)
@pytest.mark.filterwarnings("ignore:nperseg")
def test_welch_and_welch_pair_are_scipys_welch_csd_coherence_bit_for_bit(n, nper, fs):
    x = RNG.standard_normal(n)
    y = 0.5 * x + RNG.standard_normal(n)
    f, pxx, pxy, cxy = dsp.welch_pair(x, y, fs, nper)
    for mine, theirs in (
        (dsp.welch(x, fs, nper), signal.welch(x, fs=fs, nperseg=nper, detrend="constant")),
        ((f, pxx), signal.welch(x, fs=fs, nperseg=nper, detrend="constant")),
        ((f, pxy), signal.csd(x, y, fs=fs, nperseg=nper, detrend="constant")),
        ((f, cxy), signal.coherence(x, y, fs=fs, nperseg=nper, detrend="constant")),
    ):
        np.testing.assert_array_equal(mine[0], theirs[0])
        if SCIPY_SHORT_TIME_FFT:
            np.testing.assert_array_equal(mine[1], theirs[1])
        else:  # scipy < 1.17 averaged in another order (its _spectral_helper): the same to round-off
            np.testing.assert_allclose(mine[1], theirs[1], rtol=1e-12, atol=0.0)


def test_welch_of_a_sine_has_its_variance():
    """Closed form: the one-sided density integrates to the variance (A^2 / 2 for a sine)."""
    fs, amp = 100.0, 0.3
    t = np.arange(8192) / fs
    f, p = dsp.welch(amp * np.sin(2 * np.pi * 3.125 * t), fs, 1024)
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(amp**2 / 2, rel=1e-3)  # the window's leakage stays in band


def test_the_run_path_does_not_import_scipy_signal():
    code = (
        "import sys\n"
        "from rthm_mj.loadcases import load_case\n"
        "from rthm_mj.oracle import attach_diagnostics\n"
        "from rthm_mj.virtual_test import run_test\n"
        "import rthm_mj.table, rthm_mj.cli\n"
        "cfg = load_case(2, duration_full_s=30.0)\n"
        "for comp in ('preview-inverse', 'adaptive', 'none'):\n"
        "    r = run_test(cfg.replace(compensator=comp))\n"
        "attach_diagnostics(r, cfg, oracle=True)\n"
        "print(sorted(m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip() == "[]"
