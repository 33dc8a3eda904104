"""The ``rthm`` command line. Each sub-command lives in its own module ``rthm_mj/cli/<name>.py``
that defines ``register(subparsers)``; heavy imports stay inside the command's function so that
``rthm --help`` is fast.

Every command follows one exit-code convention (``rthm_mj.exitcodes``: 0 success, 2 bad input, 3 safety stop,
4 runtime failure, 130 interrupted) and, with ``--json``, prints ``{"error": ..., "exit_code": ...}`` on error.
SIGTERM is handled as SIGINT: the command stops, keeps what it computed, and exits 130."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys

from rthm_mj import __version__
from rthm_mj.errors import ConfigError, RthmError
from rthm_mj.exitcodes import (
    BAD_INPUT,
    INTERRUPTED,
    OK,
    RUNTIME_FAILURE,
    code_for_exception,
    help_text,
    sigterm_as_interrupt,
)

#: the environment variables that cap the BLAS libraries' threads (numpy's and scipy's OpenBLAS; MKL builds)
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

# Order shown in ``rthm --help``; each is a module rthm_mj/cli/<name>.py.
SUBCOMMANDS = (
    "run",
    "table",
    "identify",
    "study",
    "sweep",
    "stability",
    "robustness",
    "modal",
    "model",
    "bem",
    "wind",
    "lab",
    "benchmark",
    "fit_actuator",
)


class _Parser(argparse.ArgumentParser):
    """argparse, with ``--json`` honoured for its own errors (bad flags): ``{"error": ...}`` on stdout."""

    def error(self, message):
        if getattr(_Parser, "_json_argv", False):
            _print_error_json(f"{self.prog}: {message}", BAD_INPUT)
            sys.stderr.write(f"{self.prog}: error: {message}\n")
            sys.exit(BAD_INPUT)
        super().error(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rthm",
        description="Virtual real-time hybrid model tests of a 1:90 NREL 5 MW monopile turbine.",
        epilog=help_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"rthm-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS:
        importlib.import_module(f"rthm_mj.cli.{name}").register(sub)
    return parser


def _print_error_json(message: str, code: int) -> None:
    sys.stdout.write(json.dumps({"error": message, "exit_code": code}) + "\n")
    sys.stdout.flush()


def _refuse_empty_strings(args: argparse.Namespace) -> None:
    """An empty flag value (``--config ""``) is an error naming the flag, never "not given"."""
    for dest, value in vars(args).items():
        values = value if isinstance(value, list) else [value]
        if any(isinstance(v, str) and not v.strip() for v in values):
            raise ConfigError(f"--{dest.replace('_', '-')}: empty value")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # no command renders with MuJoCo: its import then skips loading an OpenGL backend (GLFW, ~40 ms a process,
    # the sweep's and the table's spawned workers too, which inherit it); a value the user set is kept
    os.environ.setdefault("MUJOCO_GL", "disable")
    # every matrix here is small: BLAS threads never help, and OpenBLAS's threads busy-wait after a call, on the
    # core of the table's or the sweep's other worker (``rthm table --no-oracle`` on 2 cores, 3 interleaved pairs:
    # 15.64 -> 15.19 s median, CPU 29.3 -> 28.2 s; the same numbers bit for bit). Read when numpy loads, which no
    # command has done yet; the workers inherit it; a value the user set is kept
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    _Parser._json_argv = "--json" in argv
    try:
        args = build_parser().parse_args(argv)
    finally:
        _Parser._json_argv = False
    as_json = bool(getattr(args, "json", False))

    def fail(message: str, code: int) -> int:
        if os.environ.get("RTHM_DEBUG"):
            raise
        if as_json:
            _print_error_json(message, code)
        print(f"rthm {args.command}: error: {message}", file=sys.stderr)
        return code

    try:
        _refuse_empty_strings(args)
        with sigterm_as_interrupt():
            rc = args.func(args)
    except KeyboardInterrupt:
        if as_json:
            _print_error_json("interrupted", INTERRUPTED)
        print(f"rthm {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:  # e.g. `rthm bem --json | head`: the reader went away, not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return OK
    except Exception as exc:  # one mapping (rthm_mj.exitcodes.code_for_exception): the commands check their
        # input before computing and wrap what follows in rthm_mj.errors.computing (which turns a late
        # "bad input" into RunFailedError): what escapes here is bad input, or a failure of ours (exit 4)
        code = code_for_exception(exc)
        ours = not isinstance(exc, RthmError) and code == RUNTIME_FAILURE
        return fail(f"{type(exc).__name__}: {exc} (RTHM_DEBUG=1 shows the traceback)" if ours else str(exc), code)
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
