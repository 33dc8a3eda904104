"""preview-inverse's dead time on a plant whose pulse response straddles an exchange boundary (issue 9, found by
the robustness study: rigs with 8.5-9 ms transport delay and ~6 ms lag have a first tap of 3-9 % of the peak, which
the 10 % rule reads as one exchange of dead time; the fit at nk = 1 cannot represent that tap).

The plant: a first-order lag (6 ms) behind a 9.6 ms transport delay, held over each 10 ms exchange and sampled at
its end (the pulse response in closed form: h_k = s((k + 1) dt) - s(k dt), s the delayed lag's step response),
through a lightly damped resonance / antiresonance pair like the tower's. No MuJoCo: a fraction of a second.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from rthm_mj.compensation.loading_fit import mls
from rthm_mj.compensation.loading_model import dead_time, fit_stable

DT = 0.01


def _pulse(delay_s: float, lag_s: float, n: int = 600) -> np.ndarray:
    t = np.arange(n + 1) * DT
    s = np.where(t > delay_s, 1.0 - np.exp(-(t - delay_s) / lag_s), 0.0)
    h = s[1:] - s[:-1]
    p, z = 0.995 * np.exp(0.2j), 0.99 * np.exp(0.25j)
    a, b = np.real(np.poly([p, p.conj()])), np.real(np.poly([z, z.conj()]))
    return lfilter(b * np.sum(a) / np.sum(b), a, h)


def test_a_first_tap_below_the_rule_is_kept_by_the_better_fitting_dead_time():
    h = _pulse(0.0096, 0.006)
    # h_0 / h_1 = (1 - e^{-0.4/6}) / (e^{-0.4/6} - e^{-10.4/6}) = 0.085 before the resonance pair: real, but below 10 %
    assert 0.05 < h[0] / np.max(np.abs(h)) < 0.1
    u = 0.2 * mls(12)  # the identification's +-0.2 N PRBS of 4095 samples
    y = np.convolve(u, h)[: u.size] + 0.002 * np.random.default_rng(3).standard_normal(u.size)  # 2 mN noise
    assert dead_time(u, y) == 1  # the borderline read, reproduced
    # orders of the true system (a lag pole and the resonance pair; the lag's numerator and the antiresonance)
    model, info = fit_stable(u, y, nb=4, na=3)
    assert info.nk_read == 1 and info.nk == model.nk == 0
    late, late_info = fit_stable(u, y, nb=4, na=3, nk=1)
    # the chosen model reproduces the record better than the alternative (measured 3.4 % against 7.1 %: the nk = 1
    # fit has no tap for h_0) ...
    assert info.output_error < 0.6 * late_info.output_error
    # ... and is the closer to the plant (measured 0.9 % against 6.2 % of |h|; 3 % is several times the noise's share)
    err = np.linalg.norm(model.pulse_response(h.size) - h) / np.linalg.norm(h)
    err_late = np.linalg.norm(late.pulse_response(h.size) - h) / np.linalg.norm(h)
    assert err < 0.03 < err_late


def test_a_dead_time_given_is_fitted_as_given():
    h = _pulse(0.0096, 0.006)
    u = 0.2 * mls(12)
    y = np.convolve(u, h)[: u.size]
    model, info = fit_stable(u, y, nb=4, na=3, nk=1)
    assert info.nk == model.nk == 1 and info.nk_read is None
