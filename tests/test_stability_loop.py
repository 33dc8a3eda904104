"""The feedback path of the linear stability analysis (rthm_mj.stability_loop): the derived rate sensor against the
MuJoCo rig's own, preview-inverse's linear description against its command, and the closed-loop matrix against the
loop run step by step with the compensator object itself (its real ``command`` / ``command_ahead``)."""

import math
import warnings

import numpy as np
import pytest

from rthm_mj.compensation import make_compensator
from rthm_mj.compensation.loading_fit import mls
from rthm_mj.loadcases import load_case
from rthm_mj.physical import RATE_WINDOW, PhysicalSubstructure
from rthm_mj.stability import SCALE, LinearRig, _Loop, aero_damping, rig_model, spectral_radius
from rthm_mj.stability_loop import rate_sensor_model
from rthm_mj.virtual_test import make_tower


def test_derived_rate_sensor_model_is_what_the_rig_reads():
    """The sensor model's velocity and acceleration, applied to the linear rig's displacement, against the
    derived sensor of the MuJoCo rig (noise-free) under the same broadband command."""
    cfg = load_case(2)
    tm = make_tower(cfg, cfg.tower, with_loading=True)
    rig = rig_model(tm)
    dt = 0.01
    lin = LinearRig(rig, dt, tm.loading.transport_delay_s)
    mj = PhysicalSubstructure(tm, dt, rate_sensors="derived")
    sm = rate_sensor_model(rig.A, rig.Cv, rig.Cx, dt, "derived")
    cmd = 1.0 + 0.3 * mls(9, seed=2)[:400]
    lin.reset(preload_N=1.0)
    mj.reset(preload_N=1.0)
    x_lin, v_mj, a_mj = [], [], []
    for c in cmd:
        for r in (lin, mj):
            r.set_command(c)
            r.advance()
        x_lin.append(float(sm.C[0] @ lin.x))
        s = mj.read()
        v_mj.append(s.top_vel_mps)
        a_mj.append(s.top_acc_mps2)
    x_lin = np.array(x_lin)
    w = RATE_WINDOW
    v_lin = np.convolve(x_lin, sm.vel[0])[w - 1 : x_lin.size]  # full windows only
    a_lin = np.convolve(x_lin, sm.acc[0])[w - 1 : x_lin.size]
    v_mj, a_mj = np.array(v_mj)[w - 1 :], np.array(a_mj)[w - 1 :]
    rel = lambda a, b: np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2))
    # what is left is the linear rig against MuJoCo (the linearisation: 3e-3 on the load cell at 0-8 Hz, see
    # test_stability.py); the differentiator is the same FIR on both sides
    assert rel(v_lin, v_mj) < 2e-2
    assert rel(a_lin, a_mj) < 2e-2


def _preview_inverse(lead=1, refresh=False, delay_steps=1):
    """A preview-inverse identified on a small test plant (second-order lag, whole-step delay)."""
    from scipy.signal import lfilter

    u = 0.2 * mls(11, seed=3)
    b = np.concatenate([np.zeros(delay_steps), [0.3, 0.2]])
    y = lfilter(b, [1.0, -0.9, 0.4], u)
    return make_compensator(
        "preview-inverse",
        dt=0.01,
        tau=0.01,
        broadband=(u, y, 0.0),
        lead_steps=lead,
        refresh=refresh,
        taps=512,
        nb=1,
        na=2,
        nk=delay_steps,
    )


@pytest.mark.parametrize("lead, refresh", [(1, False), (3, False), (3, True)])
def test_preview_inverse_linear_description_is_its_command(lead, refresh):
    from scipy.signal import lfilter

    comp = _preview_inverse(lead, refresh)
    comp.reset()
    la = comp.linear_lookahead()
    assert la.a[0] == pytest.approx(1.0)
    rng = np.random.default_rng(4)
    n = 300
    f = np.concatenate([[0.0], 0.1 * np.cumsum(rng.standard_normal(n - 1)) * 0.1])
    leads = comp.preview_leads
    prev = {L: 0.05 * rng.standard_normal(n) for L in leads}
    for L in leads:
        prev[L][0] = 0.0  # start at rest: every target 0 (the compensator's flat start)
    out = np.array([comp.command_ahead(f[k], math.nan, [prev[L][k] for L in leads]) for k in range(n)])
    expected = lfilter(la.desired, la.a, f)
    for L, s in la.preview.items():
        expected += lfilter(s, la.a, prev[L])
    # the rational form stands for the FIR: their impulse responses differ by fir_error (relative 2-norm; here
    # 2.4e-4: the inverse's regularisation, 1e-6 of max |H|^2, and its DC made exact), so do the commands
    assert la.fir_error < 1e-3
    rms = lambda x: float(np.sqrt(np.mean(x**2)))
    assert rms(out - expected) < 2.0 * la.fir_error * rms(out)


def _step_by_step_growth(name: str, tau: float, rate_sensors: str, n_steps: int = 2400) -> tuple[float, float]:
    """(growth per exchange measured over the last third of a step-by-step run of the linear loop, the spectral
    radius of the loop matrix). The loop: the sampled linear rig, the sensors as the rig computes them, the rotor
    linearised (f_{k+1} = f0 - c v_k; the preview of lead L from the velocity extrapolated as ``rthm_mj.aero.preview``
    does), the compensator object itself."""
    cfg = load_case(2, rate_sensors=rate_sensors)
    aero = aero_damping(cfg)
    c = aero.dT_dV_N_per_mps / SCALE.factor("damping")
    f0 = aero.thrust_N / SCALE.factor("force")
    loop = _Loop(cfg, c, f0)
    dt = cfg.dt_exchange_s
    rho = spectral_radius(loop.matrix(name, tau))
    comp = loop.compensator(name, tau)
    comp.force_limit = None  # the linear loop: no actuator limit to clip a growing mode
    rig = LinearRig(loop.rig, dt, tau)
    rig.reset(preload_N=f0)
    x0 = float(loop.rig.Cx @ rig.x)
    rig.x = rig.x + 1e-4 * np.random.default_rng(0).standard_normal(rig.x.size) * np.abs(rig.x).max()
    A, Cv, Cx = loop.rig.A, loop.rig.Cv, loop.rig.Cx
    from rthm_mj.physical import _differentiator

    dv, da = _differentiator(RATE_WINDOW)
    hist = np.full(RATE_WINDOW, float(Cx @ rig.x))
    leads = tuple(getattr(comp, "preview_leads", ()) or ())
    mode = getattr(comp, "preview_mode_hz", None)
    w = 2.0 * math.pi * mode if mode else 0.0
    y = np.empty(n_steps)
    for k in range(n_steps):
        if rate_sensors == "derived":
            hist = np.roll(hist, -1)
            hist[-1] = float(Cx @ rig.x)
            v, a = float(dv @ hist) / dt, float(da @ hist) / dt**2
        else:
            v, a = float(Cv @ rig.x), float(Cv @ A @ rig.x)
        f = f0 - c * v
        if leads:
            hub = [v * math.cos(w * L * dt) + a / w * math.sin(w * L * dt) if w else v + a * L * dt for L in leads]
            cmd = comp.command_ahead(f, math.nan, [f0 - c * h for h in hub])
        else:
            cmd = comp.command(f, math.nan)
        rig.set_command(cmd)
        rig.advance()
        y[k] = float(Cx @ rig.x) - x0
    third = n_steps // 3
    # about each third's mean: a stable loop may settle to a shifted equilibrium (preview-inverse at 19 ms: a DC
    # offset 150x the decaying oscillation in the last third), which is no mode
    e1 = np.std(y[third : 2 * third])
    e2 = np.std(y[2 * third :])
    return (e2 / e1) ** (1.0 / third), rho


@pytest.mark.parametrize(
    "name, tau, sensors",
    [
        ("none", 0.0955, "derived"),  # unstable: a tower-mode instability
        ("none", 0.0785, "derived"),
        ("poly2", 0.106, "derived"),  # unstable: a 20 Hz loop mode
        ("poly2", 0.087, "derived"),
        ("poly2", 0.1485, "ideal"),  # unstable: a 22 Hz loop mode
        # stable since the dead time is read off the record (nk = 2, look-ahead 2); with the one-step dead time
        # imposed before, its inverse fit broke down here (unstable, tower mode)
        ("preview-inverse", 0.019, "derived"),
        ("preview-inverse", 0.016, "derived"),
        ("preview-inverse", 0.010, "ideal"),
        ("preview-inverse", 0.2, "derived"),  # its look-ahead of 20 steps through the linearised preview
    ],
)
def test_loop_matrix_predicts_the_growth_of_the_loop_run_step_by_step(name, tau, sensors):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # poly2's noise gain at long delays
        growth, rho = _step_by_step_growth(name, tau, sensors)
    # the dominant mode's growth per exchange over 800 exchanges. Measured: within 3e-5 wherever one mode
    # dominates; 1e-3 for a stable preview-inverse, whose slowest pole is its inverse's own on the rig's
    # antiresonance (|z| 0.998), cancelled by the rig's zero and so hardly excited: a faster-decaying mode shows
    assert growth == pytest.approx(rho, abs=1.5e-3)
    assert (growth > 1.0) == (rho > 1.0)


def test_tower_mode_of_a_defective_loop_matrix():
    """At zero delay preview-inverse's loop matrix has a defective eigenvalue 0 (shift registers): the tower mode
    is still found (left and right eigenvectors, no inverse of the eigenvector matrix), with the aerodynamic
    damping kept (reference: zeta 0.0388)."""
    from rthm_mj.stability import tower_mode_of

    cfg = load_case(2)
    aero = aero_damping(cfg)
    loop = _Loop(cfg, aero.dT_dV_N_per_mps / SCALE.factor("damping"), aero.thrust_N / SCALE.factor("force"))
    hz, zeta, _ = tower_mode_of(loop.matrix("preview-inverse", 0.0), loop.rig, cfg.dt_exchange_s)
    assert hz == pytest.approx(3.17, abs=0.05)
    assert 0.035 < zeta < 0.045  # measured 0.0397; the inverse's own pole there has zeta 0.010
