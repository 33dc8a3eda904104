"""``rthm run --workers 2``: the oracle bound computed in a second process beside the test gives the same
numbers as in one process; the default keeps short runs in one process; the second process is ended when the
test cannot use it."""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rthm_mj.cli import main
from rthm_mj.cli.oracle_beside import BESIDE_MIN_DURATION_S, oracle_beside
from rthm_mj.loadcases import load_case


def _summary(capsys, argv) -> dict:
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("wall_s", "timing"):
        d.pop(k)
    return d


def test_the_oracle_beside_the_test_is_the_same(capsys):
    argv = ["run", "--lc", "2", "--duration", "40", "--json"]
    one = _summary(capsys, [*argv, "--workers", "1"])
    two = _summary(capsys, [*argv, "--workers", "2"])
    assert two["oracle"]["passes"] == 2 and two["oracle"]["start"] == "reference"
    assert two == one


def _args(workers=None, no_oracle=False):
    return argparse.Namespace(workers=workers, no_oracle=no_oracle)


def test_default_is_one_process_for_a_short_run_and_with_no_oracle():
    assert oracle_beside(_args(), load_case(2, duration_full_s=BESIDE_MIN_DURATION_S - 1)) is None
    assert oracle_beside(_args(2, no_oracle=True), load_case(2)) is None
    assert oracle_beside(_args(1), load_case(2)) is None


def test_an_oracle_that_starts_from_the_test_stays_in_this_process():
    cfg = load_case(2).replace(tower="as-built", reference_tower="design")
    assert oracle_beside(_args(2), cfg) is None


def test_abandon_ends_the_second_process():
    beside = oracle_beside(_args(2), load_case(2))
    assert beside is not None
    deadline = time.monotonic() + 60
    while not beside._pool._processes and time.monotonic() < deadline:  # spawned on demand
        time.sleep(0.05)
    pids = [p.pid for p in beside._pool._processes.values()]
    assert pids
    beside.abandon()
    deadline = time.monotonic() + 10  # the pool's own thread reaps the process: look at the pid, not the handle
    while any(_alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in pids)


@pytest.mark.parametrize("value", ["0", "x"])
def test_bad_workers_is_refused(capsys, value):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--workers", value])
    assert exc.value.code == 2
    assert "--workers" in capsys.readouterr().err


def _children(pid: int) -> set[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return set()
    return {int(c) for c in text.split()}


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_run_and_its_second_process(tmp_path, sig):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rthm_mj.cli", "run", "--lc", "2", "--workers", "2", "--out", str(out), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as in a terminal, not a background job
    )
    try:
        seen: set[int] = set()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:  # the second process (past the tracker) is up
            seen |= _children(proc.pid)
            if len(seen) >= 2:
                break
            time.sleep(0.05)
        time.sleep(2.0)  # into the computation
        proc.send_signal(sig)
        rc = proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 130, proc.stderr.read()
    time.sleep(0.5)
    assert len(seen) >= 2 and not any(_alive(p) for p in seen), "the second process outlived the run"
    summary = json.loads(proc.stdout.read())
    assert summary["exit_code"] == 130
    assert "oracle" not in summary  # stopped: no oracle computed after the signal
    if (out / "complete.json").exists():  # the record so far, where the test had begun
        assert json.loads((out / "complete.json").read_text())["status"].startswith("interrupted")
