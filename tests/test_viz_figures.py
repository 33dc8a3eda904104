"""Figures of a run: files are PNGs, the plotted data are the result's, marks sit at the closed-form frequencies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_viz_synthetic import RPM, synthetic_result

from rthm_mj.viz import figures as vf

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def result():
    return synthetic_result(4000)  # 40 s model = 379 s full: about one 380 s load case


def _labels(fig):
    return [(a.get_xlabel(), a.get_ylabel()) for a in fig.axes]


def test_write_run_figures_writes_pngs(tmp_path, result):
    paths = vf.write_run_figures(result, tmp_path / "figs", dpi=60)
    assert set(paths) == {"forces", "thrust", "thrust_psd", "tower_top", "sync_error", "estimates"}
    for p in paths.values():
        data = p.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5000  # a real image, not an empty canvas


def test_no_estimates_figure_without_comp_channels(tmp_path):
    res = synthetic_result(600, compensator="none", skip_full_s=5.0)
    assert not any(k.startswith("Comp.") for k in res.test.channels)
    paths = vf.write_run_figures(res, tmp_path, dpi=50)
    assert "estimates" not in paths and not (tmp_path / "estimates.png").exists()


def test_rotor_harmonics_closed_form():
    h = vf.rotor_harmonics_hz(12.1)
    assert h == pytest.approx({"1P": 12.1 / 60, "3P": 3 * 12.1 / 60, "6P": 6 * 12.1 / 60}, rel=1e-15)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="rotor_rpm_mean"):
            vf.rotor_harmonics_hz(bad)


def test_tower_frequency_scales_by_froude_and_prefers_the_model_metadata(result):
    f, src = vf.tower_frequency_full_hz(result)
    assert f == pytest.approx(3.15 / math.sqrt(90.0), rel=1e-12) and src == "test's design tower, target"
    res = synthetic_result(300, skip_full_s=5.0)
    res.test.meta["tower_f1_model_hz"] = 3.2
    assert vf.tower_frequency_full_hz(res) == (
        pytest.approx(3.2 / math.sqrt(90.0), rel=1e-12),
        "test's design tower with its loading hardware, tuned model",
    )


def test_psd_figure_marks_and_peak(result):
    fig = vf.thrust_psd_figure(result, segment_full_s=200.0)
    a = fig.axes[0]
    assert a.get_xscale() == "log" and a.get_yscale() == "log"
    vlines = {ln.get_label().split(" = ")[0]: ln.get_xdata()[0] for ln in a.lines if " = " in ln.get_label()}
    rpm_mean = np.mean(result.test["RotSpeed_[rpm]"][vf._skip_rows(result) :])
    # marks from the mean rotor speed (the synthetic one varies by +-0.05 rpm around 12.1)
    assert vlines["1P"] == pytest.approx(rpm_mean / 60, rel=1e-12)
    assert vlines["6P"] == pytest.approx(rpm_mean / 10, rel=1e-12)
    assert vlines["tower f1"] == pytest.approx(3.15 / math.sqrt(90.0), rel=1e-12)
    # the plotted PSD is the reference thrust's: its largest peak in 0.3-2 Hz is the built-in 3P line
    f, p = a.lines[0].get_xdata(), a.lines[0].get_ydata()
    sel = (f > 0.3) & (f < 2.0)
    assert f[sel][np.argmax(p[sel])] == pytest.approx(3 * RPM / 60, abs=2 * (f[1] - f[0]))
    xl, yl = _labels(fig)[0]
    assert "[Hz] (full scale)" in xl and "kN$^2$/Hz" in yl and "(full scale)" in yl


def test_time_series_figures_plot_the_result_channels(result):
    fig = vf.thrust_figure(result)
    a = fig.axes[0]
    np.testing.assert_array_equal(a.lines[0].get_ydata(), result.reference["RotThrust_[kN]"])
    np.testing.assert_array_equal(a.lines[1].get_ydata(), result.test["RotThrust_[kN]"])
    np.testing.assert_array_equal(a.lines[1].get_xdata(), result.reference["TimeFull_[s]"])
    assert _labels(fig)[0] == ("time [s] (full scale)", "rotor thrust [kN] (full scale)")
    fig = vf.tower_top_figure(result)
    np.testing.assert_array_equal(fig.axes[0].lines[1].get_ydata(), result.test["TTDspFA_[m]"])
    assert "(full scale)" in fig.axes[0].get_ylabel()
    assert fig.axes[0].child_axes[0].get_ylabel() == "[mm] (model scale)"  # the secondary axis
    fig = vf.estimates_figure(result.test)
    labels = [ax.get_ylabel().replace("\n", " ") for ax in fig.axes]  # the unit on its own line
    assert labels == ["RLS parameters theta [-]", "identified loop delay [exchanges]"]
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), result.test["Comp.theta_0"])
    np.testing.assert_array_equal(fig.axes[0].lines[1].get_ydata(), result.test["Comp.theta_1"])


def test_estimate_panels_leave_out_flags_and_counters():
    res = synthetic_result(300, skip_full_s=5.0)
    n = res.test.n
    res.test.channels["Comp.saturated_force"] = np.zeros(n)
    res.test.channels["Comp.fallback"] = np.r_[np.zeros(n - 1), 1.0]
    res.test.channels["Comp.n_fallback"] = np.arange(n, dtype=float)
    res.test.channels["Comp.delay_s"] = np.linspace(0.02, 0.022, n)
    res.test.channels["Comp.noise_gain"] = np.full(n, 5.32)  # constant: not an estimate over time
    panels = vf.estimate_panels(res.test)
    assert panels == [["Comp.theta_0", "Comp.theta_1"], ["Comp.delay_steps"], ["Comp.delay_s"]]
    assert vf.estimate_panels(res.test, max_panels=2) == panels[:2]
    fig = vf.estimates_figure(res.test)
    assert fig.axes[2].get_ylabel() == "identified loop delay\n[s, model scale]"  # the unit on its own line


def test_force_closeup_is_centred_on_the_largest_ec_error(result):
    lo, hi = vf.closeup_window(result, 4.0)
    assert hi - lo == pytest.approx(4.0)
    t, ec = result.test["Time_[s]"], result.test["Ec_[-]"]
    k0 = vf._skip_rows(result)
    t_worst = t[k0 + np.argmax(np.abs(ec[k0:] - 1))]
    assert lo <= t_worst <= hi
    fig = vf.forces_figure(result)
    a = fig.axes[0]
    sel = (t >= lo) & (t <= hi)
    np.testing.assert_array_equal(a.lines[2].get_ydata(), result.test["FMeas_[N]"][sel])
    assert a.get_ylabel() == "actuator force [N] (model scale)" and "(model scale)" in a.get_xlabel()
    np.testing.assert_allclose(fig.axes[1].lines[0].get_ydata(), (ec[k0:] - 1) * 100)


def test_skip_rows_follow_the_metrics_transient(result):
    # 20 s full scale = 20 / (0.01 sqrt(90)) = 21.08 exchanges -> the first row at or after it
    k0 = vf._skip_rows(result)
    tf = result.reference["TimeFull_[s]"]
    assert tf[k0] >= tf[0] + 20.0 > tf[k0 - 1]


def test_bad_records_are_refused(result):
    short = _stopped(synthetic_result(300, skip_full_s=5.0), 1)
    with pytest.raises(ValueError, match="at least 2"):
        vf.thrust_figure(short)
    res = synthetic_result(300, skip_full_s=5.0)
    del res.test.channels["FCmd_[N]"]
    with pytest.raises(ValueError, match="FCmd"):
        vf.forces_figure(res)
    with pytest.raises(ValueError, match="width_model_s"):
        vf.closeup_window(result, 0.0)


def _stopped(res, n):
    """The result with its test cut to the first ``n`` rows, as a test stopped by the safety interlock."""
    res.test.channels = {k: v[:n] for k, v in res.test.channels.items()}
    res.test.arrays = {k: v[:n] for k, v in res.test.arrays.items()}
    res.test.status = f"stopped at t = {res.test['Time_[s]'][-1]:.3f} s (model): force tracking error"
    return res


def test_a_test_stopped_early_still_gets_its_figures(tmp_path):
    # 12 exchanges recorded: fewer than the 16 a PSD needs (and than the 21 rows of the 20 s transient)
    res = _stopped(synthetic_result(600), 12)
    paths = vf.write_run_figures(res, tmp_path, dpi=50)
    assert {"forces", "thrust", "thrust_psd", "tower_top"} <= set(paths)
    fig = vf.thrust_psd_figure(res)
    labels = [ln.get_label() for ln in fig.axes[0].lines]
    assert any("too short for a PSD (12 samples)" in lab for lab in labels)
    assert "stopped at t =" in vf.thrust_figure(res).axes[0].get_title()
    # each record over its own length: the reference whole, the test up to where it stopped
    a = vf.tower_top_figure(res).axes[0]
    assert len(a.lines[0].get_ydata()) == 600 and len(a.lines[1].get_ydata()) == 12
    # too short for the transient skip: the close-up searches the whole (short) record
    assert vf._skip_rows(res, res.test) == 0
