"""Linear stability of the hybrid loop: exact sampling with delay, the closed-form delayed-feedback oscillator,
the linear rig against MuJoCo, the aerodynamic damping against an independent BEM, the CLI."""

import json
import math

import numpy as np
import pytest
import scipy.linalg

from rthm_mj.cli import main
from rthm_mj.loadcases import load_case
from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.stability import (
    LinearRig,
    closed_loop,
    first_unstable,
    rig_model,
    sample_delayed,
    sample_rig,
    spectral_radius,
    thrust_slope,
)
from rthm_mj.virtual_test import make_tower


def _van_loan(A, B, t):
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = A, B
    e = scipy.linalg.expm(aug * t)
    return e[:n, :n], e[:n, n]


def test_sampling_with_fractional_delay_matches_van_loan():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 4)) - 3 * np.eye(4)
    B = rng.standard_normal(4)
    dt, tau = 0.01, 0.0237  # N = 2 whole steps + eps = 3.7 ms
    phi, g0, g1, N = sample_delayed(A, B, dt, tau)
    eps = tau - 2 * dt
    p_ref, _ = _van_loan(A, B, dt)
    pa, ga = _van_loan(A, B, dt - eps)
    _, gb = _van_loan(A, B, eps)
    assert N == 2
    np.testing.assert_allclose(phi, p_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g0, ga, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g1, pa @ gb, rtol=1e-9, atol=1e-12)
    # a delay of whole steps puts everything on u_{k-N}
    _, g0w, g1w, Nw = sample_delayed(A, B, dt, 0.02)
    assert Nw == 2 and np.allclose(g1w, 0.0) and np.allclose(g0w, _van_loan(A, B, dt)[1])


def _closed_form_critical_delay(zeta, w, G):
    """x'' + 2 zeta w x' + w^2 x = -G x'(t - tau): at the stability boundary s = i W,
    cos(W tau) = -2 zeta w / G, sin(W tau) = (W^2 - w^2) / (G W), W^2 the roots of
    y^2 + (4 zeta^2 w^2 - 2 w^2 - G^2) y + w^4 = 0; the critical delay is the smallest tau over both roots."""
    p = 4 * zeta**2 * w**2 - 2 * w**2 - G**2
    taus = []
    for y in np.roots([1.0, p, w**4]):
        W = math.sqrt(y.real)
        ang = math.atan2((W * W - w * w) / (G * W), -2 * zeta * w / G) % (2 * math.pi)
        taus.append(ang / W)
    return min(taus)


@pytest.mark.parametrize("zeta, G", [(0.01, 0.5), (0.02, 2.0), (0.005, 8.0)])
def test_single_mode_with_delayed_velocity_feedback_has_the_known_critical_delay(zeta, G):
    w = 2 * math.pi * 1.0
    A = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
    B = np.array([0.0, 1.0])
    Cv = np.array([0.0, 1.0])
    dt = 5e-3  # w dt = 0.031
    tau_cf = _closed_form_critical_delay(zeta, w, G)
    unstable = lambda tau: spectral_radius(closed_loop(A, B, Cv, dt, tau, G)) >= 1.0
    tau_d = first_unstable(unstable, np.linspace(0.0, 1.5 * tau_cf, 16), 1e-5)
    # the sampled loop: the velocity read at t_k acts, held, over [t_k, t_k + dt): dt / 2 more delay on average,
    # the rest O((w dt)^2) ~ 1e-3 relative; the bisection resolves 1e-5 s
    assert tau_d + 0.5 * dt == pytest.approx(tau_cf, abs=2e-5 + 2e-3 * tau_cf)
    assert not unstable(0.9 * tau_cf) and unstable(1.1 * tau_cf)


@pytest.mark.parametrize("band, tol_f, tol_v", [((0.0, 8.0), 5e-3, 2e-2), ((15.0, 35.0), 1e-3, 2e-2)])
def test_linear_rig_follows_the_mujoco_rig(band, tol_f, tol_v):
    cfg = load_case(2)
    tm = make_tower(cfg, cfg.tower, with_loading=True)
    rig = rig_model(tm)
    lin = LinearRig(rig, 0.01, tm.loading.transport_delay_s)
    mj = PhysicalSubstructure(tm, 0.01)
    rng = np.random.default_rng(0)
    spec = np.fft.rfft(rng.standard_normal(600))
    f = np.fft.rfftfreq(600, 0.01)
    spec[(f < band[0]) | (f > band[1])] = 0.0
    cmd = np.fft.irfft(spec, 600)
    cmd = 1.0 + 0.3 * cmd / cmd.std()
    lin.reset(preload_N=1.0)
    mj.reset(preload_N=1.0)
    f_lin, f_mj, v_lin, v_mj = [], [], [], []
    for c in cmd:
        for r in (lin, mj):
            r.set_command(c)
            r.advance()
        f_lin.append(lin.read().load_cell_N)
        f_mj.append(mj.read().load_cell_N)
        v_lin.append(lin.read().top_vel_mps)
        v_mj.append(mj.read().top_vel_mps)
    f_lin, f_mj = np.array(f_lin) - 1.0, np.array(f_mj) - 1.0
    v_lin, v_mj = np.array(v_lin), np.array(v_mj)
    # the linear rig steps as MuJoCo does (semi-implicit Euler at 0.5 ms, exact lag, whole-step delay): what is
    # left is the linearisation (the link's tilt and gravity's P-delta at the larger low-frequency motion).
    # Measured: 0-8 Hz load cell 2.6e-3; 15-35 Hz load cell 2e-4 (the exact sampling of the continuous model
    # is 8 % off there), velocity below 1e-2
    assert np.sqrt(np.mean((f_lin - f_mj) ** 2)) < tol_f * np.sqrt(np.mean(f_mj**2))
    assert np.sqrt(np.mean((v_lin - v_mj) ** 2)) < tol_v * np.sqrt(np.mean(v_mj**2))


def test_rig_sampling_tends_to_the_exact_sampling_of_the_continuous_model():
    # at low frequency the physics-step integration and the exact sampling of x' = A x + B u agree; the ZOH
    # matrices differ by O(h) (semi-implicit Euler), so Phi within a few per mille of its norm
    cfg = load_case(2)
    rig = rig_model(make_tower(cfg, cfg.tower, with_loading=True))
    phi_e, _, _, n_e = sample_rig(rig, 0.01, 0.0105)
    phi_c, _, _, n_c = sample_delayed(rig.A, rig.B, 0.01, 0.0105)
    assert n_e == n_c == 1
    # the tower-mode eigenvalues of Phi (the slow ones) agree closely
    ev_e = np.sort_complex(np.linalg.eigvals(phi_e))
    ev_c = np.sort_complex(np.linalg.eigvals(phi_c))
    w1 = 2 * math.pi * rig.f1_hz * 0.01
    near = lambda ev: ev[np.argmin(np.abs(np.abs(np.angle(ev)) - w1))]
    assert abs(near(ev_e) - near(ev_c)) < 1e-3


# -------------------------------------------------------------------- an independent BEM (Hansen 2008, ch. 6)
def _classic_bem_thrust(t, U, rpm, pitch_deg):
    """Fixed-point BEM on the mid-points of the blade's node intervals, no precone or tilt, Prandtl tip and hub
    loss, drag out of the induction, Buhl's empirical CT(a) above a = 0.4: a separate implementation from
    rthm_mj.aero.bem (Ning's bracketed residual in phi, AeroDyn's node treatment, precone and tilt)."""
    om = rpm * math.pi / 30
    nb, R, Rh = t.n_blades, t.tip_radius_m, t.hub_radius_m
    rn = t.r_m
    rm, dr = 0.5 * (rn[1:] + rn[:-1]), np.diff(rn)
    chord = np.interp(rm, rn, t.chord_m)
    theta = np.interp(rm, rn, t.twist_rad) + math.radians(pitch_deg)
    thrust = 0.0
    for j, r in enumerate(rm):
        sig, pol = nb * chord[j] / (2 * math.pi * r), t.polars[t.af_index[j]]
        a, ap = 0.3, 0.0
        for _ in range(2000):
            phi = math.atan2((1 - a) * U, (1 + ap) * om * r)
            alpha = math.degrees(phi - theta[j])
            cl = float(np.interp(alpha, pol.alpha_deg, pol.cl))
            cd = float(np.interp(alpha, pol.alpha_deg, pol.cd))
            sp, cp = math.sin(phi), math.cos(phi)
            F = (2 / math.pi) ** 2 * math.acos(math.exp(-nb * (R - r) / (2 * r * sp)))
            F *= math.acos(math.exp(-nb * (r - Rh) / (2 * Rh * sp)))
            k = sig * cl * cp / (4 * F * sp * sp)
            a_new = k / (1 + k)
            if a_new > 0.4:  # Buhl (2005): CT = 8/9 + (4F - 40/9) a + (50/9 - 4F) a^2, CT from the blade element
                ct = sig * (1 - a) ** 2 * cl * cp / sp**2
                qa, qb, qc = 50 / 9 - 4 * F, 4 * F - 40 / 9, 8 / 9 - ct
                a_new = (-qb + math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
            kp = sig * cl * sp / (4 * F * sp * cp)
            ap_new = kp / (1 - kp)
            if abs(a_new - a) < 1e-11 and abs(ap_new - ap) < 1e-11:
                break
            a, ap = 0.7 * a + 0.3 * a_new, 0.7 * ap + 0.3 * ap_new
        w2 = ((1 - a) * U) ** 2 + ((1 + ap) * om * r) ** 2
        thrust += nb * 0.5 * t.air_density_kg_m3 * w2 * chord[j] * (cl * cp + cd * sp) * dr[j]
    return thrust


@pytest.mark.parametrize("wind", [8.0, 11.4, 18.0])
def test_aero_damping_agrees_with_an_independent_bem(wind):
    from rthm_mj.aero.operating_point import operating_point
    from rthm_mj.aero.turbine import load_turbine

    t = load_turbine()
    op = operating_point(t, wind)
    d = 0.05
    ind = (
        _classic_bem_thrust(t, wind + d, op.rotor_speed_rpm, op.pitch_deg)
        - _classic_bem_thrust(t, wind - d, op.rotor_speed_rpm, op.pitch_deg)
    ) / (2 * d)
    ours = thrust_slope(t, wind, op.rotor_speed_rpm, op.pitch_deg)
    # acceptance: 5 %. Measured: +0.04 / -0.3 / -1.0 % at 8 / 11.4 / 18 m/s; the rest is precone and tilt
    # (cos^2 of 2.5 and 5 deg: ~1 %) and the node vs mid-point integration
    assert ours == pytest.approx(ind, rel=0.05)
    assert 40e3 < ours < 120e3  # N/(m/s): the order of the NREL 5 MW's fore-aft aerodynamic damping


def test_cli_stability_json_keys(capsys):
    rc = main(["stability", "--lc", "2", "--json", "--compensator", "none", "poly2"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert set(out["aero_damping"]) >= {"dT_dV_kN_per_mps", "zeta_added"}
    assert set(out["compensators"]) == {"none", "poly2"}
    for c in out["compensators"].values():
        assert set(c) >= {"critical_delay_ms", "delay_margin_ms", "tower_mode_zeta"}
    none = out["compensators"]["none"]
    # delay erodes the aerodynamic damping: the test's tower mode is less damped than the reference's
    assert 0.01 < none["tower_mode_zeta"] < out["reference"]["tower_mode_zeta"]
    assert none["delay_margin_ms"] == pytest.approx(none["critical_delay_ms"] - out["configured_delay_ms"])
    # the aerodynamic damping adds a few per cent to the tower's 1 % (quasi-steady rotor near rated)
    assert 0.01 < out["aero_damping"]["zeta_added"] < 0.06


def _band_growth(x, band, dt=0.01):
    """RMS of the band ``band`` (Hz) of x over its last quarter / over its second quarter."""
    spec = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(x.size, dt)
    spec[(f < band[0]) | (f > band[1])] = 0.0
    b = np.fft.irfft(spec, x.size)
    q = x.size // 4
    return float(np.std(b[3 * q :]) / np.std(b[q : 2 * q]))


def _unstable_in_simulation(res, mode_hz: float, f1_hz: float, force_limit_N: float) -> tuple[bool, str]:
    """Whether a run shows the predicted instability, and what it showed: stopped by the safety monitor; or the
    command at the actuator's force limit in >= 5 % of the second half (a loop mode grown until the actuator
    clips it: a bounded limit cycle, which no longer grows); or the predicted mode's band (+-15 %) grown > 4x from
    the second to the last quarter: in the tower-top displacement for a tower-mode instability, in the load cell
    for a loop mode above it (at 20 Hz the tower top barely moves)."""
    t = res.test
    if not t.completed:
        return True, t.status
    n = t.n
    sat = float(np.mean(np.abs(t["FCmd_[N]"][n // 2 :]) >= force_limit_N * (1 - 1e-9)))
    ch = "MdlTTDspFA_[m]" if mode_hz < 2.0 * f1_hz else "FMeas_[N]"
    g = _band_growth(t[ch], (0.85 * mode_hz, 1.15 * mode_hz))
    return (sat >= 0.05 or g > 4.0), f"saturated {sat:.0%}, growth {g:.2f} ({ch})"


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, params, sensors",
    [
        ("none", {}, "derived"),
        ("poly2", {}, "derived"),
        ("preview-inverse", {}, "derived"),  # the default compensator, with the default rate sensors
        ("adaptive", {"adapt": False}, "derived"),
        # poly2 with the ideal rate sensor: a 24 Hz loop mode, at 1.1 x a limit cycle at the force limit (the
        # case an earlier check, which looked at the tower-mode band only, missed)
        ("poly2", {}, "ideal"),
    ],
)
def test_simulation_confirms_the_predicted_critical_delay(name, params, sensors):
    """A test 10 % below the predicted critical delay runs to the end with no sign of the predicted mode; 10 %
    above, the safety monitor stops it, the actuator clips a grown loop mode, or the mode grows. Low turbulence
    and no sensor noise: the linear analysis is about small motions about the operating point, and sensor noise
    through poly2's extrapolation over ~10 steps would trip the force-tracking interlock for reasons other than
    stability. The adaptive compensator with its identified parameters held (adapt = false), which is what the
    analysis describes; adapting online it goes unstable earlier (README)."""
    import warnings

    from rthm_mj.stability import DELAY_RANGE_S, analyse
    from rthm_mj.virtual_test import make_wind, run_reference, run_test

    # the force-tracking interlocks are opened (the force and stroke limits stay): a long extrapolation turns the
    # rotor's start-up transient into a command excursion that trips the 0.5 N interlock within 2 s (held adaptive
    # at 0.9 x), and swings by more than +-5 N (4 sign changes within 1 s), a safety stop about tracking, not
    # about stability
    cfg = load_case(
        2,
        ti_percent=1.0,
        force_noise_N=0.0,
        disp_noise_m=0.0,
        rate_sensors=sensors,
        compensator=name,
        compensator_params=params,
        tracking_limit_N=5.0,
        error_rms_limit_N=1000.0,
        oscillation_limit_N=1000.0,
    )
    rep = analyse(cfg, [name]).compensators[name]
    crit = rep.critical_delay_s
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # poly2's noise-gain warning at long delays
        if crit is None:  # no delay in the allowed range destabilises the loop: stable at the range's top
            res = run_test(cfg.replace(transport_delay_s=DELAY_RANGE_S[1]), reference=ref, wind=wind)
            shown = _unstable_in_simulation(res, rep.tower_mode_hz, rep.tower_mode_hz, cfg.force_limit_N)
            assert not shown[0], shown[1]
            return
        assert 0.01 < crit < DELAY_RANGE_S[1]
        out = {}
        for f in (0.9, 1.1):
            tau = round(f * crit / 0.0005) * 0.0005
            res = run_test(cfg.replace(transport_delay_s=tau), reference=ref, wind=wind)
            out[f] = _unstable_in_simulation(res, rep.critical_mode_hz, rep.tower_mode_hz, cfg.force_limit_N)
    # measured (LC2, TI 1 %, 40 s model), below / above: none (87.0 ms, 3.15 Hz) growth 0.90 / 8.8; poly2
    # (96.5 ms, 21.7 Hz) growth 0.84 / command at the force limit 46 % of the second half; held adaptive
    # (108.5 ms, 3.4 Hz) 1.76 / stroke at 20 s; poly2 with the ideal sensor (135 ms, 24 Hz) growth 1.10 / force
    # limit 48 %. preview-inverse: no critical delay in the range, at 200 ms growth 1.51, no saturation
    assert not out[0.9][0], out[0.9][1]
    assert out[1.1][0], out[1.1][1]


@pytest.mark.parametrize("name", ["none", "poly2", "poly3", "atsc", "adaptive"])
def test_linear_filter_is_what_the_compensator_computes(name):
    """While its parameters stay as they are (no measurement: no identification update; fewer exchanges than the
    AR predictor's warm-up), each compensator's command equals its linear filter of the desired force."""
    from scipy import signal

    from rthm_mj.compensation import make_compensator
    from rthm_mj.identify import multisine

    rng = np.random.default_rng(1)
    ident = (1.0 + multisine(1000, 0.01, 0.2, 12.0, 0.2, 2), None)
    ident = (ident[0], np.concatenate([np.full(2, 1.0), ident[0][:-2]]))  # a 2-step delay
    comp = make_compensator(name, dt=0.01, tau=0.012, identification=ident if name in ("adaptive", "atsc") else None)
    comp.reset()
    b, a = comp.linear_filter()
    f0 = 1.0
    f = f0 + 0.05 * np.cumsum(rng.standard_normal(80)) * 0.1
    f[0] = f0
    out = np.array([comp.command(x, np.nan) for x in f])
    dc = float(np.sum(b) / np.sum(a))
    expected = signal.lfilter(b, a, f - f0) + f0 * dc
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-9)
    assert comp.linear_filter()[0] == pytest.approx(b)  # unchanged by the run


def test_a_held_adaptive_compensator_stays_its_linear_filter():
    from scipy import signal

    from rthm_mj.compensation import make_compensator
    from rthm_mj.identify import multisine

    c = 1.0 + multisine(1000, 0.01, 0.2, 12.0, 0.2, 2)
    m = np.concatenate([np.full(2, 1.0), c[:-2]])
    comp = make_compensator("adaptive", dt=0.01, tau=0.012, identification=(c, m), adapt=False)
    comp.reset()
    b, a = comp.linear_filter()
    f = 1.0 + 0.02 * np.sin(np.arange(400) * 0.3)  # beyond the AR warm-up, with measurements
    out = np.array([comp.command(x, x) for x in f])
    expected = signal.lfilter(b, a, f - 1.0) + float(np.sum(b) / np.sum(a))
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="adapt"):
        make_compensator("adaptive", dt=0.01, tau=0.012, adapt="no")


def test_measured_feedback_law_has_no_linear_form():
    from rthm_mj.compensation import make_compensator

    assert make_compensator("adaptive-paper", dt=0.01, tau=0.012).linear_filter() is None


def test_a_compensator_that_cannot_be_built_gets_a_note():
    from rthm_mj.stability import analyse

    rep = analyse(load_case(2), ["poly"], with_critical=False)
    assert "order" in rep.compensators["poly"].note and rep.compensators["poly"].tower_mode_zeta is None
