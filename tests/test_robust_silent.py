"""No silent wrong results (issue #10 cases 6-10): the safety monitor catches oscillating divergence and error
energy; sweep axes that contradict the base are refused; one sweep per folder; failures and safety stops are
counted; a .bts file for another hub height is refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from robust_cases import short_config, short_toml
from robust_cases import stopping_run as _run

from rthm_mj import sweep as sw
from rthm_mj.aero.wind import WindField, write_bts
from rthm_mj.cli import main
from rthm_mj.config import TestConfig
from rthm_mj.config_load import load_config
from rthm_mj.errors import ConfigError, RthmError
from rthm_mj.hybrid import SafetyLimits, SafetyMonitor
from rthm_mj.virtual_test import _limits, make_wind

DT = 0.01


def _feed(monitor, errors, desired=1.0):
    for k, e in enumerate(errors):
        reason = monitor.update(desired + e, desired)
        if reason:
            return k, reason
    return None, None


# ------------------------------------------------------------------ case 6: oscillating divergence, error energy
def test_normal_tracking_never_trips():
    rng = np.random.default_rng(0)
    k, reason = _feed(SafetyMonitor(SafetyLimits(), DT), 0.03 * rng.standard_normal(20000))  # LC2-like error
    assert reason is None


def test_an_oscillating_error_that_never_stays_off_track_is_caught():
    # 0.7 N at 2.5 Hz (40 exchanges a period): beyond 0.5 N for only ~10 exchanges in a row each half period
    # (the sustained interlock alone missed it), but its peaks beyond 0.6 N change sign every 20 exchanges: the
    # 4th sign change comes at ~0.9 s, before the first full RMS window (1 s)
    errors = 0.7 * np.sin(2 * np.pi * (np.arange(1000) + 0.5) / 40)
    k, reason = _feed(SafetyMonitor(SafetyLimits(), DT), errors)
    assert reason is not None and "oscillating" in reason and 80 <= k < 99


def test_error_energy_over_the_window_is_caught():
    # 0.35 N alternating every exchange: below the oscillation (0.6 N) and tracking (0.5 N) limits, RMS 0.35 N >
    # 0.3 N over 1 s
    errors = 0.35 * (-1.0) ** np.arange(1000)
    k, reason = _feed(SafetyMonitor(SafetyLimits(), DT), errors)
    assert "RMS 0.350 N" in reason and "energy" in reason
    assert k == 99  # the first full 1 s window (100 exchanges)


def test_sustained_error_still_caught_and_thresholds_come_from_the_config():
    k, reason = _feed(SafetyMonitor(SafetyLimits(), DT), np.full(100, 0.6))
    assert "force tracking error" in reason and k == 19
    lim = _limits(TestConfig(error_rms_limit_N=0.1, error_window_s=0.5, oscillation_limit_N=0.3, oscillation_count=6))
    assert (lim.error_rms_limit_N, lim.error_window_s, lim.oscillation_limit_N, lim.oscillation_count) == (
        0.1,
        0.5,
        0.3,
        6,
    )
    with pytest.raises(ConfigError, match="oscillation_count"):
        TestConfig(oscillation_count=1)
    with pytest.raises(ConfigError, match="error_rms_limit_N"):
        TestConfig(error_rms_limit_N=0.0)


def test_q100_adaptive_is_stopped_and_exits_3(tmp_path, capsys):
    # The case: [compensator] q = 100 "completed" with thrust J1 289 %, exit 0. Its start-up error RMS is
    # ~0.5 N over the first second (desired peak ~1.1 N).
    cfg = short_toml(tmp_path / "q.toml", '[compensator]\nname = "adaptive"\nq = 100\n', identification_s=10.0)
    rc = main(["run", "--config", str(cfg), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 3 and s["status"].startswith("stopped") and ("RMS" in s["status"] or "oscillat" in s["status"])


# ------------------------------------------------------------------ case 7: axes contradicting the base
def test_bts_file_with_wind_axes_is_refused(tmp_path):
    base = TestConfig(duration_full_s=20.0, bts_file=str(tmp_path / "w.bts"))
    with pytest.raises(ConfigError, match="bts_file"):
        sw.SweepSpec(base=base, wind_mps=(8.0, 18.0))
    with pytest.raises(ConfigError, match="bts_file"):
        sw.SweepSpec(base=base, ti_percent=(5.0, 25.0))
    spec = sw.SweepSpec(base=base, compensators=("none", "adaptive"))  # the file gives the wind
    assert [r.run_id for r in spec.runs()] == ["bts_none_ddefault_s1", "bts_adaptive_ddefault_s1"]
    assert all(r.config(base).bts_file == base.bts_file for r in spec.runs())
    p = tmp_path / "s.toml"
    p.write_text(f'[sweep]\nwind_mps = [8, 18]\n[test]\nbts_file = "{tmp_path / "w.bts"}"\n')
    with pytest.raises(ConfigError, match="bts_file"):
        sw.spec_from_toml(p)


def test_a_field_set_in_the_base_and_as_an_axis_is_refused(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[sweep]\nwind_mps = [8, 18]\n[test]\nwind_mps = 11.4\n")
    with pytest.raises(ConfigError, match="wind_mps is set in \\[test\\] and swept"):
        sw.spec_from_toml(p)
    p.write_text("[test]\nwind_mps = 8\nseed = 4\n")  # no axis: the base's values are the sweep's
    assert [(r.wind_mps, r.seed) for r in sw.spec_from_toml(p).runs()] == [(8.0, 4)]


def test_bts_file_with_an_out_of_range_wind_is_refused(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('bts_file = "w.bts"\nwind_mps = 50\n')
    with pytest.raises(ConfigError, match="wind_mps"):
        load_config(p)


# ------------------------------------------------------------------ case 8: one sweep per folder
def _spec(**kw):
    args = dict(compensators=("none",), seeds=(1, 2), base=TestConfig(duration_full_s=20.0, metrics_skip_full_s=2.0))
    return sw.SweepSpec(**{**args, **kw})


def test_a_different_sweep_in_the_same_folder_is_refused(tmp_path):
    sw.run_sweep(_spec(), tmp_path, run_fn=_run, progress=False)
    stored = json.loads((tmp_path / sw.SPEC_FILE).read_text())
    assert stored["axes"]["seeds"] == [1, 2]
    with pytest.raises(ConfigError, match="different sweep.*seeds"):
        sw.run_sweep(_spec(seeds=(1, 3)), tmp_path, run_fn=_run, progress=False)
    assert sw.run_sweep(_spec(), tmp_path, run_fn=_run, progress=False).skipped == 2  # the same one resumes


def test_a_second_sweep_while_one_runs_is_refused(tmp_path):
    with sw.SweepLock(tmp_path), pytest.raises(RthmError, match="another sweep is running"):
        sw.run_sweep(_spec(), tmp_path, run_fn=_run, progress=False)
    sw.run_sweep(_spec(), tmp_path, run_fn=_run, progress=False)  # released: fine


# ------------------------------------------------------------------ case 9: counts and exit codes
def test_stopped_and_failed_runs_are_counted_and_set_the_exit_code(tmp_path, capsys):
    argv = ["sweep", "--out", str(tmp_path / "s"), "--seed", "1", "7", "--duration", "20", "--skip", "2"]
    argv += ["--run-fn", "robust_cases:stopping_run", "--quiet", "--no-figure", "--json"]
    assert main(argv) == 3  # seed 7: stopped by a safety limit, record kept
    s = json.loads(capsys.readouterr().out)
    assert (s["ok"], s["stopped"], s["failed"], s["exit_code"]) == (1, 1, 0, 3)
    rows = {r["seed"]: r for r in sw.read_index(tmp_path / "s" / "index.csv")}
    assert rows[7]["status"] == "stopped" and rows[7]["test_status"].startswith("stopped")
    assert (tmp_path / "s" / "runs" / rows[7]["run_id"] / "test.tsv").is_file()
    # a failed run (status "failed ...", exit 4) in a second sweep, then resumed: still counted, still exit 4
    argv2 = [*argv[:2], str(tmp_path / "f"), "--seed", "1", "99", *argv[6:]]
    assert main(argv2) == 4
    capsys.readouterr()
    assert main(argv2) == 4  # resumed: nothing run now, the failure it holds still counts
    again = json.loads(capsys.readouterr().out)
    assert again["executed"] == 0 and again["failed"] == 1 and again["failed_now"] == 0


def test_a_malformed_run_file_is_run_again(tmp_path):
    spec = _spec(seeds=(1,))
    sw.run_sweep(spec, tmp_path, run_fn=_run, progress=False)
    run_file = tmp_path / "runs" / spec.runs()[0].run_id / sw.RUN_FILE
    run_file.write_text("[]")  # issue #10 case 13: a run.json holding [] gave a traceback
    rep = sw.run_sweep(spec, tmp_path, run_fn=_run, progress=False)
    assert rep.executed == 1 and json.loads(run_file.read_text())["status"] == "ok"


# ------------------------------------------------------------------ case 10: hub height of a .bts file
def test_bts_for_another_hub_height_is_refused(tmp_path):
    y = np.linspace(-72.5, 72.5, 13)
    z = 150.0 + np.linspace(-72.5, 72.5, 13)
    u = np.full((400, 13, 13), 11.4)
    write_bts(WindField(u, 0 * u, 0 * u, y, z, 0.05, 150.0, 11.4), tmp_path / "h150.bts")
    with pytest.raises(ConfigError, match="hub height of 150 m"):
        make_wind(short_config(bts_file=str(tmp_path / "h150.bts")))
