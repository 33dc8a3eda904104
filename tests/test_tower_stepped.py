"""The model the rig steps (``rthm_mj.tower.stepped``): without its geoms, camera and light it carries the same
bodies, joints, actuator and sensors, and moves bit for bit as the model that still has them."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.tower import names
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.params import LoadingParams, TowerParams
from rthm_mj.tower.planar import drop_side_side
from rthm_mj.tower.stepped import stepped_model


def _with_drawing(tm, fore_aft: bool) -> mujoco.MjModel:
    """The model the rig stepped before: its planes only, geoms, camera and light kept."""
    spec = mujoco.MjSpec.from_string(tm.xml)
    if fore_aft:
        drop_side_side(spec, tm.tower.segments)
    return spec.compile()


@pytest.mark.parametrize("fore_aft", [True, False])
@pytest.mark.parametrize("attached", [True, False])
def test_stepped_model_moves_bit_for_bit_as_the_model_with_its_drawing(attached, fore_aft):
    tm = build_tower(TowerParams.design(), LoadingParams() if attached else None)
    stepped = stepped_model(tm, fore_aft)
    assert stepped_model(tm, fore_aft).model is stepped.model  # compiled once
    m1, m0 = stepped.model, _with_drawing(tm, fore_aft)
    assert m1.ngeom == m1.ncam == m1.nlight == 0 and m0.ngeom > 0
    assert (m1.nbody, m1.njnt, m1.nu, m1.nsensor, m1.nsite) == (m0.nbody, m0.njnt, m0.nu, m0.nsensor, m0.nsite)
    for name in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "dof_damping", "jnt_stiffness"):
        np.testing.assert_array_equal(getattr(m1, name), getattr(m0, name), err_msg=name)
    d1, d0 = mujoco.MjData(m1), mujoco.MjData(m0)
    block = m1.body(names.TOP_BLOCK_BODY).id
    for k in range(3000):  # 1.5 s of a broadband load
        f = 1.0 + 0.5 * math.sin(0.07 * k) + 0.3 * math.sin(1.3 * k)
        for m, d in ((m1, d1), (m0, d0)):
            if attached:
                d.ctrl[0] = f
            else:
                d.xfrc_applied[block, 0] = f
            mujoco.mj_step(m, d)
    for name in ("qpos", "qvel", "act", "sensordata", "xpos", "cfrc_int"):
        np.testing.assert_array_equal(getattr(d1, name), getattr(d0, name), err_msg=name)


def test_the_rig_steps_the_stepped_model_and_keeps_the_full_one():
    tm = build_tower(TowerParams.design(), LoadingParams())
    phys = PhysicalSubstructure(tm, 0.01)
    assert phys.model is stepped_model(tm, True).model
    assert phys.tower_model is tm and tm.model.ngeom > 0  # the full model, for a viewer and the modal analysis
