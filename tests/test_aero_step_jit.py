"""The rotor step in one compiled call (rthm_mj.aero.step_jit) against the substructure's own path around the
compiled BEM (``compiled=False``): the same samples, warm-start state and counts to the last bit, step after step
with look-aheads between them, in every control mode; where it does not apply it hands over (the same errors,
the same bracketed solves); a whole load case gives the same record bit for bit."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from rthm_mj.aero import step_jit
from rthm_mj.aero.bem import RotorBEM, bracket_jit, fallback_jit, jit, residual, solver
from rthm_mj.aero.compiled import sources_digest
from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.wind import SteadyWind, WindField, gather, kaimal_field

DISABLED = os.environ.get("RTHM_MJ_NUMBA", "1") == "0"
needs_numba = pytest.mark.skipif(DISABLED, reason="RTHM_MJ_NUMBA=0: the numpy path runs")
DT = 0.01 * math.sqrt(90.0)  # full-scale step of the 100 Hz model-scale exchange


@pytest.fixture(scope="module")
def field():
    return kaimal_field(11.4, 17.0, 90.0, 0.05, seed=5)


def _hub_v(i: int) -> float:
    return 0.3 * math.sin(0.2 * i) + 0.05 * math.sin(1.3 * i)


def _twins(turbine, wind, **kw):
    a = AeroSubstructure(turbine, wind, DT, **kw)
    b = AeroSubstructure(turbine, wind, DT, compiled=False, **kw)
    assert a._compiled is not None and b._compiled is None
    return a, b


def _same_state(a, b):
    assert np.array_equal(a.rotor.phi, b.rotor.phi)
    assert (a.rotor._slope is None) == (b.rotor._slope is None)
    if a.rotor._slope is not None:
        assert np.array_equal(a.rotor._slope, b.rotor._slope)
    assert a.rotor.n_residual_evals == b.rotor.n_residual_evals
    assert a.rotor.n_secant_fallbacks == b.rotor.n_secant_fallbacks
    ca, cb = a.controller, b.controller  # the compiled controller (a) and the Python one (b): the same state
    assert ca.compiled and not cb.compiled
    assert all(getattr(ca, k) == getattr(cb, k) for k in type(ca).SNAPSHOT_STATE)
    assert vars(a.drivetrain) == vars(b.drivetrain)


@needs_numba
@pytest.mark.parametrize("kind", [{}, {"pitch_control": False}, {"fixed_rpm": 12.1}])
def test_compiled_step_is_the_python_path_bit_for_bit(turbine, field, kind):
    a, b = _twins(turbine, field, **kind)
    for i in range(300):
        assert a.step(_hub_v(i)) == b.step(_hub_v(i))  # every field of the sample, exactly
        acc = 0.4 * math.cos(0.2 * i)
        for leads, exact in (([1], False), ([2], False), ([1, 3], True)):
            pa = a.preview(leads, _hub_v(i), acc, exact=exact, mode_hz=0.3)
            pb = b.preview(leads, _hub_v(i), acc, exact=exact, mode_hz=0.3)
            assert np.array_equal(pa, pb)
    _same_state(a, b)
    assert a._gather[0] == (0.0, 0.0)  # the compiled step ran: the Python path gathered the wind at reset only


@needs_numba
def test_compiled_step_in_a_non_periodic_field_and_past_its_end(turbine, field):
    short = WindField(
        field.u[:200], field.v[:200], field.w[:200], field.y_m, field.z_m, field.dt_s, 90.0, 11.4, periodic=False
    )
    a, b = _twins(turbine, short)
    errors = []
    for sub in (a, b):
        with pytest.raises(ValueError, match="outside the non-periodic wind record") as e:
            for i in range(2000):
                s = sub.step(_hub_v(i))
                if sub is a:
                    assert s == b.step(_hub_v(i))
        errors.append((str(e.value), sub.time_s))
    assert errors[0] == errors[1]  # the same step fails, with the same message


@needs_numba
def test_a_rotor_larger_than_the_grid_is_named_as_without_the_compiled_step(turbine, field):
    # the grid's outer columns cut off: 121 m wide, the blade tips (126 m across) leave it at the sides
    cut = slice(1, -1)
    f = field
    narrow = WindField(f.u[:, cut], f.v[:, cut], f.w[:, cut], f.y_m[cut], f.z_m, f.dt_s, 90.0, 11.4)
    a, b = _twins(turbine, narrow)
    messages = []
    for sub in (a, b):
        with pytest.raises(ValueError, match="outside the wind grid") as e:
            for i in range(100):
                sub.step(_hub_v(i))
        messages.append(str(e.value))
    assert messages[0] == messages[1]


@needs_numba
def test_where_the_secant_needs_the_bracketed_solve_the_compiled_step_solves_it_as_the_python_path(
    turbine, field, monkeypatch
):
    """The bracketed fallback runs inside the compiled step (``bem.fallback_jit``): the Python path's numbers and
    counts, and the rotor's own ``loads`` is never called for it."""
    a, b = _twins(turbine, field)

    def no_python_path(*args, **kw):
        raise AssertionError("the compiled step handed a fallback to RotorBEM.loads")

    monkeypatch.setattr(a.rotor, "loads", no_python_path)
    maxit = solver.SECANT_MAXIT
    for i in range(20):
        assert a.step(_hub_v(i)) == b.step(_hub_v(i))
    monkeypatch.setattr(solver, "SECANT_MAXIT", 1)  # the warm secant cannot converge: every step falls back
    for i in range(20, 30):
        assert a.step(_hub_v(i)) == b.step(_hub_v(i))
    assert a.rotor.n_secant_fallbacks == b.rotor.n_secant_fallbacks >= 10
    monkeypatch.setattr(solver, "SECANT_MAXIT", maxit)
    # a previous root outside Ning's first interval: the warm step declines (status 0), the bracketed solve runs
    for sub in (a, b):
        sub.rotor.phi = sub.rotor.phi.copy()
        sub.rotor.phi[5] = -0.3
    for i in range(30, 60):
        assert a.step(_hub_v(i)) == b.step(_hub_v(i))
    _same_state(a, b)


def test_compiled_step_applies_only_where_it_reproduces_the_path(turbine, field):
    steady = AeroSubstructure(turbine, SteadyWind(11.4, shear_exponent=0.2), DT)
    assert steady._compiled is None  # a wind with its own u_at: the Python path samples it

    class Gusty(WindField):
        def uvw_at(self, t_s, y_m, z_m, x_m=None):
            u, v, w = super().uvw_at(t_s, y_m, z_m, x_m)
            return u + 1.0, v, w

    gusty = Gusty(field.u, field.v, field.w, field.y_m, field.z_m, field.dt_s, 90.0, 11.4)
    assert AeroSubstructure(turbine, gusty, DT)._compiled is None
    sub = AeroSubstructure(turbine, field, DT)
    sub.rotor = RotorBEM(turbine, kernel="numpy")
    sub.reset()
    assert sub._compiled is None  # the numpy BEM: nothing compiled to reproduce
    assert (AeroSubstructure(turbine, field, DT)._compiled is None) == DISABLED


@needs_numba
def test_the_kernel_cache_key_follows_the_files_it_calls_into():
    """numba invalidates a cached kernel when its own file changes only: the step kernel carries the digest of
    the BEM's and the gather's sources (the files it calls into) in its closure, which numba hashes into its key."""
    cells = [c.cell_contents for c in step_jit.step_loads.py_func.__closure__]
    assert cells == [sources_digest(jit, gather, fallback_jit, bracket_jit, residual, solver)]
    other = step_jit._make_step_loads("another digest")
    assert other.__code__.co_code == step_jit.step_loads.py_func.__code__.co_code
    assert sources_digest(jit) != sources_digest(jit, gather)


@needs_numba
def test_the_bem_kernels_cache_keys_follow_the_constants_they_read():
    """The warm step and the residual read constants of other files (the solver's tolerances, Buhl's threshold);
    a caller compiled after those change links the callees' cached code, so each carries their digest too, as
    the bracketed and fallback kernels do."""
    want = [sources_digest(residual, solver)]
    for kernel in (jit._resid_1, jit._warm_step):
        assert [c.cell_contents for c in kernel.py_func.__closure__] == want
    assert [c.cell_contents for c in bracket_jit._resid.py_func.__closure__] == [sources_digest(residual)]
    (cell,) = bracket_jit.bracketed.py_func.__closure__
    assert cell.cell_contents == sources_digest(solver, residual)
    (cell,) = fallback_jit.fallback.py_func.__closure__
    assert cell.cell_contents == sources_digest(bracket_jit, jit, residual, solver)


def _record(cfg, compiled: bool):
    from rthm_mj import virtual_test as vt

    real = vt.make_rotor

    def make_rotor(c, w):
        r = real(c, w)
        if not compiled:
            r._compiled = None
        return r

    saved, vt.make_rotor = vt.make_rotor, make_rotor
    try:
        return vt.run_test(cfg)
    finally:
        vt.make_rotor = saved


def _bit_for_bit(a, b):
    assert a.test.status == b.test.status
    for run in ("test", "reference"):
        ca, cb = getattr(a, run).channels, getattr(b, run).channels
        assert ca.keys() == cb.keys()
        for k in ca:
            if not k.startswith("StepWall"):
                np.testing.assert_array_equal(ca[k], cb[k], err_msg=f"{run} {k}")
    for k in ("rot_thrust", "tower_top_displacement"):
        assert a.metrics[k] == b.metrics[k]


@needs_numba
@pytest.mark.parametrize(
    "lc, duration",
    [(2, 40.0), pytest.param(1, 380.0, marks=pytest.mark.slow), pytest.param(2, 380.0, marks=pytest.mark.slow)],
)
def test_a_load_case_gives_the_same_record_with_and_without_the_compiled_step(lc, duration):
    from rthm_mj.loadcases import load_case

    cfg = load_case(lc, duration_full_s=duration)  # the default compensator: its look-ahead runs every exchange
    _bit_for_bit(_record(cfg, True), _record(cfg, False))
