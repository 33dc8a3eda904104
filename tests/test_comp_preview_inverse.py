"""preview-inverse on a simulated loading system with known poles and zeros: with the true future it tracks to
the noise floor; its parameters are validated; the factory and the config know it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from rthm_mj.compensation import make_compensator
from rthm_mj.compensation.loading_fit import RationalModel, mls
from rthm_mj.compensation.preview_inverse import PreviewInverseCompensator

DT = 0.01
F0 = 0.9  # preload (N)


def _plant() -> RationalModel:
    p1 = 0.998 * np.exp(2j * np.pi * 3.07 * DT)
    z1 = 0.997 * np.exp(2j * np.pi * 3.15 * DT)
    a = np.real(np.poly([0.6, p1, np.conj(p1)]))
    b = np.real(np.poly([z1, np.conj(z1), -0.5]))
    b *= np.sum(a) / np.sum(b)
    return RationalModel(b=b, a=a, nk=1)


class _Rig:
    """The plant, sample by sample (command c_k -> measured m_k, identification pairing), with load-cell noise."""

    def __init__(self, plant: RationalModel, noise: float, seed: int):
        self.b = np.concatenate([np.zeros(plant.nk), plant.b])
        self.a = plant.a
        self.zi = np.zeros(max(self.a.size, self.b.size) - 1)
        self.rng = np.random.default_rng(seed)
        self.noise = noise

    def step(self, c: float) -> float:
        y, self.zi = lfilter(self.b, self.a, [c - F0], zi=self.zi)
        return F0 + float(y[0]) + self.noise * self.rng.standard_normal()


def _broadband(plant, noise=0.002, seed=1):
    u = F0 + 0.2 * mls(12)
    rig = _Rig(plant, noise, seed)
    return u, np.array([rig.step(c) for c in u]), F0


def _desired(n: int) -> np.ndarray:
    t = np.arange(n) * DT
    rng = np.random.default_rng(2)
    rough = lfilter([0.3], [1.0, -0.7], rng.standard_normal(n)) * 0.01  # rough at the exchange rate
    return F0 + 0.1 * np.sin(2 * np.pi * 1.9 * t) + 0.04 * np.sin(2 * np.pi * 5.7 * t + 1.0) + rough


def _run(comp, f, noise, preview=True, seed=3):
    rig = _Rig(_plant(), noise, seed)
    comp.reset()
    D = comp.lead_steps
    m_prev = F0
    m = np.empty(f.size)
    for i in range(f.size - D - 1):  # call i: desired f[i+1], measured m[i] -> command c[i+1]
        if preview:
            c = comp.command_ahead(f[i + 1], m_prev, [f[i + 1 + D]])
        else:
            c = comp.command(f[i + 1], m_prev)
        m_prev = rig.step(c)
        m[i + 1] = m_prev
    return m[1 : f.size - D], f[1 : f.size - D]


def test_with_the_true_future_it_tracks_to_the_noise_floor():
    comp = PreviewInverseCompensator(DT, 0.012, broadband=_broadband(_plant()))
    f = _desired(4000)
    m, f = _run(comp, f, noise=0.0)
    e = (m - f)[600:]
    # noise-free rig, a model fitted under 2 mN noise (its pulse response 0.2 % off): the tracking error is the
    # model's error, measured 0.48 % of the desired force's variation at the default one-step look-ahead; 0.6 %
    # (the oracle bound on the MuJoCo rig, with the exact inverse, is 0.01 %)
    assert np.sqrt(np.mean(e**2)) < 6e-3 * np.std(f)
    m_noisy, _ = _run(comp, _desired(4000), noise=0.002)
    e = (m_noisy - f)[600:]
    assert np.sqrt(np.mean(e**2)) < 0.0022  # the 2 mN load-cell noise and little more


def test_without_a_preview_it_holds_the_newest_target_and_does_worse():
    comp = PreviewInverseCompensator(DT, 0.012, broadband=_broadband(_plant()))
    f = _desired(3000)
    m_pv, ff = _run(comp, f, noise=0.0)
    m_no, _ = _run(comp, f, noise=0.0, preview=False)
    err = [np.sqrt(np.mean((x - ff)[600:] ** 2)) for x in (m_pv, m_no)]
    assert err[0] < 0.2 * err[1]


def test_its_model_and_inverse_describe_the_plant():
    comp = PreviewInverseCompensator(DT, 0.012, broadband=_broadband(_plant()))
    assert comp.inverse_error < 5e-3
    assert comp.preview_leads == (1,)
    assert comp.preview_mode_hz == pytest.approx(3.07, abs=0.01)
    w = np.linspace(0.01, 3.0, 50)
    assert np.allclose(comp.loading_response(w), _plant().response(w), atol=0.02)
    refresh = PreviewInverseCompensator(DT, 0.012, broadband=_broadband(_plant()), refresh=True, lead_steps=3)
    assert refresh.preview_leads == (1, 2, 3)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"lead_steps": 0}, "lead_steps"),
        ({"lead_steps": 101}, "lead_steps"),
        ({"taps": 8}, "taps"),
        ({"regularisation": -1.0}, "regularisation"),
        ({"na": -1}, "na"),
        ({"refresh": 1}, "refresh"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_bad_parameters_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        make_compensator("preview-inverse", dt=DT, tau=0.012, broadband=_broadband(_plant()), **kw)


def test_it_needs_a_broadband_record():
    with pytest.raises(ValueError, match="broadband"):
        make_compensator("preview-inverse", dt=DT, tau=0.012)
    with pytest.raises(ValueError, match="broadband"):
        make_compensator("preview-inverse", dt=DT, tau=0.012, broadband=(np.ones(10), np.ones(10), F0))


def test_config_accepts_it_and_validates_the_new_fields():
    from rthm_mj.config import TestConfig
    from rthm_mj.errors import ConfigError

    assert TestConfig(compensator="preview-inverse").compensator == "preview-inverse"
    for bad in ({"rate_sensors": "magic"}, {"prbs_order": 3}, {"prbs_amplitude_N": 0.0}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            TestConfig(**bad)
