"""The distribution installs every package and its data (a non-editable install keeps only what is listed)."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_import_package_is_listed_in_pyproject():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for top in ("rthm_mj", "aero", "compensation", "viz")
        for p in (ROOT / top).rglob("__init__.py")
    }
    assert found - listed == set(), f"packages missing from pyproject.toml: {sorted(found - listed)}"
    assert cfg["package-dir"]["rthm_mj.models"] == "models"


def test_package_data_is_found():
    from rthm_mj.paths import model_file

    assert model_file("tower.xml").is_file()
    import aero

    data = Path(aero.__file__).parent / "data" / "nrel5mw"
    assert (data / "NRELOffshrBsline5MW_AeroDyn_blade.dat").is_file()
    assert len(list((data / "Airfoils").glob("*.dat"))) == 8
