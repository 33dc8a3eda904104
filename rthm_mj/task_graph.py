"""Dependent tasks run in this process or on a pool of worker processes, longest remaining chain first.

A ``Task`` is a top-level function (pickled by reference into a worker), its fixed arguments and the keys of the
tasks whose results follow them. ``run_graph`` runs the tasks serially in the order given (a topological one) or,
with ``workers > 1``, on that many spawned processes (fork is unsafe with MuJoCo/BLAS threads): of the tasks
whose inputs are ready, the one with the longest chain of estimated costs still to come (itself and its longest
path of dependants: critical-path list scheduling) goes first, ties in the order given, and no more tasks are
handed out than there are workers, so the order holds and both cores stay busy to the end. A task that raises
cancels what has not started and the exception propagates.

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
    by_key = {t.key: t for t in tasks}
    level: dict = {}
    for t in reversed(tasks):  # dependants come after their inputs in a topological order
        level[t.key] = t.cost + max((level[u] for u in users[t.key]), default=0.0)
    return {k: level[k] for k in by_key}


def _check(tasks: list[Task]) -> None:
    seen = set()
    for t in tasks:
        if t.key in seen:
            raise ValueError(f"task {t.key!r} is given twice")
        missing = [d for d in t.deps if d not in seen]
        if missing:
            raise ValueError(f"task {t.key!r} depends on {missing!r}, which is not given before it")
        seen.add(t.key)


def run_graph(tasks: Iterable[Task], workers: int = 1, on_done: Callable | None = None) -> dict:
    """{key: result} of every task; ``on_done(key, result)`` in this process as each one finishes."""
    tasks = list(tasks)
    _check(tasks)
    results: dict = {}
    if workers == 1 or len(tasks) <= 1:
        for t in tasks:
            results[t.key] = t.fn(*t.args, *(results[d] for d in t.deps))
            if on_done is not None:
                on_done(t.key, results[t.key])
        return results
    prio = _priorities(tasks)
    order = {t.key: i for i, t in enumerate(tasks)}
    waiting = list(tasks)
    ex = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=get_context("spawn"))
    running: dict = {}
    try:
        while waiting or running:
            ready = [t for t in waiting if all(d in results for d in t.deps)]
            ready.sort(key=lambda t: (-prio[t.key], order[t.key]))
            for t in ready[: max(workers - len(running), 0)]:
                waiting.remove(t)
                running[ex.submit(t.fn, *t.args, *(results[d] for d in t.deps))] = t.key
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=lambda f: order[running[f]]):
                key = running.pop(f)
                results[key] = f.result()
                if on_done is not None:
                    on_done(key, results[key])
    finally:
        ex.shutdown(cancel_futures=True)
    return results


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
