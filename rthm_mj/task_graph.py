"""Dependent tasks run in this process or on a pool of worker processes, longest remaining chain first.

A ``Task`` is a top-level function (pickled by reference into a worker), its fixed arguments and the keys of the
tasks whose results follow them. ``run_graph`` runs the tasks serially in the order given (a topological one) or,
with ``workers > 1``, on this process and ``workers - 1`` spawned ones (fork is unsafe with MuJoCo/BLAS threads;
this process has imported everything already, a spawned one costs ~1.5 s of imports): of the tasks whose inputs
are ready, the one with the longest chain of estimated costs still to come (itself and its longest path of
dependants: critical-path list scheduling) goes first, ties in the order given, and no more tasks are handed out
than there are processes, so the order holds and every core stays busy to the end. A task that raises cancels
what has not started and the exception propagates.

``Stash`` hands large read-only objects (a wind field: ~60 MB) from the task that makes them to the tasks that
read them through memory-mapped files, not through the driver's pipes: every worker maps the same pages, and
nothing is copied or pickled twice.
"""

from __future__ import annotations

import mmap
import os
import pickle
import shutil
import tempfile
import threading
import uuid
from collections.abc import Callable, Hashable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context


@dataclass(frozen=True)
class Task:
    """``fn(*args, *results of deps)``; ``cost``: its estimated compute time (s), for the order only."""

    key: Hashable
    fn: Callable
    args: tuple = ()
    deps: tuple = ()
    cost: float = 1.0


def _priorities(tasks: list[Task]) -> dict:
    """Each task's cost plus the longest chain of costs of the tasks that depend on it (its bottom level)."""
    users: dict = {t.key: [] for t in tasks}
    for t in tasks:
        for d in t.deps:
            users[d].append(t.key)
    level: dict = {}
    for t in reversed(tasks):  # dependants come after their inputs in a topological order
        level[t.key] = t.cost + max((level[u] for u in users[t.key]), default=0.0)
    return level


def _check(tasks: list[Task]) -> None:
    seen = set()
    for t in tasks:
        if t.key in seen:
            raise ValueError(f"task {t.key!r} is given twice")
        missing = [d for d in t.deps if d not in seen]
        if missing:
            raise ValueError(f"task {t.key!r} depends on {missing!r}, which is not given before it")
        seen.add(t.key)


def _import(modules: tuple[str, ...]) -> None:
    """A spawned worker's start: import what its tasks will need (``start_pool``)."""
    import importlib

    for name in modules:
        importlib.import_module(name)


def _started() -> None:
    """A no-op task: handed to each worker at once, so that the pool spawns them now (it spawns on demand)."""


def start_pool(workers: int, preload: tuple[str, ...] = ()) -> ProcessPoolExecutor | None:
    """The ``workers - 1`` spawned processes of a later ``run_graph(..., pool=...)``, started now and importing
    ``preload`` (module names) while this process does its own imports: a spawned process spends ~2 s importing
    before its first task, which otherwise starts only when ``run_graph`` does. None for ``workers <= 1``. The
    caller hands it to ``run_graph`` (which shuts it down) or shuts it down itself
    (``shutdown(cancel_futures=True)``)."""
    if workers <= 1:
        return None
    ex = ProcessPoolExecutor(
        max_workers=workers - 1, mp_context=get_context("spawn"), initializer=_import, initargs=(tuple(preload),)
    )
    for _ in range(workers - 1):
        ex.submit(_started)
    return ex


def run_graph(
    tasks: Iterable[Task], workers: int = 1, on_done: Callable | None = None, pool: ProcessPoolExecutor | None = None
) -> dict:
    """{key: result} of every task; ``on_done(key, result)`` in this process as each one finishes. ``workers``:
    processes in all, this one included (it runs tasks in its main thread, so Ctrl-C stops its task as in a
    serial run, while a helper thread keeps the ``workers - 1`` spawned ones fed). ``pool``: those spawned ones,
    started earlier by ``start_pool(workers)``; ``run_graph`` shuts it down when it ends, as the pool it makes."""
    tasks = list(tasks)
    _check(tasks)
    if workers == 1 or len(tasks) <= 1:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        results: dict = {}
        for t in tasks:
            results[t.key] = t.fn(*t.args, *(results[d] for d in t.deps))
            if on_done is not None:
                on_done(t.key, results[t.key])
        return results
    state = _State(tasks, on_done)
    n_pool = min(workers, len(tasks)) - 1
    ex = pool if pool is not None else ProcessPoolExecutor(max_workers=n_pool, mp_context=get_context("spawn"))
    feeder = threading.Thread(target=_feed, args=(state, ex, n_pool), name="rthm-task-feeder", daemon=True)
    feeder.start()
    try:
        while True:
            with state.cond:
                while True:
                    if state.error is not None:  # a worker's task failed: take nothing more
                        raise state.error
                    task = state.take()
                    if task is not None:
                        break
                    if state.finished():
                        return state.results
                    state.cond.wait()
                args = state.args_of(task)
            state.done(task.key, task.fn(*args))
    finally:
        with state.cond:
            state.stop = True
            state.cond.notify_all()
        feeder.join()
        ex.shutdown(cancel_futures=True)


class _State:
    """What is waiting, taken and done; the tasks in order of priority; one lock for the two threads."""

    def __init__(self, tasks: list[Task], on_done):
        prio = _priorities(tasks)
        self.waiting = sorted(tasks, key=lambda t: -prio[t.key])  # stable: ties in the order given
        self.results: dict = {}
        self.taken = 0
        self.error: BaseException | None = None
        self.stop = False
        self.cond = threading.Condition()
        self.on_done = on_done

    def take(self) -> Task | None:
        """The first ready task by priority (marked taken), or None; with the lock held."""
        for i, t in enumerate(self.waiting):
            if all(d in self.results for d in t.deps):
                self.taken += 1
                return self.waiting.pop(i)
        return None

    def args_of(self, task: Task) -> tuple:
        return (*task.args, *(self.results[d] for d in task.deps))

    def finished(self) -> bool:
        return not self.waiting and self.taken == 0

    def done(self, key, value) -> None:
        with self.cond:
            self.results[key] = value
            self.taken -= 1
            try:
                if self.on_done is not None:
                    self.on_done(key, value)
            finally:
                self.cond.notify_all()


def _feed(state: _State, ex: ProcessPoolExecutor, n_pool: int) -> None:
    """Keep ``n_pool`` tasks on the worker processes (the helper thread of ``run_graph``)."""
    running: dict = {}
    try:
        while True:
            with state.cond:
                if state.stop or state.error is not None:
                    return
                while len(running) < n_pool and (t := state.take()) is not None:
                    running[ex.submit(t.fn, *state.args_of(t))] = t.key
                if not running:
                    if state.finished():
                        return
                    state.cond.wait()
                    continue
            finished, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
            for f in finished:
                state.done(running.pop(f), f.result())
    except BaseException as exc:  # a task's exception (or on_done's) goes to the main thread
        with state.cond:
            if state.error is None:
                state.error = exc
            state.cond.notify_all()


# -- large objects shared through memory-mapped files ----------------------------------------------------------
_HELD: dict[str, object] = {}  # this process's objects by stash entry (made here or mapped)


class Stash:
    """Named read-only objects shared by the processes of a task graph. ``shared``: in files of a temporary
    folder (pickle protocol 5, the array buffers mapped read-only where they are read); else held in this process
    only (serial runs). ``close()`` (in the process that made the stash) removes the folder and what it holds."""

    def __init__(self, shared: bool):
        self.token = uuid.uuid4().hex
        self.folder = tempfile.mkdtemp(prefix="rthm-stash-") if shared else None

    def _id(self, name: str) -> str:
        return f"{self.token}/{name}"

    def put(self, name: str, obj) -> None:
        _HELD[self._id(name)] = obj
        if self.folder is None:
            return
        buffers: list = []
        head = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
        raws = [b.raw() for b in buffers]
        path = os.path.join(self.folder, name)
        with open(path + ".part", "wb") as f:
            layout = pickle.dumps((len(head), [r.nbytes for r in raws]))
            f.write(len(layout).to_bytes(8, "little") + layout + head)
            for r in raws:
                f.write(b"\0" * (-f.tell() % 64))  # each buffer 64-byte aligned, as numpy allocates
                f.write(r)
        os.replace(path + ".part", path)

    def get(self, name: str):
        key = self._id(name)
        if key not in _HELD:
            if self.folder is None:
                raise KeyError(f"{name!r} is not in this stash")
            with open(os.path.join(self.folder, name), "rb") as f:
                mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
            view = memoryview(mm)
            n = int.from_bytes(view[:8], "little")
            n_head, sizes = pickle.loads(view[8 : 8 + n])
            pos = 8 + n + n_head
            parts = []
            for s in sizes:
                pos += -pos % 64
                parts.append(view[pos : pos + s])
                pos += s
            _HELD[key] = pickle.loads(view[8 + n : 8 + n + n_head], buffers=parts)
        return _HELD[key]

    def close(self) -> None:
        for k in [k for k in _HELD if k.startswith(self.token + "/")]:
            del _HELD[k]
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
