"""`rthm run`, `rthm table`: JSON keys, determinism, bad input, config files, outputs."""

import json

import numpy as np
import pytest
from weio.fast_output_file import FASTOutputFile

from rthm_mj.cli import main
from rthm_mj.openfast_io import openfast_channel
from rthm_mj.result import RunRecord


def _json(capsys, argv):
    rc = main(argv)
    out = json.loads(capsys.readouterr().out)
    return rc, out


def test_run_json_keys_and_determinism(capsys):
    argv = ["run", "--lc", "2", "--compensator", "none", "--duration", "40", "--json"]
    rc, a = _json(capsys, argv)
    assert rc == 0 and a["status"] == "completed"
    for obj in ("rot_thrust", "tower_top_displacement"):
        assert set(a[obj]) >= {"J1_percent", "J2_percent", "J3_percent", "sync_delay_ms"}
    assert {"loop_delay_ms", "wall_s", "model_time_s"} <= set(a)
    assert a["model_time_s"] == pytest.approx(40 / 90**0.5, abs=0.011)
    # compute time per exchange of the test loop: the parts fit inside the whole exchange
    t = a["timing"]
    assert {"exchange_median_ms", "exchange_p99_ms", "aero_step_median_us", "physics_exchange_median_us"} <= set(t)
    assert 0 < t["exchange_median_ms"] <= t["exchange_p99_ms"] <= t["exchange_max_ms"]
    assert 0 < t["aero_step_median_us"] + t["physics_exchange_median_us"] <= 1e3 * t["exchange_p99_ms"]
    assert t["real_time_factor"] == pytest.approx(a["model_time_s"] / t["loop_s"])
    # same configuration and seed -> identical metrics (wall time aside)
    _, b = _json(capsys, argv)
    for obj in ("rot_thrust", "tower_top_displacement"):
        assert a[obj] == b[obj]
    # another seed -> another wind -> other metrics
    _, c = _json(capsys, argv + ["--seed", "7"])
    assert c["rot_thrust"] != a["rot_thrust"]


def test_uncompensated_test_lags_the_reference(capsys):
    _, a = _json(capsys, ["run", "--lc", "1", "--compensator", "none", "--duration", "60", "--json"])
    # without compensation the measured force lags the reference by about the compensator delay tau
    # (identified loop delay minus one exchange step: ~12 ms); the closed loop moves it by a few ms
    assert 6.0 < a["rot_thrust"]["sync_delay_ms"] < 16.0
    assert a["loop_delay_ms"] == pytest.approx(22.0, abs=2.0)  # paper Fig. 2, with the default noise


def test_run_from_config_file_and_outputs(tmp_path, capsys):
    cfg = tmp_path / "case.toml"
    cfg.write_text('lc = 3\nduration_full_s = 30.0\nseed = 4\n[compensator]\nname = "poly2"\n')
    out = tmp_path / "out"
    rc, a = _json(capsys, ["run", "--config", str(cfg), "--out", str(out), "--json"])
    assert rc == 0
    assert a["load_case"] == "LC3" and a["compensator"] == "poly2" and a["config"]["pitch_control"] is False
    for name in ("test.tsv", "reference.tsv", "metrics.json", "thrust.png", "forces.png", "tower_top.png"):
        assert (out / name).is_file(), name
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["rot_thrust"] == a["rot_thrust"]
    # the OpenFAST files hold the TSV's channels under OpenFAST's names: .outb to 1e-5 of each channel's range
    # (OpenFAST's int16 packing), .out to 1e-8 relative (10 digits against the TSV's 9)
    tsv = RunRecord.read_tsv(out / "test.tsv")
    for ext, close in (
        (".outb", lambda x: 1e-5 * np.ptp(x) + 1.2e-7 * np.max(np.abs(x))),
        (".out", lambda x: 1e-8 * np.abs(x)),
    ):
        f = FASTOutputFile(str(out / f"test{ext}"))
        df = f.toDataFrame()
        if ext == ".outb":
            assert "load case LC3" in f.description and "compensator poly2" in f.description
        for ours in tsv.channels:
            if ours.startswith("Comp."):
                continue
            name, unit = openfast_channel(ours)
            x = tsv[ours]
            assert np.all(np.abs(df[f"{name}_[{unit}]"].to_numpy() - x) <= close(x) + 1e-12), (ext, ours)


@pytest.mark.parametrize(
    "argv, text",
    [
        (["run", "--lc", "7"], "--lc"),
        (["run", "--duration", "-5"], "--duration"),
        (["run", "--compensator", "magic"], "--compensator"),
    ],
)
def test_bad_arguments_exit_2(capsys, argv, text):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert text in capsys.readouterr().err


def test_bad_config_is_one_error_line(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("ti_percent = 150\n")
    assert main(["run", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ti_percent must be in" in err[0] and "Traceback" not in err[0]
    assert main(["run", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "config file not found" in capsys.readouterr().err


@pytest.mark.parametrize("no_oracle", [False, True])
def test_table_layout_with_paper_values(capsys, no_oracle):
    rc = main(["table", "--lc", "1", "--duration", "30"] + (["--no-oracle"] if no_oracle else []))
    assert rc == 0
    out = capsys.readouterr().out
    assert "rotor thrust" in out and "tower-top displacement" in out and "Test-Adaptive" in out
    assert "4.68" in out and "12.88" in out  # the paper's LC1 values printed beside ours
    assert "Test-PrevInv" in out  # our rows the paper does not have
    assert ("Oracle bound" in out) is not no_oracle


def test_run_streams_to_a_rerun_recording(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RERUN_TELEMETRY_ENABLED", "false")
    import numpy as np

    from rthm_mj.result import RunRecord
    from rthm_mj.viz.rerun_sink import locate
    from rthm_mj.viz.rrd_read import read_series

    rrd = tmp_path / "run.rrd"
    out = tmp_path / "out"
    rc, _ = _json(
        capsys,
        [
            "run",
            "--lc",
            "2",
            "--compensator",
            "none",
            "--duration",
            "20",
            "--rerun",
            "save",
            str(rrd),
            "--out",
            str(out),
            "--json",
        ],
    )
    assert rc == 0 and rrd.stat().st_size > 0
    test = RunRecord.read_tsv(out / "test.tsv")
    entity, k = locate("test", "FMeas_[N]", list(test.channels))
    t, v = read_series(rrd, entity, k)
    # the streamed load-cell force equals the written time series (the .tsv keeps 9 significant digits)
    np.testing.assert_allclose(v, test["FMeas_[N]"], rtol=1e-8)
    np.testing.assert_allclose(t, test["Time_[s]"], atol=1e-6)


def test_run_on_a_turbsim_file(tmp_path, capsys):
    """A load case from a TurbSim .bts file (relative to the config file); a file too short for the requested
    duration is a one-line error naming the field."""
    from rthm_mj.aero.wind import kaimal_field, write_bts

    field = kaimal_field(mean_mps=11.4, ti_percent=17.0, duration_s=40.0, dt_s=0.05, seed=3)
    write_bts(field, tmp_path / "w.bts")
    cfg = tmp_path / "c.toml"
    cfg.write_text('bts_file = "w.bts"\nduration_full_s = 30.0\nseed = 3\n[compensator]\nname = "none"\n')
    rc, a = _json(capsys, ["run", "--config", str(cfg), "--json"])
    assert rc == 0 and a["status"] == "completed" and a["config"]["bts_file"].endswith("w.bts")
    cfg.write_text('bts_file = "w.bts"\nduration_full_s = 60.0\n')
    assert main(["run", "--config", str(cfg)]) == 2  # the file holds 40 s: a clear error, not a crash
    assert "bts_file" in capsys.readouterr().err


def test_unknown_compensator_parameter_is_one_error_line(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text('duration_full_s = 20.0\n[compensator]\nname = "poly2"\nbogus = 1\n')
    assert main(["run", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "poly2" in err[0] and "bogus" in err[0]
