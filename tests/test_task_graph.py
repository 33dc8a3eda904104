"""The task graph behind `rthm table` (issue 12): dependencies reach their users, serial and worker runs give the
same results, the longest remaining chain goes first, a failing task's exception comes back, and the stash hands
large arrays to worker processes read-only and removes its files."""

from __future__ import annotations

import operator
import os
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np
import pytest

from rthm_mj.task_graph import Stash, Task, _priorities, run_graph


def _graph():
    return [
        Task("a", operator.add, (1, 2), cost=2.0),
        Task("b", operator.mul, (10,), ("a",), cost=1.0),
        Task("c", operator.sub, (), ("b", "a"), cost=3.0),
        Task("d", operator.neg, (7,), cost=0.5),
    ]


def test_serial_and_workers_give_the_same_results_and_report_each_task():
    seen = []
    serial = run_graph(_graph(), 1, lambda k, v: seen.append((k, v)))
    assert serial == {"a": 3, "b": 30, "c": 27, "d": -7}
    assert seen == list(serial.items())  # serially: in the order given
    for workers in (2, 3):  # this process and 1 or 2 spawned ones
        seen.clear()
        assert run_graph(_graph(), workers, lambda k, v: seen.append((k, v))) == serial
        assert sorted(seen) == sorted(serial.items())


def test_the_longest_remaining_chain_goes_first():
    assert _priorities(_graph()) == {"a": 6.0, "b": 4.0, "c": 3.0, "d": 0.5}


def test_a_failing_task_raises_its_exception():
    tasks = [Task("ok", operator.add, (1, 1)), Task("bad", operator.truediv, (1, 0)), Task("x", abs, (), ("bad",))]
    for workers in (1, 2):
        with pytest.raises(ZeroDivisionError):
            run_graph(tasks, workers)


@pytest.mark.parametrize(
    "tasks, match",
    [
        ([Task("a", abs, (1,)), Task("a", abs, (2,))], "twice"),
        ([Task("b", abs, (), ("a",)), Task("a", abs, (1,))], "not given before"),
    ],
)
def test_bad_graphs_are_refused(tasks, match):
    with pytest.raises(ValueError, match=match):
        run_graph(tasks)


def test_stash_shares_arrays_with_workers_read_only_and_cleans_up():
    data = {"u": np.arange(1000.0).reshape(10, 100), "v": np.linspace(0.0, 1.0, 7), "name": "x"}
    stash = Stash(shared=True)
    try:
        stash.put("field", data)
        with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as ex:
            got = ex.submit(stash.get, "field").result()  # mapped in a worker process, sent back
        assert got["name"] == "x"
        for k in ("u", "v"):
            np.testing.assert_array_equal(got[k], data[k])
        other = Stash.__new__(Stash)  # this process, as a worker sees it: read from the mapped file
        other.token, other.folder = "other", stash.folder
        mapped = other.get("field")
        np.testing.assert_array_equal(mapped["u"], data["u"])
        assert not mapped["u"].flags.writeable and mapped["u"].ctypes.data % 64 == 0
        folder = stash.folder
    finally:
        stash.close()
    assert not os.path.exists(folder)
    local = Stash(shared=False)
    local.put("a", data)
    assert local.get("a") is data and local.folder is None
    local.close()
    with pytest.raises(KeyError):
        local.get("a")


def _modules_loaded(names):
    import sys

    return [n for n in names if n in sys.modules]


def test_a_pool_started_early_has_imported_its_modules_and_run_graph_uses_and_ends_it():
    from rthm_mj.task_graph import start_pool

    assert start_pool(1, ("json",)) is None  # no spawned worker for one process
    pool = start_pool(2, ("colorsys", "fractions"))
    # the worker imported the preload at its start, before any task of the graph
    assert pool.submit(_modules_loaded, ("colorsys", "fractions")).result(timeout=60) == ["colorsys", "fractions"]
    assert run_graph(_graph(), 2, pool=pool) == run_graph(_graph(), 1)
    with pytest.raises(RuntimeError):  # shut down by run_graph, as a pool it made
        pool.submit(abs, 1)


def test_a_table_refused_before_its_tasks_ends_the_pool_it_was_given():
    from rthm_mj.errors import ConfigError
    from rthm_mj.table import compute_table
    from rthm_mj.task_graph import start_pool

    pool = start_pool(2)
    with pytest.raises(ConfigError, match="oracle"):
        compute_table(lcs=[2], workers=2, oracle="yes", pool=pool)
    with pytest.raises(RuntimeError):
        pool.submit(abs, 1)
