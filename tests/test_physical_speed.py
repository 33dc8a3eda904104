"""The exchange's fast stepping (all substeps in one ``mj_step`` call, sensors skipped in the substeps) gives the
same state and sensor readings, bit for bit, as one ``mj_step`` per physics step with every sensor computed."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from rthm_mj.physical import _NO_CONSTRAINT, PhysicalSubstructure, _unconstrained
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.params import LoadingParams, TowerParams


def _plain_advance(phys: PhysicalSubstructure) -> None:
    """The straightforward exchange: one call per physics step, sensors on throughout."""
    m, d = phys.model, phys.data
    for _ in range(phys.n_substeps):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    phys._sample()


@pytest.mark.parametrize("planes", ["fore-aft", "both"])
@pytest.mark.parametrize("attached", [True, False])
def test_fast_exchange_is_bit_identical_to_one_call_per_physics_step(attached, planes):
    """Sensors and constraint stage skipped in the substeps (the tower has no constraint): the same numbers."""
    tm = build_tower(TowerParams.design(), LoadingParams() if attached else None)
    fast, plain = (PhysicalSubstructure(tm, 0.01, seed=3, planes=planes) for _ in range(2))
    assert fast.substep_disableflags & _NO_CONSTRAINT  # the constraint stage is skipped
    for p in (fast, plain):
        p.reset(preload_N=2.0)
    flags = fast.model.opt.disableflags
    for i in range(150):
        f = 2.0 + 0.8 * math.sin(0.3 * i)
        for p in (fast, plain):
            (p.set_command if attached else p.apply_ideal_force)(f)
        fast.advance()
        _plain_advance(plain)
        assert fast.read() == plain.read()
        np.testing.assert_array_equal(fast.data.qpos, plain.data.qpos)
        np.testing.assert_array_equal(fast.data.qvel, plain.data.qvel)
        np.testing.assert_array_equal(fast.data.act, plain.data.act)
    assert fast.model.opt.disableflags == flags  # the model's options are left as they were


def test_constraint_stage_is_kept_where_a_constraint_can_arise():
    tm = build_tower(TowerParams.design(), None)
    assert _unconstrained(tm.model)
    spec = mujoco.MjSpec.from_string(tm.xml)
    joint = spec.joints[0]
    joint.limited, joint.range = mujoco.mjtLimited.mjLIMITED_TRUE, [-1.0, 1.0]  # a joint limit
    xml = spec.to_xml()
    limited = dataclasses.replace(tm, xml=xml, model=mujoco.MjModel.from_xml_string(xml))
    assert not _unconstrained(limited.model)
    for planes in ("both", "fore-aft"):  # the constraint stage must run
        assert not PhysicalSubstructure(limited, 0.01, planes=planes).substep_disableflags & _NO_CONSTRAINT
