"""The one exit-code convention of the ``rthm`` command line (every sub-command, and the sweep's counts).

==== ===================================================================================================
code meaning
==== ===================================================================================================
0    success: the command did what was asked (a test ran to its end)
2    bad input: a flag, configuration, input file or output path was refused before anything was computed
3    safety stop: a test was stopped by a safety limit (force, stroke, tracking interlock, non-finite
     value); what was recorded up to the stop is kept (and written with ``--out``)
4    runtime failure: something failed while computing; what was computed is kept (and written), the
     reason is printed
130  interrupted (SIGINT / Ctrl-C, or SIGTERM); what was computed is kept where the command writes files
==== ===================================================================================================

With ``--json`` an error prints one JSON object ``{"error": "...", "exit_code": N}`` on stdout.

A run's status string says which: ``completed``, ``stopped ...`` (a safety limit), ``failed ...`` (a runtime
failure), ``interrupted ...``; ``code_for_status`` maps it to the exit code.
"""

from __future__ import annotations

import contextlib
import signal
import threading

OK = 0
BAD_INPUT = 2
SAFETY_STOP = 3
RUNTIME_FAILURE = 4
INTERRUPTED = 130

MEANING = {
    OK: "success",
    BAD_INPUT: "bad input (refused before computing)",
    SAFETY_STOP: "a test was stopped by a safety limit (record kept)",
    RUNTIME_FAILURE: "runtime failure while computing (what was computed is kept)",
    INTERRUPTED: "interrupted by SIGINT/SIGTERM",
}

#: The outcome of one run, as a sweep counts them, by exit code.
OUTCOME = {OK: "ok", SAFETY_STOP: "stopped", RUNTIME_FAILURE: "failed", INTERRUPTED: "interrupted"}


def help_text() -> str:
    """The convention as a few lines, for ``rthm --help``."""
    lines = ["exit codes (every command):"]
    lines += [f"  {code:<4} {text}" for code, text in MEANING.items()]
    lines.append('  with --json an error prints {"error": "...", "exit_code": N}')
    return "\n".join(lines)


def code_for_status(status: str) -> int:
    """The exit code of a run's status string (``completed``, ``stopped ...``, ``failed ...``, ``interrupted``)."""
    s = str(status)
    if s == "completed":
        return OK
    if s.startswith("stopped"):
        return SAFETY_STOP
    if s.startswith("interrupted"):
        return INTERRUPTED
    return RUNTIME_FAILURE


#: Exceptions that mean bad input when they escape before a command starts computing (argument and file checks).
INPUT_ERRORS = (ValueError, FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError)

#: A sweep's (and a table's, a study's) run outcome -> its exit code: the inverse of OUTCOME.
CODE_OF_OUTCOME = {outcome: code for code, outcome in OUTCOME.items()}


def outcome_of_status(status: str) -> str:
    """A run's outcome as a sweep counts it (``ok``, ``stopped``, ``failed``) from its status string; a run cut
    short by an interrupt inside a worker counts as failed (it is run again on resume)."""
    code = code_for_status(status)
    return OUTCOME[code] if code in (OK, SAFETY_STOP) else "failed"


def code_for_exception(exc: BaseException, *, computing: bool = False) -> int:
    """The exit code of an exception that ended a command (the one mapping of the CLI):

    - SIGINT / SIGTERM (KeyboardInterrupt): INTERRUPTED;
    - an error that carries its code (``rthm_mj.errors.RthmError.exit_code``) keeps it, except that bad input is
      only what is found before computing: once ``computing``, it is a RUNTIME_FAILURE;
    - ValueError and file errors (INPUT_ERRORS): BAD_INPUT before computing, RUNTIME_FAILURE once computing;
    - anything else: RUNTIME_FAILURE.
    """
    if isinstance(exc, KeyboardInterrupt):
        return INTERRUPTED
    code = getattr(exc, "exit_code", None)
    if not isinstance(code, int) or isinstance(code, bool):
        code = BAD_INPUT if isinstance(exc, INPUT_ERRORS) else RUNTIME_FAILURE
    if code == BAD_INPUT and computing:
        return RUNTIME_FAILURE
    return code


def worst(codes) -> int:
    """The exit code of several outcomes: the most serious one (interrupted > failed > stopped > ok)."""
    order = (OK, SAFETY_STOP, RUNTIME_FAILURE, BAD_INPUT, INTERRUPTED)
    codes = list(codes)
    return max(codes, key=order.index) if codes else OK


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block, SIGTERM raises KeyboardInterrupt (main thread only), so that ``kill`` stops a command
    or a sweep as Ctrl-C does: what was computed is kept, and the exit code is INTERRUPTED."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, _frame):
        raise KeyboardInterrupt(f"signal {signum}")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
