"""User-facing errors. The CLI prints these as one line and exits non-zero, no traceback; ``exit_code`` is the
code of the convention in ``rthm_mj.exitcodes``."""

import contextlib

from rthm_mj.exitcodes import BAD_INPUT, INTERRUPTED, RUNTIME_FAILURE, code_for_exception


class RthmError(Exception):
    """Bad input or an impossible configuration: the message names the field and its allowed range."""

    exit_code = BAD_INPUT


class ConfigError(RthmError, ValueError):
    """A configuration field is out of range or of the wrong type."""


class RunFailedError(RthmError):
    """Something failed while computing (after every input was accepted). What was computed is kept."""

    exit_code = RUNTIME_FAILURE


class IncompleteOutputError(RthmError):
    """A file or folder was read that its writer did not finish (no or mismatching completion marker)."""


class Interrupted(RthmError):
    """SIGINT or SIGTERM while computing. ``partial`` holds what was computed (e.g. a HybridTestResult) or None."""

    exit_code = INTERRUPTED

    def __init__(self, message: str = "interrupted", partial=None):
        super().__init__(message)
        self.partial = partial


@contextlib.contextmanager
def computing():
    """The block after a command's (or a function's) input checks: computing has started. An error raised in it
    that would read as bad input (a ConfigError, a ValueError, a file error) is a failure while computing: it
    leaves the block as RunFailedError (exit 4) with the original as its cause; other errors pass unchanged
    (``rthm_mj.exitcodes.code_for_exception`` is the mapping)."""
    try:
        yield
    except Exception as exc:
        if code_for_exception(exc) == BAD_INPUT:
            raise RunFailedError(f"{type(exc).__name__} while computing: {exc}") from exc
        raise
