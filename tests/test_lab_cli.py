"""`rthm lab emulate` + `rthm lab run` as two processes on loopback (one short real-time run: ~8 s, most of it the
identification over the link), and the commands' bad input."""

import json
import socket
import subprocess
import sys

import pytest

from rthm_mj.cli import main

RTHM = [sys.executable, "-c", "import sys; from rthm_mj.cli import main; sys.exit(main())"]


def start_emulator(*args):
    """`rthm lab emulate` on a free loopback port, in its own process; returns (process, "127.0.0.1:PORT")."""
    proc = subprocess.Popen(
        [*RTHM, "lab", "emulate", "--listen", "127.0.0.1:0", "--once", "--max-runtime", "120", "--json", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = proc.stderr.readline()
    assert "listening on 127.0.0.1:" in line, line + proc.stderr.read()
    return proc, line.split("listening on ")[1].split()[0]


def test_lab_run_against_the_emulator_process(tmp_path, capsys):
    cfg = tmp_path / "short.toml"
    # adaptive: the link's test needs no PRBS record (preview-inverse's 41 s one runs at the exchange pace)
    cfg.write_text(
        'lc = 2\nduration_full_s = 12.0\nidentification_s = 1.0\nmetrics_skip_full_s = 2.0\ncompensator = "adaptive"\n'
    )
    proc, addr = start_emulator("--config", str(cfg))
    try:
        rc = main(["lab", "run", "--rig", addr, "--config", str(cfg), "--out", str(tmp_path / "out"), "--json"])
        out = json.loads(capsys.readouterr().out)
        emu = json.loads(proc.communicate(timeout=30)[0])
    finally:
        proc.kill()
    assert rc == 0 and out["status"] == "completed", out["status"]
    # the keys of `rthm run` ...
    for key in ("load_case", "compensator", "rot_thrust", "tower_top_displacement", "loop_delay_ms", "model_time_s"):
        assert key in out, key
    assert out["loop_delay_ms"] == pytest.approx(22.0, abs=2.0)  # the paper's Fig. 2 delay test, over the link
    assert out["model_time_s"] == pytest.approx(12.0 / 90**0.5, abs=0.011)
    # ... plus the link: three segments (two identification records and the test), counts and timing
    link = out["link"]
    for key in ("jitter_p99_ms", "overruns", "lost", "late", "malformed", "held", "rtt", "latency"):
        assert key in link, key
    assert link["segments"] == 3 and emu["starts"] == 3 and emu["stops"] == 1
    assert link["malformed"] == link["foreign"] == 0
    saved = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert saved["link"]["exchanges"] == link["exchanges"]
    test_rows = (tmp_path / "out" / "test.tsv").read_text().splitlines()
    link_rows = (tmp_path / "out" / "link.tsv").read_text().splitlines()
    assert "FMeas_[N]" in test_rows[0] and "Link.Held_[-]" in link_rows[0] and len(link_rows) == len(test_rows)
    assert (tmp_path / "out" / "test.outb").is_file()
    assert (tmp_path / "out" / "thrust.png").is_file()


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_lab_run_without_a_rig_exits_4_with_a_json_error(capsys):
    rc = main(["lab", "run", "--rig", f"127.0.0.1:{_free_port()}", "--start-timeout", "0.2", "--json", "--lc", "2"])
    assert rc == 4
    assert "did not answer START" in json.loads(capsys.readouterr().out)["error"]


@pytest.mark.parametrize(
    "argv, text",
    [
        (["lab", "emulate", "--listen", "0.0.0.0:0"], "--allow-remote"),
        (["lab", "run", "--rig", "192.0.2.7:47015"], "--allow-remote"),
        (["lab", "run", "--rig", "127.0.0.1"], "HOST:PORT"),
        (["lab", "run", "--rig", "127.0.0.1:70000"], "port"),
    ],
)
def test_nothing_listens_beyond_loopback_without_the_flag(argv, text, capsys):
    assert main(argv) == 2
    assert text in capsys.readouterr().err


def test_the_lab_session_primes_before_the_tests_segment_and_survives_a_failing_prime(tmp_path, capsys, monkeypatch):
    # the rig's clock starts at its reset: the compiled code must be loaded before the test's reset, not in its
    # first exchanges; a piece that fails to prime is not the session's end (the loop reports its own errors)
    import rthm_mj.lab.session as session
    from rthm_mj.lab.client import LabRig

    resets, seen = [], []
    reset = LabRig.reset
    monkeypatch.setattr(LabRig, "reset", lambda self, *a, **k: resets.append(1) or reset(self, *a, **k))

    def failing_prime(aero, comp, force_N):
        seen.append((len(resets), aero is not None, comp is not None))
        raise RuntimeError("a piece that cannot prime")

    monkeypatch.setattr(session, "prime_pieces", failing_prime)
    cfg = tmp_path / "short.toml"
    cfg.write_text(
        'lc = 2\nduration_full_s = 12.0\nidentification_s = 1.0\nmetrics_skip_full_s = 2.0\ncompensator = "adaptive"\n'
    )
    proc, addr = start_emulator("--config", str(cfg))
    try:
        rc = main(["lab", "run", "--rig", addr, "--config", str(cfg), "--json"])
        out = json.loads(capsys.readouterr().out)
    finally:
        proc.kill()
    assert rc == 0 and out.get("status") == "completed", out
    assert seen == [(2, True, True)]  # after the two identification segments, before the test's (the third)
    assert len(resets) == 3
