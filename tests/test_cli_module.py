"""``python -m rthm_mj.cli`` is the ``rthm`` command (same parser, same exit codes)."""

import subprocess
import sys


def test_module_runs_the_command_line_tool():
    ok = subprocess.run([sys.executable, "-m", "rthm_mj.cli", "--help"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and "usage: rthm" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "rthm_mj.cli", "run", "--lc", "9"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--lc" in bad.stderr  # bad input: exit 2, the flag named
