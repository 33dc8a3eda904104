"""The model the rig steps (``rthm_mj.physical.PhysicalSubstructure``): the tower's model in the planes it
simulates (``rthm_mj.tower.planar``), without the elements that only draw it.

Every geom of the tower is visual (contype = conaffinity = 0, contacts disabled, and every inertia given
explicitly: ``inertiafromgeom="false"`` in ``models/tower.xml``), and its camera and light are for a viewer. Yet
MuJoCo places each of them at every physics step (``mj_kinematics``, ``mj_camlight``): 16 geoms, a camera and a
light, ~5 % of a step of the 10-segment rig (measured 4.50 -> 4.28 us a step, ``tests/test_tower_stepped.py``
checks the step itself). Nothing of the dynamics or of the sensors reads them (the sensors are at sites and
joints, kept), so the stepped model moves bit for bit as the full one. The full model (``TowerModel.model``)
keeps them for a viewer, the modal analysis and the tuning.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict

import mujoco

from rthm_mj.tower.build import TowerModel
from rthm_mj.tower.planar import drop_side_side

_CACHE: OrderedDict[tuple[str, bool], tuple[mujoco.MjModel, str]] = OrderedDict()
_CACHE_SIZE = 8  # a run builds two towers (test rig, reference); a sweep worker a few more


def drop_drawing(spec: mujoco.MjSpec) -> None:
    """Delete every geom, camera and light of ``spec`` (in place): the elements that only draw the model."""
    for items in (spec.geoms, spec.cameras, spec.lights):
        for item in list(items):
            spec.delete(item)


def stepped_model(tm: TowerModel, fore_aft: bool) -> TowerModel:
    """``tm`` as the rig steps it: without its side-side hinges where ``fore_aft``, without its geoms, camera and
    light (``xml`` and ``model`` both; tuning, tower and loading those of ``tm``). Compiled once per model text,
    planes and process."""
    key = (tm.xml, bool(fore_aft))
    hit = _CACHE.get(key)
    if hit is None:
        spec = mujoco.MjSpec.from_string(tm.xml)
        if fore_aft:
            drop_side_side(spec, tm.tower.segments)
        drop_drawing(spec)
        xml = spec.to_xml()
        hit = _CACHE[key] = (mujoco.MjModel.from_xml_string(xml), xml)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    _CACHE.move_to_end(key)
    return dataclasses.replace(tm, model=hit[0], xml=hit[1])
