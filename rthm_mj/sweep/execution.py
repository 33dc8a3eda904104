"""Running a sweep: one worker call per run, serially, on local processes or on a Dask cluster; progress; the
report with every run counted by its outcome.

Every run is independent: the worker builds its TestConfig from the parameters, runs it, writes its time series
into its own folder and returns only a small dict of metrics to the driver. Re-running a sweep skips the runs
whose ``run.json`` exists with the same configuration; a run that raised or failed is recorded (status
``failed`` and its error) and the sweep goes on; a test stopped by a safety limit is ``stopped`` (record kept).
Runs execute serially (``workers=1``), on local processes (``workers=N``, a ProcessPoolExecutor with the spawn
start method: safe with MuJoCo and threads), or on a Dask cluster (``scheduler=ADDRESS``, the optional
``distributed`` package).

Stop means stop: SIGINT or SIGTERM in the driver cancels the runs that have not started, terminates the worker
processes (a run cut short leaves no run.json and is run again on resume), rewrites the index from the finished
runs and raises KeyboardInterrupt (the CLI exits 130). The workers ignore SIGINT themselves: the driver ends
them.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import TextIO

from rthm_mj.atomic import check_output_dir
from rthm_mj.config_load import config_from_mapping
from rthm_mj.errors import ConfigError, RthmError, RunFailedError, computing
from rthm_mj.exitcodes import (
    CODE_OF_OUTCOME,
    OK,
    SAFETY_STOP,
    code_for_status,
    outcome_of_status,
    sigterm_as_interrupt,
    worst,
)
from rthm_mj.jsonio import jsonable
from rthm_mj.shared_reference import group_by_reference, run_test_shared
from rthm_mj.sweep.spec import SweepSpec
from rthm_mj.sweep.storage import (
    METRIC_KEYS,
    SIGNALS,
    SweepLock,
    claim_folder,
    count_statuses,
    load_rows,
    read_run,
    write_index,
    write_run,
)


# --------------------------------------------------------------------------------------------------- workers
def execute_run(task: dict) -> dict:
    """Run one sweep point (in a worker). Returns the run's row (parameters, status, metrics, error).

    ``task``: ``run_id``, ``params``, ``config`` (TestConfig fields), ``run_dir``, ``run_fn`` (a picklable
    callable ``cfg -> HybridTestResult``; None = ``rthm_mj.shared_reference.run_test_shared``). The time series go to
    ``run_dir``; ``run.json`` is written last and atomically. Exceptions are caught and recorded.
    """
    run_dir = Path(task["run_dir"])
    run_dir.mkdir(parents=True, exist_ok=True)
    row = {
        "run_id": task["run_id"],
        **task["params"],
        "status": "failed",
        "test_status": None,
        "error": None,
        "wall_s": None,
        "metrics": {},
        "config": task["config"],
    }
    t0 = time.perf_counter()
    try:
        # default: run_test with this process's shared references (rthm_mj.shared_reference)
        run_fn = task.get("run_fn") or run_test_shared
        cfg = config_from_mapping(task["config"], source=task["run_id"])
        result = run_fn(cfg)
        result.write(run_dir)  # the record, also of a stopped or failed test
        row.update(
            status=outcome_of_status(result.status),
            test_status=result.status,
            metrics=_small_metrics(result.metrics),
        )
        if code_for_status(result.status) not in (OK, SAFETY_STOP):
            row["error"] = result.status
    except Exception as exc:  # recorded, the sweep goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
        (run_dir / "error.txt").write_text(traceback.format_exc())
    row["wall_s"] = time.perf_counter() - t0
    write_run(run_dir, jsonable(row))
    return row


def _small_metrics(metrics: dict) -> dict:
    out = {}
    for sig in SIGNALS:
        m = metrics.get(sig) or {}
        out[sig] = {k: _finite_or_none(m.get(k)) for k in METRIC_KEYS}
    return out


def _finite_or_none(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _worker_init() -> None:
    """In each worker process: leave SIGINT to the driver (a Ctrl-C reaches the whole process group), which
    cancels the pending runs and terminates the workers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------------------------------- progress
class Progress:
    """A one-line progress bar with ETA on a text stream (stderr by default)."""

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30):
        self.total, self.width = total, width
        self.stream = sys.stderr if stream is None else stream
        self.done = self.stopped = self.failed = self.skipped = 0
        self.t0 = time.monotonic()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, *, done=0, stopped=0, failed=0, skipped=0) -> None:
        self.done += done
        self.stopped += stopped
        self.failed += failed
        self.skipped += skipped
        self.stream.write(("\r" if self._tty else "") + self.line() + ("" if self._tty else "\n"))
        self.stream.flush()

    def line(self) -> str:
        finished = self.done + self.skipped
        frac = finished / self.total if self.total else 1.0
        bar = "#" * int(round(frac * self.width))
        elapsed = time.monotonic() - self.t0
        # ETA from the rate of the runs executed in this session (skipped ones cost nothing)
        remaining = self.total - finished
        eta = elapsed / self.done * remaining if self.done else math.nan
        return (
            f"[{bar:<{self.width}}] {finished}/{self.total} runs ({self.stopped} stopped, {self.failed} failed, "
            f"{self.skipped} skipped) elapsed {_hms(elapsed)} ETA {_hms(eta)}"
        )

    def close(self) -> None:
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()


def _hms(s: float) -> str:
    if not math.isfinite(s):
        return "--:--"
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


# --------------------------------------------------------------------------------------------------- driver
@dataclass
class SweepReport:
    """What a sweep holds after this call. ``ok`` / ``stopped`` / ``failed`` count every recorded run of the
    sweep (resumed ones too); ``failed_now`` the failures of the runs executed in this call."""

    out_dir: Path
    rows: list[dict]
    executed: int
    skipped: int
    failed_now: int
    wall_s: float
    index_path: Path
    runs: int = 0

    @property
    def counts(self) -> dict:
        return count_statuses(self.rows)

    @property
    def failed(self) -> int:
        return self.counts["failed"]

    @property
    def stopped(self) -> int:
        return self.counts["stopped"]

    @property
    def exit_code(self) -> int:
        """The CLI's exit code for this sweep: 4 if any run failed, else 3 if any test was stopped, else 0."""
        return worst(CODE_OF_OUTCOME[s] for s, n in self.counts.items() if n)

    def summary(self) -> dict:
        return {
            "out_dir": str(self.out_dir),
            "runs": self.runs or len(self.rows),
            "executed": self.executed,
            "skipped": self.skipped,
            **self.counts,
            "failed_now": self.failed_now,
            "exit_code": self.exit_code,
            "wall_s": self.wall_s,
            "index": str(self.index_path),
        }


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    run_fn: Callable | None = None,
    retry_failed: bool = False,
    progress: TextIO | None | bool = None,
) -> SweepReport:
    """Run every point of ``spec`` not already complete in ``out_dir``; rebuild the index; return the report.

    ``spec`` is a SweepSpec, or any object with ``base`` (a TestConfig) and ``runs()`` (objects with ``run_id``,
    ``params()``, ``config(base)``; e.g. ``rthm_mj.robustness.RobustnessSpec``). ``run_fn(cfg) ->
    HybridTestResult`` (default ``rthm_mj.shared_reference.run_test_shared``) must be a top-level function (it is
    pickled by reference into the workers). ``progress=False`` silences the bar. The folder is locked while the
    sweep runs and keeps the sweep's definition: another sweep there is refused.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 512:
        raise ConfigError(f"workers must be an integer in [1, 512], got {workers!r}")
    if not (callable(getattr(spec, "runs", None)) and hasattr(spec, "base")):
        raise ConfigError(f"spec must be a SweepSpec (or have runs() and base), got {type(spec).__name__}")
    out = Path(out_dir)
    check_output_dir(out, "sweep --out")
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    with SweepLock(out):
        claim_folder(out, spec)
        return _run_locked(spec, out, runs_dir, workers, scheduler, run_fn, retry_failed, progress)


def _run_locked(spec, out, runs_dir, workers, scheduler, run_fn, retry_failed, progress) -> SweepReport:
    t0 = time.perf_counter()
    tasks, skipped_rows = [], []
    for r in spec.runs():
        cfg = r.config(spec.base).as_dict()
        prev = read_run(runs_dir / r.run_id)
        if prev is not None:
            if _canon(prev.get("config")) != _canon(jsonable(cfg)):
                raise RthmError(
                    f"{runs_dir / r.run_id} holds a run of the same id with a different configuration; "
                    "use another output folder (or delete that run folder)"
                )
            if prev.get("status") != "failed" or not retry_failed:
                skipped_rows.append(prev)
                continue
        tasks.append(
            {
                "run_id": r.run_id,
                "params": r.params(),
                "config": cfg,
                "run_dir": str(runs_dir / r.run_id),
                "run_fn": run_fn,
            }
        )
    bar = (
        Progress(len(tasks) + len(skipped_rows), None if progress in (None, True) else progress)
        if progress is not False
        else None
    )
    if bar is not None and skipped_rows:
        c = count_statuses(skipped_rows)
        bar.update(skipped=len(skipped_rows), stopped=c["stopped"], failed=c["failed"])
    failed_now = 0

    def on_row(row: dict) -> None:
        nonlocal failed_now
        failed_now += row["status"] == "failed"
        if bar is not None:
            bar.update(done=1, failed=int(row["status"] == "failed"), stopped=int(row["status"] == "stopped"))

    # runs that share a reference (same wind, rotor, reference tower...) go to one worker, one after another:
    # it simulates that reference once (rthm_mj.shared_reference)
    groups = [[tasks[i] for i in g] for g in group_by_reference([t["config"] for t in tasks])]
    try:  # the folder, lock and runs are checked: computing (a late "bad input" is a runtime failure)
        with computing(), sigterm_as_interrupt():
            if scheduler is not None:
                _run_dask(groups, scheduler, on_row)
            elif workers == 1:
                for group in groups:
                    for task in group:
                        on_row(execute_run(task))
            else:
                _run_processes(groups, workers, on_row)
    finally:
        if bar is not None:
            bar.close()
        index = write_index(out, spec)
    rows = load_rows(out, spec)
    return SweepReport(
        out, rows, len(tasks), len(skipped_rows), failed_now, time.perf_counter() - t0, index, len(spec.runs())
    )


def _canon(cfg) -> str:
    return json.dumps(cfg, sort_keys=True, default=str)


#: Thread counts of the numerical libraries in the worker processes, unless the user set them: N workers on N
#: cores should not each start a BLAS/OpenMP thread per core (oversubscription). One thread also fixes the
#: summation order of threaded reductions, so every worker computes the same bits.
WORKER_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _worker_env():
    """Set WORKER_THREAD_ENV (where not set) for the spawned workers, which inherit the environment."""
    added = {k: v for k, v in WORKER_THREAD_ENV.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _end_workers(ex: ProcessPoolExecutor, pending) -> None:
    """Cancel what has not started and terminate the worker processes (they would go on with queued runs)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    for f in pending:
        f.cancel()
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(5.0)
            if p.is_alive():
                p.kill()


def execute_group(tasks: list[dict]) -> list[dict]:
    """``execute_run`` of each task in turn (in one worker: tasks of one reference key share it)."""
    return [execute_run(t) for t in tasks]


def _run_processes(groups: list[list[dict]], workers: int, on_row) -> None:
    # spawn: a fresh interpreter per worker (fork is unsafe with MuJoCo/BLAS threads in the driver). The thread
    # settings stay in the driver's environment while the pool lives, since the pool may start workers late.
    if not groups:
        return
    n = min(workers, len(groups))
    with _worker_env():
        ex = ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"), initializer=_worker_init)
        pending = {ex.submit(execute_group, g) for g in groups}
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    try:
                        rows = f.result()
                    except BrokenProcessPool as exc:
                        raise RunFailedError(
                            f"a worker process died ({exc}); the finished runs are saved, run the sweep again to "
                            "resume (a run that kills its process shows up in the per-run error.txt files only "
                            "if it raised; try --workers 1 to find it)"
                        ) from None
                    for row in rows:
                        on_row(row)
        except BaseException:  # Ctrl-C, SIGTERM, a dead worker: stop everything; finished runs are on disk
            _end_workers(ex, pending)
            raise
        ex.shutdown(wait=True)


def _run_dask(groups: list[list[dict]], address: str, on_row) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RthmError(
            "--scheduler needs the optional Dask 'distributed' package: pip install 'rthm-mj[cluster]'"
        ) from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise RthmError(f"--scheduler: cannot connect to the Dask scheduler at {address!r}: {exc}") from None
    with client:
        futures = [
            client.submit(execute_group, g, key=f"rthm-{g[0]['run_id']}-{time.time_ns()}", pure=False) for g in groups
        ]
        try:
            for fut in as_completed(futures):
                for row in fut.result():
                    on_row(row)
        except BaseException:
            client.cancel(futures)
            raise
