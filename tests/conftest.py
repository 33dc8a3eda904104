"""Fixtures shared by the test modules."""

from __future__ import annotations

import pytest

from rthm_mj.aero.turbine import load_turbine


@pytest.fixture(scope="module")
def turbine():
    """The NREL 5 MW turbine of the package data (module scope: a module's tests share one, as each module did
    with its own copy of this fixture)."""
    return load_turbine()
