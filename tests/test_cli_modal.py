"""``rthm modal`` and ``rthm model``: the JSON keys and values, the written MJCF, and one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from rthm_mj.cli import main
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.params import LoadingParams, TowerParams

KEYS = (
    "f1_fa_hz",
    "f2_fa_hz",
    "f1_ss_hz",
    "zeta1",
    "mass_kg",
    "com_z_m",
    "free_decay_f1_hz",
    "free_decay_zeta1",
    "f1_fa_attached_hz",
)


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_modal_json_defaults(capsys):
    rep = _json(capsys, ["modal", "--json"])
    assert set(KEYS) <= set(rep)
    # the tolerances: f1 0.5 % (both methods), damping 5 %, mass and centre of mass 1 % (Tables 3-4)
    for k in ("f1_fa_hz", "f1_ss_hz", "free_decay_f1_hz"):
        assert rep[k] == pytest.approx(3.15, rel=0.005)
    for k in ("zeta1", "free_decay_zeta1"):
        assert rep[k] == pytest.approx(0.01, rel=0.05)
    assert rep["mass_kg"] == pytest.approx(1.131, rel=0.01)
    assert rep["com_z_m"] == pytest.approx(0.884, rel=0.01)
    assert rep["f1_fa_hz"] < rep["f2_fa_hz"]
    assert rep["f1_fa_attached_hz"] < rep["f1_fa_hz"]  # the rod's mass rides on the top
    assert rep["loop_delay_exchange_2hz_ms"] == pytest.approx(22.0, abs=0.5)  # paper Fig. 2: ~22 ms
    assert rep["loop_delay_2hz_ms"] == pytest.approx(16.0, abs=0.1)  # 10 ms transport + 5.97 ms lag + mechanics


def test_modal_json_options(capsys):
    rep = _json(capsys, ["modal", "--json", "--segments", "5", "--target-hz", "3.28", "--damping", "0.02"])
    assert rep["segments"] == 5
    assert rep["f1_fa_hz"] == pytest.approx(3.28, rel=0.005)
    assert rep["free_decay_f1_hz"] == pytest.approx(3.28, rel=0.005)
    assert rep["zeta1"] == pytest.approx(0.02, rel=0.05)
    assert rep["free_decay_zeta1"] == pytest.approx(0.02, rel=0.05)


def test_modal_table(capsys):
    assert main(["modal", "--segments", "5"]) == 0
    out = capsys.readouterr().out
    assert "first fore-aft frequency" in out and "Hz" in out and "total mass" in out


@pytest.mark.parametrize("tower_only", [False, True])
def test_model_writes_the_exact_tuned_mjcf(capsys, tmp_path, tower_only):
    out = tmp_path / "tower.xml"
    argv = ["model", "--out", str(out), "--segments", "6", "--target-hz", "3.28"]
    argv += ["--tower-only"] if tower_only else []
    assert main(argv) == 0
    assert "wrote" in capsys.readouterr().out
    tm = build_tower(TowerParams(segments=6, target_f1_hz=3.28), None if tower_only else LoadingParams())
    assert out.read_text() == tm.xml
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nu == (0 if tower_only else 1) and m.njnt == 12 + (0 if tower_only else 1)


BAD = [
    (["modal", "--segments", "-1"], "--segments must be in [2, 100]"),
    (["modal", "--segments", "0"], "--segments must be in [2, 100]"),
    (["modal", "--segments", "ten"], "--segments must be a int"),
    (["modal", "--target-hz", "0"], "target frequency (Hz) must be in [0.5, 20.0]"),
    (["modal", "--damping", "1"], "damping ratio must be in [0.0, 1.0)"),
    (["modal", "--damping", "-0.1"], "damping ratio must be in [0.0, 1.0)"),
    (["model", "--out", "x.xml", "--segments", "-3"], "--segments"),
    (["model"], "--out"),
]


@pytest.mark.parametrize("argv, message", BAD)
def test_bad_arguments_give_one_error_line(capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1 and message in errors[0]
    assert "Traceback" not in err


def test_missing_model_file_is_one_error_line(capsys, monkeypatch):
    import rthm_mj.tower.mjcf as mjcf
    from rthm_mj.tower.tune import tune_tower

    tune_tower.cache_clear()
    monkeypatch.setattr(mjcf, "SKELETON", "no_such_tower.xml")
    assert main(["modal", "--segments", "3"]) == 4  # a file of the installation missing: not bad input of the user
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "model file not found" in err[0] and "no_such_tower.xml" in err[0]
    tune_tower.cache_clear()


def test_model_output_folder_must_exist(capsys, tmp_path):
    assert main(["model", "--out", str(tmp_path / "nope" / "t.xml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]


def test_bad_argument_in_a_subprocess():
    # the installed console script when it is next to this interpreter, else the same entry point via -c
    script = Path(sys.executable).with_name("rthm")
    entry = "import sys; from rthm_mj.cli import main; sys.exit(main())"
    cmd = [str(script)] if script.exists() else [sys.executable, "-c", entry]
    r = subprocess.run(cmd + ["modal", "--target-hz", "0"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert "target frequency (Hz) must be in [0.5, 20.0], got 0" in r.stderr
