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
that is stepped (``rthm_mj.physical.PhysicalSubstructure``) takes this one, built by
``rthm_mj.tower.stepped.stepped_model``.
"""

from __future__ import annotations

import mujoco

from rthm_mj.tower import names


def drop_side_side(spec: mujoco.MjSpec, segments: int) -> None:
    """Delete the side-side hinge of each of ``segments`` segments from ``spec`` (in place)."""
    for i in range(segments):
        spec.delete(spec.joint(names.ss_joint(i)))
