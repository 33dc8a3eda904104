"""``python -m rthm_mj.cli`` is the ``rthm`` command (same parser, same exit codes)."""

import os
import subprocess
import sys


def test_module_runs_the_command_line_tool():
    ok = subprocess.run([sys.executable, "-m", "rthm_mj.cli", "--help"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and "usage: rthm" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "rthm_mj.cli", "run", "--lc", "9"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--lc" in bad.stderr  # bad input: exit 2, the flag named


_BLAS_PROBE = """
import contextlib, io, os, sys
from rthm_mj.cli import main
assert "numpy" not in sys.modules  # main() sets it before anything loads numpy (OpenBLAS reads it then)
with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
    main(["--version"])
print(os.environ["OPENBLAS_NUM_THREADS"], os.environ["MKL_NUM_THREADS"])
"""


def test_the_tool_caps_blas_threads_before_numpy_loads_and_keeps_a_users_value():
    """``rthm`` sets OPENBLAS_NUM_THREADS and MKL_NUM_THREADS to 1 unless the user set them; the table's and the
    sweep's workers inherit the environment."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", _BLAS_PROBE], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "1"]
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", _BLAS_PROBE], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2", "1"]
