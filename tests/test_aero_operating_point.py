"""Steady operating point under the baseline controller's laws against the OpenFAST operating curve of the rigid
onshore NREL 5 MW (aerodynamic thrust RtAeroFxh, power, rotor speed, pitch)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rthm_mj.aero.operating_point import format_comparison, openfast_comparison, operating_point
from rthm_mj.aero.turbine import OPENFAST_CURVE


@pytest.fixture(scope="module")
def curve():
    return np.genfromtxt(OPENFAST_CURVE, names=True, delimiter="\t")


def _of(curve, name, u):
    return float(np.interp(u, curve["WS_ms"], curve[name]))


# Tolerances. Our BEM reproduces Jonkman's WT_Perf (peak CP 0.482, test_aero_bem); OpenFAST's AeroDyn15 run
# has tower potential flow, the Minnema/Pierce unsteady-airfoil model and the skewed-wake model on, and its
# rotor CP below rated is ~3 % lower than WT_Perf's at equal inflow (0.467 vs 0.481 at 8 m/s). Below rated the
# torque law turns that into a ~2 % higher rotor speed and ~6-7 % more thrust; at and above rated the pitch
# loop absorbs the CP difference and thrust agrees to ~1 %. Hence the 6 % at all three speeds (measured
# +5.6 %, +0.9 %, +0.9 % at 8, 11.4, 18 m/s with AeroDyn's fixed-induction end nodes; +6.7 %, +0.4 %, +3.9 %
# before them: `rthm bem --openfast-curve`).
@pytest.mark.parametrize("u, tol", [(8.0, 0.06), (11.4, 0.06), (18.0, 0.06)])
def test_thrust_matches_openfast(curve, turbine, u, tol):
    op = operating_point(turbine, u)
    ref = _of(curve, "RtAeroFxh_kN", u) * 1e3
    assert op.thrust_N == pytest.approx(ref, rel=tol)


def test_region3_holds_rated_speed_and_power(turbine):
    p, d = turbine.controller, turbine.drivetrain
    for u in (13.0, 18.0, 25.0):
        op = operating_point(turbine, u)
        assert op.region == "3"
        assert op.rotor_speed_rpm == pytest.approx(p.pc_ref_gen_speed_rad_s / d.gearbox_ratio * 30 / math.pi, rel=1e-9)
        assert op.power_W == pytest.approx(p.vs_rated_power_W, rel=1e-8)  # P = VS_RtPwr by construction


def test_regions_follow_the_torque_law(turbine):
    assert operating_point(turbine, 5.0).region == "1.5"
    assert operating_point(turbine, 8.0).region == "2"
    assert operating_point(turbine, 11.4).region == "3"


def test_whole_curve_against_openfast_table(turbine):
    """The 5-25 m/s comparison (printed; see it with ``pytest -s`` or ``rthm bem --openfast-curve``) and the
    broad agreement of every column."""
    rows = openfast_comparison(turbine, np.arange(5.0, 25.01, 1.0))
    print("\n" + format_comparison(rows))
    dev = lambda k: np.array([r[k] / r["openfast_" + k] - 1.0 for r in rows])  # noqa: E731
    # thrust and power within 8 % everywhere (reason above); rotor speed within 2.5 % (region 2 runs faster by
    # about the cube root of the CP ratio); pitch within 1 deg (region 3 pitch absorbs the CP difference)
    assert np.all(np.abs(dev("thrust_N")) < 0.08)
    assert np.all(np.abs(dev("power_W")) < 0.08)
    assert np.all(np.abs(dev("rotor_speed_rpm")) < 0.025)
    assert np.all([abs(r["pitch_deg"] - r["openfast_pitch_deg"]) < 1.0 for r in rows])


def test_operating_point_refuses_bad_wind(turbine):
    for bad in (-2.0, 0.0, float("nan"), 200.0):
        with pytest.raises(ValueError, match="wind_mps"):
            operating_point(turbine, bad)


def test_rated_wind_speed_matches_jonkman_2009(turbine):
    """Jonkman et al. 2009 Table 1-1: rated wind speed 11.4 m/s. Our rated speed is where the steady power first
    reaches VS_RtPwr; tolerance 1 %: the rated speed goes as CP^(-1/3), and our CP is within ~1 % of WT_Perf's
    0.482 (test_aero_bem), which is where Jonkman's figure comes from (with FAST/AeroDyn 13 rounding)."""
    from scipy.optimize import brentq

    rated = turbine.controller.vs_rated_power_W
    u_rated = brentq(lambda u: operating_point(turbine, u).power_W - (1.0 - 1e-6) * rated, 10.5, 11.6, xtol=1e-4)
    print(f"\nrated wind speed {u_rated:.3f} m/s (Jonkman 2009: 11.4 m/s)")
    assert u_rated == pytest.approx(11.4, rel=0.01)
