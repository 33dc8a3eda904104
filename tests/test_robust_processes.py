"""Processes and viewers (issue #10 cases 11-12 and the browser items): a viewer never blocks or loses a test;
SIGTERM/SIGINT on a sweep cancel pending runs and end the workers; ``--rerun serve`` prints a URL that opens the
recording, binds 127.0.0.1, picks a free port, and serves until SIGINT/SIGTERM with or without a terminal."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from robust_cases import PIDS_ENV, short_config, short_toml

from rthm_mj import sweep as sw
from rthm_mj.cli import main
from rthm_mj.config import TestConfig
from rthm_mj.hybrid import run_loop  # noqa: F401  (the loop under test, via run_test)
from rthm_mj.viz import rerun_server as srv
from rthm_mj.viz import rerun_sink as rs

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def no_telemetry(monkeypatch):
    monkeypatch.setenv("RERUN_TELEMETRY_ENABLED", "false")


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ------------------------------------------------------------------ case 11: unreachable viewers
def test_connect_to_an_unreachable_viewer_warns_and_the_test_goes_on(tmp_path, capsys):
    url = f"rerun+http://127.0.0.1:{_closed_port()}/proxy"
    t0 = time.perf_counter()
    assert rs.make_sink("connect", url) is None
    assert time.perf_counter() - t0 < 2 * srv.PROBE_TIMEOUT_S
    assert "no rerun viewer answers" in capsys.readouterr().err
    rc = main(["run", "--config", str(short_toml(tmp_path / "c.toml")), "--rerun", "connect", url, "--json"])
    cap = capsys.readouterr()
    assert rc == 0 and json.loads(cap.out)["status"] == "completed" and "warning" in cap.err


def test_spawn_without_a_display_warns(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert rs.make_sink("spawn") is None
    assert "no display" in capsys.readouterr().err


def test_a_viewer_failing_mid_run_is_dropped_and_the_test_completes():
    from rthm_mj.virtual_test import run_test

    class Broken:
        calls = 0

        def chunk(self, run, record, start, stop):
            Broken.calls += 1
            raise RuntimeError("viewer went away")

    with pytest.warns(UserWarning, match="viewer failed"):
        res = run_test(short_config(), sink=Broken())
    assert res.status == "completed" and Broken.calls == 2  # once per run (test, reference), then dropped


# ------------------------------------------------------------------ case 12: signals on a sweep
def _sweep_cmd(out: Path, seeds: int) -> list[str]:
    return [
        sys.executable,
        "-c",
        "import sys; from rthm_mj.cli import main; sys.exit(main())",
        "sweep",
        "--out",
        str(out),
        "--seed",
        *map(str, range(1, seeds + 1)),
        "--duration",
        "20",
        "--skip",
        "2",
        "--workers",
        "2",
        "--run-fn",
        "robust_cases:slow_run",
        "--quiet",
        "--no-figure",
    ]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_cancels_pending_runs_and_ends_the_workers(tmp_path, sig):
    out, pids = tmp_path / "sw", tmp_path / "pids"
    pids.mkdir()
    env = {
        **os.environ,
        PIDS_ENV: str(pids),
        "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
    }
    # SIGINT at its default in the sweep even where this suite runs as a background job (which starts with SIGINT
    # ignored, and Python then keeps it ignored: POSIX's convention for background jobs, which rthm respects)
    proc = subprocess.Popen(
        _sweep_cmd(out, 8),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while not list((out / "runs").glob("*/run.json")) if (out / "runs").is_dir() else True:
            assert time.monotonic() < deadline and proc.poll() is None, proc.stderr.read() if proc.poll() else "slow"
            time.sleep(0.1)
        proc.send_signal(sig)
        rc = proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = proc.stderr.read()
    assert rc == 130, err
    started = {p.name.rsplit(".", 1)[0] for p in pids.iterdir()}
    workers = {int(p.name.rsplit(".", 1)[1]) for p in pids.iterdir()}
    time.sleep(0.5)
    assert not any(_alive(pid) for pid in workers), "worker processes outlived the sweep"
    assert len(started) < 8  # pending runs were cancelled, not run
    time.sleep(2.0)  # nothing goes on running in the background
    assert {p.name.rsplit(".", 1)[0] for p in pids.iterdir()} == started
    finished = sorted(p.parent.name for p in (out / "runs").glob("*/run.json"))
    assert [r["run_id"] for r in sw.read_index(out / "index.csv")] == [
        r for r in (f"w11.4_ti17_{TestConfig().compensator}_ddefault_s{k}" for k in range(1, 9)) if r in finished
    ]


# ------------------------------------------------------------------ viewing in a browser
def test_the_printed_url_opens_the_recording():
    assert srv.viewer_url("127.0.0.1", 9090, 9876) == (
        "http://localhost:9090/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A9876%2Fproxy"
    )


def test_a_port_in_use_gives_the_next_free_one_or_a_clear_error():
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        assert srv.free_port("127.0.0.1", port) != port
        with pytest.raises(ValueError, match=f"port {port} on 127.0.0.1 is in use"):
            srv.ServeProcess("127.0.0.1", grpc_port=port, web_port=_closed_port())
    with pytest.raises(ValueError, match="--rerun-bind"):
        srv.check_bind("203.0.113.7")  # not an address of this machine


def _listening_addresses(port: int) -> set[str]:
    """Local addresses listening on ``port`` (Linux /proc/net/tcp, tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                found.add(addr)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads /proc/net/tcp")
def test_serve_binds_localhost_and_serves_until_sigterm_without_a_terminal(tmp_path):
    cfg = short_toml(tmp_path / "c.toml")
    cmd = [sys.executable, "-c", "import sys; from rthm_mj.cli import main; sys.exit(main())"]
    env = {**os.environ, "RERUN_TELEMETRY_ENABLED": "false"}
    proc = subprocess.Popen(
        [*cmd, "run", "--config", str(cfg), "--rerun", "serve", "--json"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        url_line = ""
        deadline = time.monotonic() + 120
        while "open http" not in url_line:
            assert time.monotonic() < deadline and proc.poll() is None, proc.stderr.read()
            url_line = proc.stderr.readline()
        url = url_line.split("open ", 1)[1].strip()
        assert "?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A" in url
        web_port = int(url.split("//localhost:")[1].split("/")[0])
        grpc_port = int(url.split("%3A")[-1].split("%2F")[0])
        summary = json.loads(_read_json(proc))  # the run ends and prints its metrics...
        assert summary["status"] == "completed"
        time.sleep(1.0)
        assert proc.poll() is None  # ...and the recording is still served, with stdin not a terminal
        for port in (web_port, grpc_port):
            assert _listening_addresses(port) == {"0100007F"}, port  # 127.0.0.1 only
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.5)
    assert not srv.reachable("127.0.0.1", grpc_port, 0.5)  # the server child ended with it


def _read_json(proc) -> str:
    text = ""
    while True:
        line = proc.stdout.readline()
        assert line, "no JSON summary"
        text += line
        if line.startswith("}"):
            return text
