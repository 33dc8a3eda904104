"""`rthm table` uses the CPUs it may use by default, one process per load case at most (issue 12)."""

import os

import pytest

from rthm_mj.cli.table import default_workers


def test_given_workers_are_kept():
    assert default_workers(3, 5) == 3


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="CPU affinity is Linux-only")
def test_default_is_the_affinity_capped_by_the_load_cases():
    cpus = len(os.sched_getaffinity(0))
    assert default_workers(None, 5) == min(cpus, 5)
    assert default_workers(None, 1) == 1  # one load case of one test: one process, whatever the CPUs
    # one load case of three compensators: its tests run side by side after its reference (table task graph)
    assert default_workers(None, 1, 3) == min(cpus, 3)
