"""Same wind, same thrust as OpenFAST, sample by sample (not only in statistics).

Reference: OpenFAST v5.0.0's AeroDyn driver (rigid NREL 5 MW rotor, 9.16 rpm, pitch 0, quasi-steady BEM) on
TurbSim's own 8 m/s file; tests/data/openfast_aerodyn_U08/README.md says what was cut and why it is exact.
Three layers, each independent of the next:
1. the wind at a fixed point (InflowWind's periodic time convention): Wind1VelX at (0, 0, 90) m;
2. where the blade elements sample the field (overhang, precone, tilt, sense of rotation, azimuth zero,
   advection with the mean wind): AeroDyn's disk-average wind RtVAvgxh, which involves no BEM;
3. the rotor thrust RtFldFxh from our BEM on those samples.
"""

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from rthm_mj.aero.bem import RotorBEM
from rthm_mj.aero.rotor_geometry import ElementPoints
from rthm_mj.aero.series_comparison import compare_series
from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.wind import read_bts

DATA = Path(__file__).parent / "data" / "openfast_aerodyn_U08"
RPM = 9.16  # the driver's RotSpeed
DT = 0.05  # s: every 5th driver row (the TurbSim step)


@pytest.fixture(scope="module")
def reference():
    arr = np.loadtxt(DATA / "aerodyn_driver_9.16rpm_pitch0_first100s_every0.05s.csv", delimiter=",", skiprows=1)
    return {"t": arr[:, 0], "thrust": arr[:, 1], "vavg": arr[:, 2], "hub": arr[:, 3], "azimuth": arr[:, 4]}


@pytest.fixture(scope="module")
def wind():
    return read_bts(DATA / "U08.0_TI17.0_first105s.bts")


def test_reference_azimuth_is_zero_at_t0_and_turns_at_the_rotor_speed(reference):
    # Our rotor starts with blade 1 up (azimuth0_rad = 0) and turns at a constant speed: so does AeroDyn's.
    az = np.degrees(RPM * math.pi / 30.0 * reference["t"]) % 360.0
    diff = (az - reference["azimuth"] + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(diff)) < 1e-3  # deg: the channel is written with 4-5 significant digits


def test_hub_wind_follows_inflowwind_periodic_time_convention(wind, reference):
    # Periodic .bts: InitXPosition = 0, a point on the tower axis sees data time t (no shift).
    ours = np.array([wind.hub_u(t) for t in reference["t"]])
    # 1e-5 m/s: both read the same int16 through float32; the channel is written with 9 significant digits.
    np.testing.assert_allclose(ours, reference["hub"], atol=1e-5)


def _disk_average_wind(turbine, wind, times, mirror_y=False, at_tower_axis=False):
    """AeroDyn's RtVAvgxh: the mean over all blade nodes of the wind along the shaft, (u cos tilt - w sin tilt)."""
    rotor = RotorBEM(turbine)
    points = ElementPoints(turbine, rotor._r)
    omega = RPM * math.pi / 30.0
    ct, st = math.cos(turbine.tilt_rad), math.sin(turbine.tilt_rad)
    out = np.empty(len(times))
    for i, t in enumerate(times):
        psi = rotor.blade_azimuths(omega * t)
        x, y, z = points.at(np.sin(psi), np.cos(psi))
        if mirror_y:
            y = -y
        xm = None if at_tower_axis else x
        out[i] = np.mean(wind.u_at(t, y, z, x_m=xm) * ct - wind.w_at(t, y, z, x_m=xm) * st)
    return out


def test_blade_elements_sample_the_field_where_aerodyn_does(turbine, wind, reference):
    ours = _disk_average_wind(turbine, wind, reference["t"])
    r = compare_series(ours, reference["vavg"], DT)
    # Measured on 0-100 s: 0.99973 and 0.023 (380 s: 0.99995 and 0.010); what remains is a ripple near 3P of
    # 0.007 m/s rms. Bounds leave about 3x room on the miss; a mirrored rotor or a rotor on the tower axis
    # misses by 15-30x (next test).
    assert r["corr_zero_lag"] >= 0.999
    assert r["rms_diff_over_ref_std"] <= 0.06
    assert r["best_lag_s"] == 0.0


@pytest.mark.parametrize("mirror_y, at_tower_axis", [(True, False), (False, True)])
def test_wrong_geometry_is_seen_in_the_disk_average(turbine, wind, reference, mirror_y, at_tower_axis):
    # The test above can fail: the old geometry's two halves (rotation mirrored laterally; every element on
    # the tower axis, i.e. the 5 m overhang, precone and tilt ignored in x) each miss RtVAvgxh by far.
    ours = _disk_average_wind(turbine, wind, reference["t"], mirror_y=mirror_y, at_tower_axis=at_tower_axis)
    r = compare_series(ours, reference["vavg"], DT)
    assert r["rms_diff_over_ref_std"] > 0.2


def test_thrust_matches_aerodyn_sample_by_sample(turbine, wind, reference):
    sub = AeroSubstructure(
        turbine, wind, DT, fixed_rpm=RPM, initial=SimpleNamespace(rotor_speed_rpm=RPM, pitch_deg=0.0)
    )
    ours = np.array([sub.step(0.0).thrust_N for _ in reference["t"]])
    r = compare_series(ours, reference["thrust"], DT)
    # Issue 11's targets: correlation >= 0.98 at zero lag, RMS difference <= 0.2 of the thrust std.
    # Measured on 0-100 s: 0.9995 and 0.069, of which 0.062 is the mean offset (-0.35 %, the BEM's own; the
    # 380 s record: 0.9999 and 0.033, benchmarks/compare_aerodyn.py). Before the sampling followed OpenFAST:
    # 0.635 and 0.87 here (0.905 and 0.44 on 380 s); with OpenFAST's geometry but u only (no v, w in the
    # inflow): 0.9972 and 0.101.
    assert r["corr_zero_lag"] >= 0.995
    assert r["rms_diff_over_ref_std"] <= 0.12
    assert abs(r["best_lag_s"]) <= DT  # in phase: the best lag is zero (within one sample)
    low, mid, high = r["bands"]
    # Rotational sampling in phase, not only in std: measured 0.99994 below 0.3 Hz, 0.9988 in 0.3-1 Hz (1P-3P),
    # 0.9957 in 1-5 Hz (old sampling: 0.969, -0.306, 0.144; u only: 0.9993, 0.995, 0.974); bounds about 3x the
    # measured miss below the measured values, above what u only reaches in the upper bands.
    assert low["corr_zero_lag"] >= 0.9997
    assert mid["corr_zero_lag"] >= 0.996
    assert high["corr_zero_lag"] >= 0.985
    # Statistics (measured on 0-100 s: mean -0.35 %, std +0.14 %; on 380 s: -0.35 % and -0.1 %).
    assert r["mean_ours"] == pytest.approx(r["mean_ref"], rel=1e-2)
    assert r["std_ours"] == pytest.approx(r["std_ref"], rel=2e-2)
    for band in (low, mid, high):
        assert band["std_ours"] == pytest.approx(band["std_ref"], rel=3e-2)  # measured within 0.6 %
