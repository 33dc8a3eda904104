"""The adaptive compensator under load-cell noise (errors in variables, issue 9): the least-squares estimate of
the delay is biased, the instrumental-variable one is not; the recursive IV against its batch solve."""

import numpy as np
import pytest
from scipy.signal import butter, lfilter

from rthm_mj.compensation import AdaptiveCompensator, LoadingSystem, offline_start
from rthm_mj.compensation.instrumental import InstrumentalVariables, instrumental_start

DT = 0.01
TAU, T_LAG = 0.022, 0.010  # transport delay and first-order lag (FOH): the DC delay of the plant is TAU + T_LAG
MEAN, STD = 7e5, 1e5


def band_limited(n, f_hz, seed):
    b, a = butter(2, 2 * f_hz * DT)
    x = lfilter(b, a, np.random.default_rng(seed).standard_normal(n + 1000))[1000:]
    return MEAN + STD * x / x.std()


def delay_run(estimator, noise_std, seed):
    """Open loop as in tests/test_comp_adaptive.py; the mean of the delay estimate over the last 1000 steps.
    p = q = 2, lead 2 is the exact inverse of a delay + first-order lag (docs/compensators.md, Section 4)."""
    ls = LoadingSystem(DT, TAU, lag=("first", T_LAG), noise_std=noise_std, seed=seed)
    c = band_limited(2000, 5.0, 10 + seed)
    m = np.array([ls.step(v) for v in c])
    ls.reset()
    comp = AdaptiveCompensator(DT, TAU, p=2, q=2, lead=2, forgetting=0.999, estimator=estimator, identification=(c, m))
    out = np.empty(4000)
    meas = MEAN
    for k, f in enumerate(band_limited(4000, 2.0, 20 + seed)):
        meas = ls.step(comp.command(f, meas))
        out[k] = comp.estimates["delay_s"]
    assert comp.estimates["n_covariance_resets"] == 0
    return float(np.mean(out[-1000:]))


def test_noise_free_estimators_agree_on_the_closed_form_delay():
    for est in ("ls", "iv"):
        assert delay_run(est, 0.0, 1) == pytest.approx(TAU + T_LAG, abs=1e-7)  # exact model: round-off only


@pytest.mark.parametrize("seed", [1, 2])
def test_least_squares_is_biased_by_load_cell_noise_and_iv_is_not(seed):
    # load-cell noise 5 % of the command's std. Measured over seeds 1-6: LS 29.9-30.2 ms (bias -1.8..-2.1 ms, an
    # attenuation of the measured-force parameters), IV 31.87-32.09 ms (scatter 0.08 ms std at this noise and a
    # memory of 1/(1 - lambda) = 1000 steps): the IV tolerance 0.4 ms is 5 std, the LS bias bound 1.2 ms is 60 %
    # of the smallest bias seen
    noisy = 0.05 * STD
    assert delay_run("ls", noisy, seed) < TAU + T_LAG - 1.2e-3
    assert delay_run("iv", noisy, seed) == pytest.approx(TAU + T_LAG, abs=0.4e-3)


@pytest.mark.parametrize("lam", [1.0, 0.99])
def test_iv_recursion_solves_the_forgetting_weighted_moment_equations(lam):
    rng = np.random.default_rng(5)
    n, N = 3, 200
    Phi = rng.normal(size=(N, n))
    Z = Phi + 0.5 * rng.normal(size=(N, n))  # instruments correlated with the regressors
    y = Phi @ np.array([0.5, -1.0, 2.0]) + 0.3 * rng.normal(size=N)
    A0, b0 = np.diag([2.0, 1.0, 0.5]), rng.normal(size=n)
    iv = InstrumentalVariables(n, lam, theta_ls0=np.zeros(n), P_ls0=np.eye(n), A0=A0, b0=b0)
    for k in range(N):
        iv.update(Phi[k], y[k], Z[k])
    # (sum lam^(N-k) z phi^T + lam^N A0) theta = sum lam^(N-k) z y + lam^N b0; well conditioned here, so the
    # anchoring (ridge 1e-10 of ||A||) moves the solution by ~1e-20 relative: 1e-9 is round-off with margin
    w = lam ** np.arange(N - 1, -1, -1)
    A = (Z * w[:, None]).T @ Phi + lam**N * A0
    b = (Z * w[:, None]).T @ y + lam**N * b0
    np.testing.assert_allclose(iv.theta, np.linalg.solve(A, b), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(iv.A, A, rtol=1e-12, atol=1e-12)


def test_iv_keeps_the_least_squares_value_where_the_instruments_determine_nothing():
    # theta_2 never excited (its regressor column is 0): the moment equations say nothing about it, the IV
    # keeps the anchor's value there (least squares, which keeps its start 0.7 in that direction)
    rng = np.random.default_rng(7)
    N = 500
    Phi = np.column_stack([rng.normal(size=N), rng.normal(size=N), np.zeros(N)])
    y = Phi @ np.array([1.0, -2.0, 5.0])
    iv = InstrumentalVariables(
        3, 0.99, theta_ls0=np.array([0.0, 0.0, 0.7]), P_ls0=np.eye(3), A0=np.eye(3), b0=np.array([0.0, 0.0, 0.7])
    )
    for k in range(N):
        iv.update(Phi[k], y[k], Phi[k])
    # the excited ones converge but for the start's pull: weight 0.99^500 = 7e-3 against the data's ~1/(1 - 0.99)
    # = 100 per direction moves them by < 1e-4 (atol 5e-4); the unexcited one stays at 0.7 to round-off
    np.testing.assert_allclose(iv.theta[:2], [1.0, -2.0], atol=5e-4)
    assert iv.theta[2] == pytest.approx(0.7, abs=1e-9)
    assert iv.ls.theta[2] == pytest.approx(0.7, abs=1e-12)


def test_two_stage_least_squares_start_removes_the_errors_in_variables_bias():
    # y = 2 x + e with x observed through noise of its own variance: LS halves the slope, 2SLS with an
    # instrument (the noise-free driver of x) does not
    rng = np.random.default_rng(6)
    N = 20000
    u = rng.normal(size=N)
    x = u + 0.1 * rng.normal(size=N)
    y = 2.0 * x
    x_meas = x + rng.normal(size=N) * np.std(x)
    ls, _, _ = offline_start(x_meas[:, None], y)
    iv, _, info, _ = instrumental_start(x_meas[:, None], y, u[:, None])
    assert ls[0] == pytest.approx(1.0, abs=0.05)  # attenuation var(x) / (var(x) + var(noise)) = 1/2
    assert iv[0] == pytest.approx(2.0, abs=0.05)  # 3-4 std of the IV estimate at N = 20000
    assert info["rows"] == N
    with pytest.raises(ValueError, match="instruments"):
        instrumental_start(x_meas[:, None], y, np.ones((N, 0)))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(estimator="tls"), "estimator must"),
        (dict(estimator="iv", past_output="measured"), "past_output='model'"),
        (dict(iv_lags=0), "iv_lags"),
        (dict(iv_ridge=0.0), "iv_ridge"),
        (dict(prefilter_hz=0.0), "prefilter_hz"),
        (dict(prefilter_hz=50.0), "prefilter_hz"),
        (dict(prefilter_hz=1.0, prefilter_order=3), "prefilter_order"),
    ],
)
def test_estimator_parameters_are_validated(kw, match):
    with pytest.raises(ValueError, match=match):
        AdaptiveCompensator(DT, TAU, **kw)


@pytest.mark.parametrize("order", [1, 2])
def test_prefilter_is_a_unit_gain_butterworth_low_pass(order):
    from rthm_mj.compensation.prefilter import LowPass

    f = LowPass(DT, 2.0, order)
    x = band_limited(400, 10.0, 30)
    f.reset(x[0])
    stepped = np.array([f.step(v) for v in x])
    np.testing.assert_allclose(stepped, f.filter(x), rtol=1e-12)  # one sample at a time = lfilter (round-off)
    # Butterworth: |H| = 1 at DC and 1/sqrt(2) at the cut-off (bilinear transform: prewarped, so exact)
    w = 2 * np.pi * 2.0 * DT
    z = np.exp(-1j * w * np.arange(f.b.size))
    gain = abs((f.b @ z) / (f.a @ z))
    assert gain == pytest.approx(1 / np.sqrt(2), rel=1e-6)
    assert f.b.sum() / f.a.sum() == pytest.approx(1.0, rel=1e-12)
    f.reset(3.0)
    assert f.step(3.0) == pytest.approx(3.0, rel=1e-12)  # steady state at the constant input


def test_prefilter_puts_the_misfit_where_the_desired_force_has_no_power():
    # p = q = 1 cannot represent a delay + 20 ms lag (it needs q = 2): the equation-error fit on a slow desired
    # force (0.3 Hz band) weighs the misfit by |M|^2, which rises with frequency, and its DC delay comes out 53.5 ms
    # against the plant's tau + T = 42 ms; low-passed at 1 Hz every regression signal, the fit is made where the
    # signal is, and its DC delay is the plant's to 0.2 ms (measured 41.85): tolerance 1 ms (the lag's phase
    # delay departs from T by (2 pi f T)^2 / 3 = 5 % at 1 Hz, the filter's edge, little below it)
    out = {}
    for pf in (None, 1.0):
        ls = LoadingSystem(DT, TAU, lag=("first", 0.02))
        c = band_limited(2000, 5.0, 11)
        m = np.array([ls.step(v) for v in c])
        ls.reset()
        comp = AdaptiveCompensator(
            DT, TAU, p=1, q=1, lead=2, forgetting=0.999, identification=(c, m), prefilter_hz=pf, estimator="iv"
        )
        meas, est = MEAN, []
        for f in band_limited(4000, 0.3, 21):
            meas = ls.step(comp.command(f, meas))
            est.append(comp.estimates["delay_s"])
        out[pf] = float(np.mean(est[-1000:]))
    assert out[None] > TAU + 0.02 + 8e-3
    assert out[1.0] == pytest.approx(TAU + 0.02, abs=1e-3)


def test_iv_tracks_a_delay_ramp_and_keeps_the_common_factor_cancelled():
    # tests/test_comp_adaptive.py's 18 -> 26 ms ramp with the default p = 2, q = 3 (one parameter more than a
    # fractional delay needs: a common factor of C and M that the IV, on a changing plant, carries across the
    # stability radius). Measured largest |Ec - 1| after the start: 0.22 with the IV (7.0 if NPZ-ignore replaced
    # the factor in C alone), 0.083 with least squares; bound 0.3
    ls = LoadingSystem(DT, 0.018, tau_end=0.026, ramp=(20.0, 20.0))
    c = band_limited(3000, 5.0, 11)
    ident_ls = LoadingSystem(DT, 0.018)
    m = np.array([ident_ls.step(v) for v in c])
    comp = AdaptiveCompensator(DT, 0.022, lead=2, forgetting=0.99, identification=(c, m), estimator="iv")
    assert comp.estimator == "iv"
    desired = band_limited(4000, 2.0, 3)
    meas, delays, applied = desired[0], [], []
    for f in desired:
        meas = ls.step(comp.command(f, meas))
        delays.append(comp.estimates["delay_s"])
        applied.append(ls.true_force)
    assert delays[1990] == pytest.approx(0.018, abs=5e-4)  # the 0.5 ms of tests/test_comp_adaptive.py
    assert delays[3990] == pytest.approx(0.026, abs=5e-4)
    assert np.max(np.abs(np.array(applied[500:]) / desired[500:] - 1.0)) < 0.3
