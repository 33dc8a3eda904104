"""Look-ahead of the numerical substructure: the rotor thrust a few steps ahead, the rotor left untouched.

The wind is a frozen field known ahead, and the rotor's state is explicit; so, as in Azcona et al. (2014, 2019)
("calculate the next step in advance"), the substructure can compute its thrust one loop delay ahead and hand it
to the loading system's compensator instead of the compensator extrapolating it. ``preview_thrust`` saves the
state (``RotorSnapshot``), runs the rotor's own step code ahead under an extrapolated tower-top velocity, and puts
the state back; the real step that follows is bit for bit the step it would have been.

Two forms (lead L steps after the last step's sample, i.e. the sample the L-th next real step would return):

* ``exact=True``: L real steps (L BEM solves). With the true future hub velocity it *is* the future thrust.
* ``exact=False`` (the cheap form, one BEM solve per lead): the first L - 1 steps advance the controller and
  drivetrain only (``coast``), the aerodynamic torque held at the last step's value; the last step solves the BEM
  in the wind at the lead time, at the coasted azimuth, rotor speed and pitch. The torque held over L - 1 steps
  (0.19 s full scale at L = 2) moves the rotor speed by (dQ dt / J) per step: for the NREL 5 MW (J = 4.4e7 kg m^2)
  a 100 kN m torque error gives 2e-4 rad/s, far below what the thrust feels (measured in the tests and by
  ``benchmarks/bench_preview.py``).

Hub velocity over the lead, from the latest velocity v and acceleration a measured at the tower top (full scale):
v_k = v + a t_k (t_k = k dt), or, given the frequency of the tower mode that dominates the tower-top motion
(``mode_hz``), the free oscillation at that frequency through v and a, v_k = v cos(w t_k) + (a / w) sin(w t_k)
(its limit w -> 0 is the straight line). On LC2 the oscillation form halves the displacement error that the
straight line leaves at a lead of 2 steps (0.19 s full scale, 0.39 rad of the 0.32 Hz mode: the line misses it by
(w t)^2 / 2 = 8 %). Full scale, SI; pure numerics.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from rthm_mj.aero.arrays import immutable

# the objects of a substructure whose attributes hold its state (the wind and the turbine data are read-only)
_PARTS = ("drivetrain", "controller", "rotor")


_SCALARS = (int, float, bool, complex, str, np.generic, type(None))


#: what an attribute of each type is to a snapshot: 0 structure, 1 a value, 2 an array (``isinstance`` depends on
#: the type alone, so it is looked up once per type: a snapshot runs at every look-ahead)
_KIND: dict[type, int] = {}


def _kind(t: type) -> int:
    k = 2 if issubclass(t, np.ndarray) else 1 if issubclass(t, _SCALARS) else 0
    _KIND[t] = k
    return k


def _copy_state(obj) -> dict:
    """The instance attributes that hold values (arrays, copied unless fixed: they may be updated in place;
    scalars). Other objects (the parts themselves, parameter sets, tables, the wind) are structure, not state.
    The generic scan, for a part that does not declare its state (``SNAPSHOT_STATE``)."""
    out = {}
    kinds = _KIND
    for k, v in vars(obj).items():
        kind = kinds.get(type(v))
        if kind is None:
            kind = _kind(type(v))
        if kind == 1:
            out[k] = v
        elif kind == 2:
            out[k] = v if immutable(v) else v.copy()  # kept by reference where it cannot change in place
    return out


def _copy_declared(obj, names: tuple[str, ...]) -> dict:
    """The attributes ``names`` of ``obj``, arrays copied (a declared state array is updated in place)."""
    out = {}
    for k in names:
        v = getattr(obj, k)
        out[k] = v.copy() if type(v) is np.ndarray else v
    return out


def state_of(obj) -> dict:
    """What a snapshot saves of one part: its declared ``SNAPSHOT_STATE`` (a class attribute naming every
    attribute that a step changes), else every value attribute (``_copy_state``). A part that declares its state
    is held to it by a test that steps it and looks for any other value that moved
    (``tests/test_aero_preview.py``); the declaration saves the scan of ~60 attributes at every look-ahead."""
    names = getattr(type(obj), "SNAPSHOT_STATE", None)
    return _copy_state(obj) if names is None else _copy_declared(obj, names)


class RotorSnapshot:
    """The values held by the substructure and by its stateful parts (drivetrain, controller, BEM rotor): each
    part's declared state (``state_of``), arrays copied. A snapshot of one rotor can be applied to another of the
    same configuration (a twin).

    The BEM's fast kernel (``RotorBEM._fast``) and the compiled step hold constants (a 9 MB polar table) and
    per-solve scratch that is rewritten before every use, no state carried between steps: they are not copied
    (the bit-for-bit tests guard this). The wind gather's cache (``AeroSubstructure._gather``) is keyed by the
    instant and azimuth it was made for, so it needs no restoring either."""

    __slots__ = ("_states",)

    def __init__(self, states: dict[str, dict]):
        self._states = states

    @staticmethod
    def _objects(sub) -> dict:
        return {"": sub, **{name: getattr(sub, name) for name in _PARTS}}

    @classmethod
    def of(cls, sub) -> RotorSnapshot:
        return cls({name: state_of(o) for name, o in cls._objects(sub).items()})

    def apply(self, sub, *, keep: bool = True) -> None:
        """Put the values back into ``sub``. ``keep=False``: hand the saved arrays over instead of copying them
        again (the snapshot is then spent: the look-ahead's own snapshot, used once)."""
        for name, obj in self._objects(sub).items():
            state = self._states[name]
            if keep:
                state = {
                    k: (v.copy() if isinstance(v, np.ndarray) and not immutable(v) else v) for k, v in state.items()
                }
            vars(obj).update(state)
        if not keep:
            self._states = None


def _check_leads(leads) -> list[int]:
    try:
        out = [int(k) for k in leads]
    except (TypeError, ValueError):
        raise ValueError(f"leads must be a sequence of whole steps >= 1, got {leads!r}") from None
    if not out or any(k < 1 or k != float(j) for k, j in zip(out, leads, strict=True)) or out != sorted(set(out)):
        raise ValueError(f"leads must be increasing whole steps >= 1, got {list(leads)!r}")
    if out[-1] > 100:
        raise ValueError(f"leads beyond 100 steps are not a look-ahead, got {out[-1]}")
    return out


def _plan(leads, mode_hz, dt: float) -> tuple[list[int], float]:
    """The checked leads and the angular frequency of the hub-velocity extrapolation (0 for the straight line)."""
    ks = _check_leads(leads)
    if mode_hz is not None and not (math.isfinite(mode_hz) and 0.0 < mode_hz < 0.5 / dt):
        raise ValueError(f"mode_hz must be in (0, {0.5 / dt:.4g}) Hz (below the step's Nyquist), got {mode_hz}")
    return ks, 0.0 if mode_hz is None else 2.0 * math.pi * float(mode_hz)


#: the same plan at every exchange of a loop (its leads and mode are fixed): checked once (a list, not to be
#: written to; a failed check is not cached and raises every time)
_plan_cached = functools.lru_cache(maxsize=64)(_plan)


def preview_thrust(
    sub,
    leads: Sequence[int],
    hub_velocity_mps: float,
    hub_acceleration_mps2: float = 0.0,
    *,
    exact: bool = False,
    mode_hz: float | None = None,
) -> np.ndarray:
    """Thrust (N, full scale) of the substructure ``sub`` (``AeroSubstructure``) at each of ``leads`` steps after
    its last sample, with the hub (tower top) moving as in the module docstring; ``sub`` is left exactly as it was.

    Needs one real step first (the held torque of the cheap form is the last step's)."""
    dt = sub.dt_s
    try:
        ks, w = _plan_cached(tuple(leads), mode_hz, dt)
    except TypeError:  # not a sequence of hashable numbers: the plain check names what is wrong
        ks, w = _plan(leads, mode_hz, dt)
    v0, a0 = float(hub_velocity_mps), float(hub_acceleration_mps2)
    if not (math.isfinite(v0) and math.isfinite(a0)):
        raise ValueError(
            f"hub velocity and acceleration must be finite, got {hub_velocity_mps}, {hub_acceleration_mps2}"
        )
    torque = sub.last_torque_Nm
    if not exact and not math.isfinite(torque):
        raise ValueError("preview needs one real step first (the cheap form holds the last step's torque)")

    def hub_v(k: int) -> float:
        t = k * dt
        return v0 + a0 * t if w == 0.0 else v0 * math.cos(w * t) + a0 / w * math.sin(w * t)

    out = np.empty(len(ks))
    if ks == [1]:  # one step ahead: the loads of the present state, nothing to advance or put back
        quick = getattr(sub, "thrust_ahead", None)
        thrust = None if quick is None else quick(hub_v(1))
        if thrust is not None:
            out[0] = thrust
            return out
    last = len(ks) - 1
    snap = sub.snapshot()
    try:
        done = 0  # steps run ahead so far
        for n, k in enumerate(ks):
            while done < k - 1:
                done += 1
                if exact:
                    sub.step(hub_v(done))
                else:
                    sub.coast(torque)
            done += 1
            if n == last:  # the last lead's thrust is all that is left to know: its step's loads, no advance
                out[n] = sub.loads_ahead(hub_v(done))[0]
                break
            s = sub.step(hub_v(done))
            out[n] = s.thrust_N
            torque = s.torque_Nm
    finally:
        snap.apply(sub, keep=False)
    return out
