"""Issue #10 leftovers found by the stress benchmark: non-finite compensator estimates in the record, a failure
after computing started read as bad input, one exit-code mapping for every command."""

import ast
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_hybrid_loop import FakePhysical, FakeRotor

import rthm_mj.cli as cli
from rthm_mj.cli import SUBCOMMANDS, main
from rthm_mj.compensation.adaptive import NOISE_GAIN_CEILING, PaperAdaptiveCompensator
from rthm_mj.errors import ConfigError, Interrupted, RunFailedError, computing
from rthm_mj.exitcodes import (
    BAD_INPUT,
    CODE_OF_OUTCOME,
    INTERRUPTED,
    OK,
    OUTCOME,
    RUNTIME_FAILURE,
    SAFETY_STOP,
    code_for_exception,
    outcome_of_status,
)
from rthm_mj.hybrid import run_loop
from rthm_mj.loadcases import load_case
from rthm_mj.scaling import FROUDE_90
from rthm_mj.setup_phase import check_compensator


# ------------------------------------------------------------------ 1. estimate channels are finite or left out
class _OddEstimates:
    """Passes the desired force through; logs a finite estimate, one that turns NaN, one that is inf from the
    start, and one that appears only later."""

    name = "odd"

    def __init__(self):
        self.k = 0

    def reset(self):
        pass

    def command(self, desired_next, measured):
        self.k += 1
        return desired_next

    @property
    def estimates(self):
        out = {"fine": float(self.k), "turns_nan": math.nan if self.k > 3 else 1.0, "gain": math.inf}
        if self.k > 2:
            out["late"] = 2.0
        return out


def test_a_non_finite_estimate_never_reaches_the_record_and_is_named():
    with pytest.warns(UserWarning, match="left out of the record"):
        rec = run_loop(FakePhysical(), FakeRotor(), 6, scale=FROUDE_90, compensator=_OddEstimates())
    assert rec.status == "completed" and rec.n == 6
    np.testing.assert_array_equal(rec["Comp.fine"], np.arange(1, 7))
    assert "Comp.turns_nan" not in rec.channels and "Comp.gain" not in rec.channels
    assert all(np.all(np.isfinite(v)) for k, v in rec.channels.items() if k.startswith("Comp."))
    left = rec.meta["estimates_left_out"]
    assert set(left) == {"Comp.turns_nan", "Comp.gain", "Comp.late"}
    assert left["Comp.turns_nan"]["exchanges"] == 3 and left["Comp.turns_nan"]["first_t_s"] == pytest.approx(0.04)
    assert left["Comp.gain"]["exchanges"] == 6 and left["Comp.gain"]["value"] == "inf"
    assert left["Comp.late"]["reason"] == "appeared after the first exchange"


def test_adaptive_paper_noise_gain_is_defined_for_an_unstable_recursion():
    """The stress benchmark's case 199: the literal method's start gives C(z) = 1 - 2.006 z^-1 + 1.169 z^-2
    (|z| = sqrt(1.169) = 1.081): the noise gain over 512 samples is ~1.081^512 ~ 1e17, reported at the ceiling,
    never inf; a stable recursion keeps its gain (here the pure-delay start, gain = 1 exactly: one tap of 1)."""
    comp = PaperAdaptiveCompensator(0.01, 0.02)
    assert comp.estimates["noise_gain"] == pytest.approx(1.0, abs=1e-12)
    comp = PaperAdaptiveCompensator(0.01, 0.02)
    comp._rls.theta[:] = [2.00649086, -1.16892655, 0.5397406, -1.31739584, 0.93759017]
    comp._ng_at = None
    assert comp.estimates["noise_gain"] == NOISE_GAIN_CEILING
    assert all(math.isfinite(v) for v in comp.estimates.values())


# ------------------------------------------------------------------ 2. after computing started: exit 4, kept
def test_compensator_parameters_are_checked_before_computing():
    check_compensator(load_case(2).replace(compensator="preview-inverse"))  # valid: passes without a record
    for comp, params in (("adaptive", {"forgetting": 1.5}), ("preview-inverse", {"taps": 3}), ("atsc", {"window": 2})):
        with pytest.raises(ConfigError, match=rf"\[compensator\] {comp}"):
            check_compensator(load_case(2).replace(compensator=comp, compensator_params=params))


def test_a_failure_after_the_identification_is_a_runtime_failure_with_what_was_computed(tmp_path, monkeypatch, capsys):
    """The stress benchmark's preview-inverse cases: a fit refused after the identification (injected here) was
    exit 2 'bad input' with nothing written; it is exit 4 with the identification and the reason kept."""
    import rthm_mj.virtual_test as vt

    def refuse(cfg, ident):
        raise ValueError("the loading-system model fitted to the identification record is unstable (injected)")

    monkeypatch.setattr(vt, "make_compensator", refuse)
    out = tmp_path / "run"
    rc = main(["run", "--lc", "2", "--duration", "12", "--no-oracle", "--out", str(out), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert rc == RUNTIME_FAILURE == summary["exit_code"]
    assert summary["status"].startswith("failed after the identification") and "(injected)" in summary["status"]
    marker = json.loads((out / "complete.json").read_text())
    assert "identification.npz" in marker["files"] and marker["status"] == summary["status"]
    with np.load(out / "identification.npz") as ident:
        assert ident["command_N"].size > 100 and ident["prbs_command_N"].size > 100  # preview-inverse: PRBS too
    assert json.loads((out / "metrics.json").read_text())["loop_delay_ms"] > 0


def test_bad_compensator_parameters_stay_bad_input_with_nothing_written(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('duration_full_s = 12\n[compensator]\nname = "adaptive"\nforgetting = 1.5\n')
    out = tmp_path / "run"
    assert main(["run", "--config", str(cfg), "--out", str(out), "--json"]) == BAD_INPUT
    assert "forgetting" in json.loads(capsys.readouterr().out)["error"]
    assert not (out / "test.tsv").exists()


def test_computing_turns_late_bad_input_into_a_runtime_failure():
    for exc in (ConfigError("x"), ValueError("x"), FileNotFoundError("x")):
        with pytest.raises(RunFailedError) as info, computing():
            raise exc
        assert info.value.__cause__ is exc and code_for_exception(info.value) == RUNTIME_FAILURE
    for exc in (Interrupted(), RuntimeError("x"), RunFailedError("x")):  # pass unchanged
        with pytest.raises(type(exc)), computing():
            raise exc


# ------------------------------------------------------------------ 3. one exit-code mapping
def test_the_one_mapping():
    assert code_for_exception(KeyboardInterrupt()) == INTERRUPTED
    assert code_for_exception(ConfigError("x")) == BAD_INPUT
    assert code_for_exception(ConfigError("x"), computing=True) == RUNTIME_FAILURE
    assert code_for_exception(ValueError("x")) == BAD_INPUT
    assert code_for_exception(PermissionError("x"), computing=True) == RUNTIME_FAILURE
    assert code_for_exception(RuntimeError("x")) == RUNTIME_FAILURE
    assert code_for_exception(Interrupted()) == INTERRUPTED
    assert {c: CODE_OF_OUTCOME[o] for c, o in OUTCOME.items()} == {c: c for c in OUTCOME}
    assert outcome_of_status("completed") == "ok" and outcome_of_status("stopped at t = 1 s: x") == "stopped"
    assert outcome_of_status("failed at t = 1 s: x") == outcome_of_status("interrupted at t = 1 s") == "failed"


#: a minimal valid command line per sub-command (its function is replaced: nothing runs)
ARGV = {
    "run": ["run"],
    "table": ["table"],
    "identify": ["identify"],
    "study": ["study", "interlock"],
    "sweep": ["sweep", "--out", "OUT"],
    "stability": ["stability"],
    "robustness": ["robustness", "--out", "OUT"],
    "modal": ["modal"],
    "model": ["model", "--out", "OUT"],
    "bem": ["bem", "--wind", "8", "--rpm", "9", "--pitch", "0"],
    "wind": ["wind", "--info", "OUT"],
    "lab": ["lab", "emulate"],
    "benchmark": ["benchmark", "rths"],
    "fit_actuator": ["fit-actuator", "OUT"],
}


def test_every_subcommand_is_covered_here():
    assert set(ARGV) == set(SUBCOMMANDS)


@pytest.mark.parametrize("name", SUBCOMMANDS)
@pytest.mark.parametrize(
    "exc",
    [
        ConfigError("bad field"),
        ValueError("bad value"),
        RunFailedError("late"),
        RuntimeError("ours"),
        KeyboardInterrupt(),
        "late-config",
    ],
    ids=["config", "value", "runfailed", "runtime", "interrupt", "late-config"],
)
def test_every_subcommand_routes_its_errors_through_the_one_mapping(name, exc, tmp_path, monkeypatch, capsys):
    """Each sub-command's function raising each kind of error (or, 'late-config', a ConfigError inside
    ``computing``) exits with ``code_for_exception``'s code and, with --json, prints that code."""
    argv = [str(tmp_path / "x") if a == "OUT" else a for a in ARGV[name]]

    def boom(_args):
        if exc == "late-config":
            with computing():
                raise ConfigError("found late")
        raise exc

    real = cli.build_parser

    def parser_with_boom():
        p = real()
        for action in p._subparsers._group_actions:
            for sub in action.choices.values():
                _replace_func(sub, boom)
        return p

    monkeypatch.setattr(cli, "build_parser", parser_with_boom)
    want = RUNTIME_FAILURE if exc == "late-config" else code_for_exception(exc)
    assert main([*argv, "--json"] if _takes_json(real(), argv) else argv) == want
    out, err = capsys.readouterr()
    assert "Traceback" not in err and f"rthm {argv[0]}" in err
    if _takes_json(real(), argv):
        assert json.loads(out.strip().splitlines()[-1])["exit_code"] == want


def _replace_func(parser, func):
    if parser.get_default("func") is not None:
        parser.set_defaults(func=func)
    for action in getattr(parser, "_subparsers", None) and parser._subparsers._group_actions or ():
        for sub in action.choices.values():
            _replace_func(sub, func)


def _takes_json(parser, argv) -> bool:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            parser.parse_args([*argv, "--json"])
    except SystemExit:
        return False
    return True


def test_commands_return_codes_of_the_convention_only():
    """No command function returns a bare exit code other than 0: codes come from rthm_mj.exitcodes."""
    for path in sorted(Path(cli.__file__).parent.glob("*.py")):
        tree = ast.parse(path.read_text())
        commands = {
            kw.value.id
            for node in ast.walk(tree)
            if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "set_defaults"
            for kw in node.keywords
            if kw.arg == "func" and isinstance(kw.value, ast.Name)
        }
        for fn in ast.walk(tree):
            if not (isinstance(fn, ast.FunctionDef) and fn.name in commands):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Return) and node.value is not None:
                    branches = (
                        [node.value.body, node.value.orelse] if isinstance(node.value, ast.IfExp) else [node.value]
                    )
                    for b in branches:
                        if isinstance(b, ast.Constant) and isinstance(b.value, int):
                            assert b.value == 0, f"{path.name}:{node.lineno} {fn.name} returns the bare code {b.value}"


def test_benchmark_exit_code_follows_the_convention(monkeypatch, capsys):
    import rthm_mj.scenarios.rths.study as study

    def one(case, name, **kw):
        row = {"controller": name, "completed": name == "sample", "case": case}
        if name != "sample":
            row["stopped"] = "diverged at t = 1.000 s (injected)"
        return None, row

    monkeypatch.setattr(study, "run_one", one)
    monkeypatch.setattr(study, "compare_published", lambda row, case: {"published": {}})
    monkeypatch.setattr("rthm_mj.scenarios.rths.controllers.identify_loop", lambda seed: None)
    assert main(["benchmark", "rths", "--controller", "none", "--duration", "1", "--json"]) == SAFETY_STOP
    capsys.readouterr()
    assert OK == 0


# ------------------------------------------------------------------ 4. interlock calibration
def _limits_only(which: str, value: float):
    from rthm_mj.hybrid import SafetyLimits

    off = {f: math.inf for f in ("tracking_limit_N", "error_rms_limit_N", "oscillation_limit_N")}
    off[which] = value
    return SafetyLimits(**off)


def test_interlock_statistics_are_the_monitors_own_trip_levels():
    """Each statistic is the level at which the monitor itself (replayed) starts to trip: just below it trips,
    just above it does not (a random error with a burst and a ringing episode)."""
    from rthm_mj.hybrid import SafetyLimits
    from rthm_mj.studies.interlock import replay, statistics

    rng = np.random.default_rng(4)
    n, dt = 800, 0.01
    f_des = np.sin(np.arange(n) * 0.05)
    err = 0.05 * rng.standard_normal(n)
    err[300:330] += 0.7  # a sustained burst (0.3 s)
    err[500:560] += 0.6 * np.sign(np.sin(np.arange(60) * 1.3))  # ringing
    stats = statistics(f_des + err, f_des, SafetyLimits(), dt)
    for stat, field in (
        ("sustained_N", "tracking_limit_N"),
        ("rms_N", "error_rms_limit_N"),
        ("oscillation_N", "oscillation_limit_N"),
    ):
        level = stats[stat]
        assert level > 0.1
        assert replay(f_des + err, f_des, _limits_only(field, level * 0.99), dt) is not None, stat
        assert replay(f_des + err, f_des, _limits_only(field, level * 1.01), dt) is None, stat


def test_interlock_study_tells_a_tracking_run_from_a_diverging_one():
    """LC2 at 12 s: ``none`` tracks and the configured monitor leaves it alone; the issue's ``q = 100`` does not
    track (its command reaches the actuator limit) and is stopped within half a second (model time)."""
    from rthm_mj.hybrid import SafetyLimits
    from rthm_mj.studies.interlock import divergent_cases, grid_cases, run_study, summarise

    cases = grid_cases((2,), ("none",), (1,), (1.0,), 12.0, ("rig",)) + divergent_cases(12.0)[:1]
    rows = run_study(cases)
    ok, bad = rows
    assert ok["tracks"] and ok["trip_t_s"] is None
    assert not bad["tracks"] and bad["trip_t_s"] is not None and bad["trip_t_s"] < 0.5
    s = summarise(rows, SafetyLimits())
    assert s["false_trips"] == 0 and s["missed"] == 0
    assert all(m["false_trip_margin"] > 1 for m in s["margins"].values())


@pytest.mark.parametrize(
    "argv",
    [
        ["benchmark", "rths", "--duration", "1"],
        ["study", "interlock", "--lc", "2", "--compensator", "none", "--seeds", "1", "--noise", "1"],
        ["fit-actuator", "RECORD"],
    ],
)
def test_more_outputs_are_checked_before_computing(tmp_path, monkeypatch, capsys, argv):
    """Issue case 4 for the commands added since: a bad --out is refused (exit 2) before anything runs."""
    import rthm_mj.scenarios.rths.study as rths
    import rthm_mj.studies.interlock as il

    for mod, name in ((rths, "run_one"), (il, "run_study")):
        monkeypatch.setattr(mod, name, lambda *a, **k: pytest.fail("computed although --out was bad"))
    record = tmp_path / "r.csv"
    record.write_text("time,command,measured\n" + "".join(f"{k * 0.01},{k % 3},{k % 3}\n" for k in range(400)))
    argv = [str(record) if a == "RECORD" else a for a in argv]
    assert main([*argv, "--out", "/dev/full"]) == BAD_INPUT
    err = capsys.readouterr().err
    assert "--out" in err and "Traceback" not in err


@pytest.mark.slow
def test_interlock_defaults_against_the_full_calibration(tmp_path, capsys):
    """The full `rthm study interlock` (284 free runs, ~7 min on 2 cores): the defaults never trip a run that
    tracks (margin >= 1.25 on each threshold: their reason in hybrid.SafetyLimits), and stop every runaway
    before or at its hard limit, except the slow aeroelastic growth of `none` at 200 ms, whose force error
    (0.12 N) no force-tracking interlock can tell from a tracking run's (README)."""
    out = tmp_path / "interlock.json"
    assert main(["study", "interlock", "--workers", "2", "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["false_trips"] == 0 and s["tracking_runs"] >= 190
    assert all(m["false_trip_margin"] >= 1.25 for m in s["margins"].values())
    rows = json.loads(out.read_text())["rows"]
    missed = [
        r["name"] for r in rows if r["kind"] == "runaway" and r["trip_t_s"] is None and r["hard_stop_t_s"] is None
    ]
    assert missed == ["LC2 none, 200 ms delay"]
    assert s["runaway_detection_max_s"] < 1.0
    assert s["min_lead_over_hard_stop_s"] > 0.1
