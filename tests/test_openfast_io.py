"""OpenFAST output files of a run (.outb binary, .out text): read back with weio (the reader pyDatView uses),
OpenFAST's channel names and units, the same values, and bad records refused."""

import numpy as np
import pytest
from weio.fast_output_file import FASTOutputFile

from rthm_mj.openfast_io import openfast_channel, write_out, write_outb
from rthm_mj.result import CHANNELS, RunRecord


def _record(n=257, seed=0):
    rng = np.random.default_rng(seed)
    dt_model = 0.01
    # magnitudes from 1e-6 to 1e6, some with a large offset against their spread (the hard case of int16 packing)
    ch = {name: rng.normal(size=n) * 10.0 ** rng.integers(-6, 6) + rng.choice([0.0, 1e3]) for name in CHANNELS}
    ch["Ec_[-]"] = np.full(n, 1.0)  # a constant channel
    ch["Time_[s]"] = dt_model * np.arange(1, n + 1)
    ch["TimeFull_[s]"] = ch["Time_[s]"] * np.sqrt(90.0)
    ch["Comp.theta_0"] = rng.normal(size=n)  # compensator estimates stay in the TSV
    return RunRecord(ch, {"run": "test", "compensator": "adaptive", "tower": "design"})


def test_openfast_names_and_units():
    assert openfast_channel("RotThrust_[kN]") == ("RotThrust", "kN")
    assert openfast_channel("TimeFull_[s]") == ("Time", "s")
    assert openfast_channel("Time_[s]") == ("MdlTime", "s")
    assert openfast_channel("MdlTTAccFA_[m/s^2]") == ("MdlTTAccFA", "m/s^2")
    with pytest.raises(ValueError, match="Name_\\[unit\\]"):
        openfast_channel("RotThrust")


def _tolerance(ext, x):
    # .outb: OpenFAST's int16 packing, rounding <= (max - min) / 131066 = 7.6e-6 of the range (1e-5 asked), or
    # max|x| / 2^23 = 1.2e-7 of the level where the spread is tiny against it (openfast_io.int16_packing);
    # .out: 10 significant digits, 5e-10 of each value
    if ext == ".outb":
        return 1e-5 * np.ptp(x) + 1.2e-7 * np.max(np.abs(x))
    return 1e-9 * np.abs(x)


@pytest.mark.parametrize("ext, writer", [(".outb", write_outb), (".out", write_out)])
def test_written_file_reads_back_in_weio(tmp_path, ext, writer):
    rec = _record()
    path = writer(rec, tmp_path / f"test{ext}", "load case LC2")
    df = FASTOutputFile(str(path)).toDataFrame()
    expected = ["Time_[s]"] + [
        "{}_[{}]".format(*openfast_channel(c)) for c in CHANNELS if c != "TimeFull_[s]" and not c.startswith("Comp.")
    ]
    assert list(df.columns) == expected
    for col, ours in zip(expected, ["TimeFull_[s]"] + [c for c in CHANNELS if c != "TimeFull_[s]"], strict=True):
        got = df[col].to_numpy()
        if col == "Time_[s]":  # rebuilt from its first value and step: round-off only
            np.testing.assert_allclose(got, rec[ours], rtol=1e-9)
            continue
        assert np.all(np.abs(got - rec[ours]) <= _tolerance(ext, rec[ours])), col


def test_description_says_what_the_file_holds(tmp_path):
    f = FASTOutputFile(str(write_outb(_record(), tmp_path / "a.outb", "load case LC3")))
    assert "load case LC3" in f.description and "compensator adaptive" in f.description
    assert "full scale" in f.description


def test_non_uniform_time_is_refused(tmp_path):
    rec = _record()
    rec.channels["TimeFull_[s]"] = rec["TimeFull_[s]"].copy()
    rec.channels["TimeFull_[s]"][5] += 1e-3
    with pytest.raises(ValueError, match="not uniform"):
        write_outb(rec, tmp_path / "bad.outb")


def test_a_run_clocks_round_off_is_uniform_time(tmp_path):
    # the loop's time is MuJoCo's clock (the 0.5 ms physics step added 20 times an exchange) times sqrt(90): over
    # a 380 s run (4006 exchanges) it drifts ~3e-10 s from t0 + i dt, which .outb's (t0, dt) must still take
    rec = _record(n=4006)
    t, clock = np.empty(4006), 0.0
    for i in range(4006):
        for _ in range(20):
            clock += 0.0005
        t[i] = clock
    rec.channels["Time_[s]"] = t
    rec.channels["TimeFull_[s]"] = t * np.sqrt(90.0)
    df = FASTOutputFile(str(write_outb(rec, tmp_path / "run.outb"))).toDataFrame()
    np.testing.assert_allclose(df["Time_[s]"].to_numpy(), rec["TimeFull_[s]"], rtol=1e-9)
