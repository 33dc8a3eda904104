"""The online timing estimate of preview-inverse (``compensation.timing_adapt``) on a simulated plant whose delay
differs from the identified one: it converges to the true offset; with a correct identification it changes
nothing; the compensator that applies it tracks a faster rig again."""

from __future__ import annotations

import numpy as np
import pytest
from loading_models import FirRig, rig_like_model, shifted_pulse
from scipy.signal import lfilter

from rthm_mj.compensation import timing_adapt as ta
from rthm_mj.compensation.loading_fit import RationalModel, mls
from rthm_mj.compensation.preview_inverse import PreviewInverseCompensator

DT = 0.01
F0 = 0.9  # preload (N)
N_PULSE = 2048  # the plant's pulse response decays below 1e-3 of its start within it (poles |z| <= 0.99)


def _model() -> RationalModel:
    return rig_like_model(DT)


def _shifted_pulse(advance: float) -> np.ndarray:
    return shifted_pulse(_model(), advance, N_PULSE)


def _desired(n: int, seed: int = 2) -> np.ndarray:
    t = np.arange(n) * DT
    rough = lfilter([0.3], [1.0, -0.7], np.random.default_rng(seed).standard_normal(n)) * 0.01
    return F0 + 0.1 * np.sin(2 * np.pi * 1.9 * t) + 0.04 * np.sin(2 * np.pi * 5.7 * t + 1.0) + rough


def _identified(noise: float = 0.002) -> tuple:
    u = F0 + 0.2 * mls(12)
    rig = FirRig(_shifted_pulse(0.0), F0, noise, seed=1)
    return u, np.array([rig.step(c) for c in u]), F0


@pytest.mark.parametrize("advance", [0.3, 0.6])
def test_the_estimate_converges_to_the_true_offset(advance):
    """Open loop: a rough command through a rig faster than the model by ``advance`` exchanges."""
    est = ta.TimingEstimator(_model(), F0)
    rig = FirRig(_shifted_pulse(advance), F0, noise=0.002, seed=3)
    c = _desired(1500)
    seen = []
    for ck in c:
        est.sent(ck)
        est.measured(rig.step(ck))
        seen.append(est.estimate_steps)
    # the rig reads the sampled response between its samples by linear interpolation, which is a pure shift only
    # at low frequency (at 10 Hz its phase is that of the shift to 0.2 degrees); the 2 mN noise over the
    # 250-exchange window scatters the minimum by ~0.013 exchanges peak to peak (measured: -0.298 for 0.3,
    # -0.600 for 0.6). Tolerance 0.05 exchanges (0.5 ms), ~4x that scatter.
    assert est.estimate_steps == pytest.approx(-advance, abs=0.05)
    assert np.ptp(seen[-500:]) < 0.05  # it has settled
    # and the applied correction followed it (rate-limited: it had 1200 exchanges to move 0.6)
    assert est.offset_steps == pytest.approx(est.estimate_steps, abs=1e-9)


def test_with_a_correct_identification_nothing_is_applied():
    est = ta.TimingEstimator(_model(), F0)
    rig = FirRig(_shifted_pulse(0.0), F0, noise=0.002, seed=4)
    offsets, estimates = [], []
    for ck in _desired(3000, seed=5):
        est.sent(ck)
        est.measured(rig.step(ck))
        offsets.append(est.offset_steps)
        estimates.append(est.estimate_steps)
    # the scatter lies well inside the dead band (measured: |estimate| <= 0.019 exchanges against 0.15)
    assert max(np.abs(estimates)) < 0.3 * ta.DEAD_BAND_STEPS
    assert not any(offsets)  # so nothing moved, exactly


def _track(comp: PreviewInverseCompensator, rig: FirRig, f: np.ndarray) -> np.ndarray:
    comp.reset()
    D = comp.lead_steps
    m_prev, err = F0, []
    for i in range(f.size - D - 1):
        c = comp.command_ahead(f[i + 1], m_prev, [f[i + 1 + D]])
        m_prev = rig.step(c)
        err.append(m_prev - f[i + 1])
    return np.asarray(err)


def test_the_compensator_follows_a_rig_that_became_faster():
    """Identified on the model's rig, run on one 0.6 exchanges faster (the true future as the preview)."""
    f = _desired(3000)
    out = {}
    for adapt in (True, False):
        comp = PreviewInverseCompensator(DT, 0.012, broadband=_identified(), adapt_timing=adapt)
        e = _track(comp, FirRig(_shifted_pulse(0.6), F0, noise=0.0, seed=6), f)
        out[adapt] = float(np.sqrt(np.mean(e[1500:] ** 2)))
        if adapt:
            assert comp.describe()["timing_offset_steps"] == pytest.approx(-0.6, abs=0.05)
    # measured: 0.95 mN rms with the correction against 8.1 mN without (the desired force's variation: 76 mN rms)
    assert out[True] < 0.2 * out[False], out
