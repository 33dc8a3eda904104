"""The tower in its fore-aft plane only: the same model without its side-side hinges, for simulations whose loads
are all fore-aft (the hybrid test: the actuator and the ideal loading system push along x).

Why it is the same motion: each joint of the chain is a fore-aft hinge (about y) followed by a side-side hinge
(about x). Started at rest with no side-side load, the side-side hinges stay exactly at zero: the body rotates
about y only (omega = (0, w_y, 0)), so Euler's equations give no moment about x (the gyroscopic term
(I_zz - I_yy) w_y w_z vanishes with w_z = 0), gravity acts in the x-z plane and the springs and dampers of the
side-side hinges see zero angle and rate. MuJoCo keeps them at 0.0 exactly (``tests/test_tower_planar.py``), so
removing them leaves the fore-aft equations as they were; only the summation order of the smaller mass matrix
changes (a few 1e-12 relative in the tower-top displacement, the metrics within 1e-9: the same test). The
physics step then costs ~40 % less (nv 21 -> 11 with the loading hardware, 20 -> 10 without).

The modal analysis, the tuning and the stability model keep the full model (``TowerModel.model``); only the rig
that is stepped (``rthm_mj.physical.PhysicalSubstructure``) takes this one.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict

import mujoco

from rthm_mj.tower import names
from rthm_mj.tower.build import TowerModel

_CACHE: OrderedDict[str, tuple[mujoco.MjModel, str]] = OrderedDict()
_CACHE_SIZE = 8  # a run builds two towers (test rig, reference); a sweep worker a few more


def fore_aft_model(tm: TowerModel) -> TowerModel:
    """``tm`` without its side-side hinges (``xml`` and ``model`` both; tuning, tower and loading those of ``tm``).
    Compiled once per model text and process."""
    hit = _CACHE.get(tm.xml)
    if hit is None:
        spec = mujoco.MjSpec.from_string(tm.xml)
        for i in range(tm.tower.segments):
            spec.delete(spec.joint(names.ss_joint(i)))
        xml = spec.to_xml()
        hit = _CACHE[tm.xml] = (mujoco.MjModel.from_xml_string(xml), xml)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    _CACHE.move_to_end(tm.xml)
    return dataclasses.replace(tm, model=hit[0], xml=hit[1])
