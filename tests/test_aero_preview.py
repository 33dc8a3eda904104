"""The rotor's look-ahead (rthm_mj.aero.preview): it never changes the rotor, the exact form *is* the future thrust
of a twin rotor advanced for real under the same hub velocity, and the cheap form stays close to it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rthm_mj.aero.bem.rotor import RotorBEM
from rthm_mj.aero.controller import BaselineController
from rthm_mj.aero.preview import RotorSnapshot, _copy_state
from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.wind import kaimal_field

DT = 0.01 * math.sqrt(90.0)  # full-scale step of the 100 Hz model-scale exchange


@pytest.fixture(scope="module")
def field():
    # above rated (pitch control active), turbulent: the thrust is rough at the exchange rate
    return kaimal_field(18.0, 14.0, 120.0, 0.05, seed=3, ny=9, nz=9, grid_width_m=145.0, grid_height_m=145.0)


def _hub_v(i: int) -> float:
    return 0.15 * math.sin(0.21 * i) + 0.05 * math.sin(1.3 * i)  # a tower-top motion with a fast part


KINDS = {
    "pitch control": {},
    "fixed pitch": {"pitch_control": False},
    "fixed rpm": {"fixed_rpm": 12.1},
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_preview_leaves_the_rotor_bit_for_bit_unchanged(turbine, field, kind):
    a = AeroSubstructure(turbine, field, DT, **KINDS[kind])
    b = AeroSubstructure(turbine, field, DT, **KINDS[kind])
    for i in range(150):
        sa, sb = a.step(_hub_v(i)), b.step(_hub_v(i))
        assert sa == sb  # every field, exactly
        a.preview([3], _hub_v(i), 0.4)
        a.preview([1], _hub_v(i), 0.2)  # the last lead's loads only, no step: the warm start still put back
        a.preview([1, 2, 4], _hub_v(i), -0.3, exact=True)
    assert a.drivetrain.omega_rad_s == b.drivetrain.omega_rad_s
    assert a.controller.int_speed_err == b.controller.int_speed_err
    assert np.array_equal(a.rotor.phi, b.rotor.phi)


@pytest.mark.parametrize("kind", list(KINDS))
def test_exact_preview_is_the_thrust_of_a_twin_advanced_for_real(turbine, field, kind):
    a = AeroSubstructure(turbine, field, DT, **KINDS[kind])
    for i in range(60):
        a.step(_hub_v(i))
    v0, acc = 0.12, 0.35  # hub velocity v0 + acc k dt over the lead
    leads = [1, 2, 3, 5]
    pv = a.preview(leads, v0, acc, exact=True)
    twin = AeroSubstructure(turbine, field, DT, **KINDS[kind])
    twin.restore(a.snapshot())
    real = [twin.step(v0 + acc * k * DT).thrust_N for k in range(1, 6)]
    # the same code on the same state: equal to the last bit
    assert list(pv) == [real[k - 1] for k in leads]


@pytest.mark.parametrize("kind", list(KINDS))
def test_one_step_look_ahead_needs_no_snapshot_and_gives_the_snapshot_paths_thrust(turbine, field, kind, monkeypatch):
    """Lead 1 is the loads of the present state: the compiled step computes them without touching the rotor
    (``AeroSubstructure.thrust_ahead``), so no snapshot is taken; the number is the snapshot path's (``compiled=
    False``), to the last bit, also where the warm step declines and the bracketed fallback solves it."""
    a = AeroSubstructure(turbine, field, DT, **KINDS[kind])
    b = AeroSubstructure(turbine, field, DT, compiled=False, **KINDS[kind])

    def no_snapshot():
        raise AssertionError("a one-step look-ahead took a snapshot")

    monkeypatch.setattr(a, "snapshot", no_snapshot)
    for i in range(40):
        assert a.step(_hub_v(i)) == b.step(_hub_v(i))
        if i == 20:  # a previous root outside Ning's first interval: the fallback solves the look-ahead
            for sub in (a, b):
                sub.rotor.phi = sub.rotor.phi.copy()
                sub.rotor.phi[7] = -0.2
        before = {name: _copy_state(o) for name, o in RotorSnapshot._objects(a).items()}
        pa = a.preview([1], _hub_v(i), 0.3, mode_hz=0.3)
        pb = b.preview([1], _hub_v(i), 0.3, mode_hz=0.3)
        assert list(pa) == list(pb)
        after = {name: _copy_state(o) for name, o in RotorSnapshot._objects(a).items()}
        assert all(not _moved(before[k], after[k]) for k in before), "the look-ahead moved the rotor's state"
    assert a.rotor.n_residual_evals == b.rotor.n_residual_evals


def _values(obj) -> dict:
    """Every value attribute of ``obj`` (the generic scan), arrays copied."""
    return _copy_state(obj)


def _moved(before: dict, after: dict) -> set:
    out = set(before.keys() ^ after.keys())
    for k in before.keys() & after.keys():
        a, b = before[k], after[k]
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            same = isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=True)
        else:
            same = a == b or (a != a and b != b)  # NaN: unchanged
        if not same:
            out.add(k)
    return out


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("kind", list(KINDS))
def test_the_declared_state_holds_everything_a_step_changes(turbine, field, kind, compiled):
    """Each part declares what a step changes (``SNAPSHOT_STATE``, what a snapshot saves); stepping it, with
    look-aheads, moves no other value attribute (save the declared scratch). State added to a part later without
    its declaration fails here, instead of a look-ahead silently leaking into the run."""
    a = AeroSubstructure(turbine, field, DT, compiled=compiled, **KINDS[kind])
    parts = RotorSnapshot._objects(a)
    moved = {name: set() for name in parts}
    for i in range(80):
        before = {name: _values(o) for name, o in parts.items()}
        a.step(_hub_v(i))
        if i % 3 == 0:
            a.preview([2], _hub_v(i), 0.3)
        for name, o in parts.items():
            moved[name] |= _moved(before[name], _values(o))
    for name, o in parts.items():
        declared = set(type(o).SNAPSHOT_STATE) | set(getattr(type(o), "SNAPSHOT_SCRATCH", ()))
        assert moved[name] <= declared, (name or "substructure", moved[name] - declared)
    # and the declaration is not stale: every name is an attribute, and the main ones did move
    for o in parts.values():
        for k in type(o).SNAPSHOT_STATE:
            getattr(o, k)
    assert {"time_s", "last_torque_Nm"} <= moved[""]
    assert "phi" in moved["rotor"] and "azimuth_rad" in moved["drivetrain"]


def test_a_snapshot_copies_the_declared_arrays_and_scans_a_part_that_declares_nothing(turbine, field):
    """Declared arrays are copied (the warm start changes in place or is replaced); a part without a declaration
    (a user's own controller, say) has every value attribute saved, arrays copied unless they cannot change in
    place (read-only, and so is what they view)."""

    class OwnController(BaselineController):
        SNAPSHOT_STATE = None  # the generic scan

    a = AeroSubstructure(turbine, field, DT)
    own = OwnController(turbine.controller, DT)
    vars(own).update(vars(a.controller))
    a.controller = own
    a.step(0.0)
    base = np.zeros(3)
    view = base[:]
    view.flags.writeable = False  # read-only, but its base is not: it can still change
    own.extra_state = 1.5
    own.extra_array = np.ones(2)
    own.extra_view = view
    fixed = np.ones(2)
    fixed.flags.writeable = False
    vars(own)["extra_fixed"] = fixed  # (set through vars: vulture reads only attribute syntax)
    snap = a.snapshot()
    kept = snap._states
    assert kept["rotor"]["phi"] is not a.rotor.phi and np.array_equal(kept["rotor"]["phi"], a.rotor.phi)
    assert set(kept["rotor"]) == set(RotorBEM.SNAPSHOT_STATE)
    assert kept["controller"]["extra_fixed"] is fixed  # by reference
    own.extra_state = -1.0
    own.extra_array[:] = 7.0
    base[:] = 9.0
    a.rotor.phi[:] = 0.0
    a.restore(snap)
    assert own.extra_state == 1.5
    assert own.extra_array.tolist() == [1.0, 1.0]
    assert own.extra_view.tolist() == [0.0, 0.0, 0.0]
    assert np.array_equal(a.rotor.phi, kept["rotor"]["phi"]) and a.rotor.phi is not kept["rotor"]["phi"]


def test_twin_from_a_snapshot_steps_like_the_original(turbine, field):
    a = AeroSubstructure(turbine, field, DT)
    for i in range(40):
        a.step(_hub_v(i))
    twin = AeroSubstructure(turbine, field, DT)
    twin.restore(a.snapshot())
    for i in range(40, 80):
        assert a.step(_hub_v(i)) == twin.step(_hub_v(i))


def test_cheap_preview_is_close_to_the_exact_one(turbine, field):
    """The cheap form holds the aerodynamic torque over the first L - 1 steps; the thrust it gives differs from
    the exact preview by far less than the thrust's own variation over the lead (what the preview is for)."""
    a = AeroSubstructure(turbine, field, DT)
    err, change = [], []
    for i in range(400):
        s = a.step(_hub_v(i))
        if i >= 50 and i % 5 == 0:
            exact = a.preview([3], _hub_v(i), 0.0, exact=True)[0]
            cheap = a.preview([3], _hub_v(i), 0.0)[0]
            err.append(cheap - exact)
            change.append(exact - s.thrust_N)
    rms_err = float(np.sqrt(np.mean(np.square(err))))
    rms_change = float(np.sqrt(np.mean(np.square(change))))
    # measured: ~1.5 % (the load cases' winds at L = 3: 0.2-1.7 % of the thrust std, benchmarks/bench_preview.py);
    # 5 % leaves room for a different BEM solver tolerance, and still makes the cheap form 20x better than no
    # look-ahead
    assert rms_err < 0.05 * rms_change, (rms_err, rms_change)


def test_bad_preview_arguments_are_refused(turbine, field):
    a = AeroSubstructure(turbine, field, DT)
    with pytest.raises(ValueError, match="one real step first"):
        a.preview([2], 0.0)
    a.step(0.0)
    for _ in range(2):  # the checked plan is cached by its leads and mode: a refused one is refused every time
        for leads in ([], [0], [2, 1], [1.5], [101], "x", [[1]], 3):
            with pytest.raises(ValueError, match="leads"):
                a.preview(leads, 0.0)
        for mode in (0.0, -1.0, math.nan, 0.5 / a.dt_s):
            with pytest.raises(ValueError, match="mode_hz"):
                a.preview([1], 0.0, mode_hz=mode)
    with pytest.raises(ValueError, match="finite"):
        a.preview([1], math.nan)
    # the same leads as a list, a tuple or floats: the same plan
    assert a.preview([1, 2], 0.1, mode_hz=0.3).tolist() == a.preview((1.0, 2.0), 0.1, mode_hz=0.3).tolist()
