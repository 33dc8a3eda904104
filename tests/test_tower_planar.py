"""The rig stepped in its fore-aft plane only (``rthm_mj.tower.planar``, ``rthm_mj.tower.stepped``): the
side-side hinges of the full model stay exactly at rest under the test's loads, the reduced model carries the same
fore-aft parameters, its readings follow the full model's to round-off, and a whole test gives the same
metrics."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from rthm_mj.errors import ConfigError
from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.tower import names
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.params import LoadingParams, TowerParams
from rthm_mj.tower.stepped import stepped_model


def _tower(attached: bool):
    return build_tower(TowerParams.design(), LoadingParams() if attached else None)


def _drive(phys: PhysicalSubstructure, attached: bool, n: int) -> np.ndarray:
    """Broadband fore-aft force (seeded) for ``n`` exchanges; the readings (disp, vel, acc, load cell, base
    moment) after each."""
    rng = np.random.default_rng(5)
    out = np.empty((n, 5))
    for i in range(n):
        f = 1.5 + 0.6 * rng.standard_normal()
        (phys.set_command if attached else phys.apply_ideal_force)(f)
        phys.advance()
        s = phys.read()
        out[i] = (s.top_disp_m, s.top_vel_mps, s.top_acc_mps2, s.load_cell_N, s.base_moment_Nm)
    return out


@pytest.mark.parametrize("attached", [True, False])
def test_side_side_plane_stays_exactly_at_rest_and_the_fore_aft_plane_is_unchanged(attached):
    tm = _tower(attached)
    full = PhysicalSubstructure(tm, 0.01, planes="both", force_noise_N=0.002, disp_noise_m=2e-6, seed=2)
    fa = PhysicalSubstructure(tm, 0.01, force_noise_N=0.002, disp_noise_m=2e-6, seed=2)
    assert fa.planes == "fore-aft" and fa.model.nv == full.model.nv - tm.tower.segments
    for p in (full, fa):
        p.reset(preload_N=1.5)
    a, b = _drive(full, attached, 1500), _drive(fa, attached, 1500)
    m, d = full.model, full.data
    ss = [m.joint(names.ss_joint(i)) for i in range(tm.tower.segments)]
    # exactly zero, not just small: the reduced model drops equations whose every term is 0.0
    assert all(d.qpos[j.qposadr[0]] == 0.0 and d.qvel[j.dofadr[0]] == 0.0 for j in ss)
    # the same fore-aft motion to round-off: the smaller mass matrix sums in another order (measured <= 1e-11 of
    # each reading's range over 15 s; the noise draws are the same sequence)
    scale = np.max(np.abs(a), axis=0)
    assert np.max(np.abs(a - b) / scale) < 1e-9


def test_reduced_model_carries_the_same_fore_aft_parameters():
    tm = _tower(True)
    red = stepped_model(tm, fore_aft=True)
    assert stepped_model(tm, fore_aft=True).model is red.model  # compiled once
    m1, m2 = tm.model, red.model
    np.testing.assert_array_equal(m1.body_mass, m2.body_mass)
    np.testing.assert_array_equal(m1.body_inertia, m2.body_inertia)
    for i in range(tm.tower.segments):
        j1, j2 = m1.joint(names.fa_joint(i)), m2.joint(names.fa_joint(i))
        assert m1.jnt_stiffness[j1.id] == m2.jnt_stiffness[j2.id]
        assert m1.dof_damping[j1.dofadr[0]] == m2.dof_damping[j2.dofadr[0]]
        assert m1.dof_armature[j1.dofadr[0]] == m2.dof_armature[j2.dofadr[0]]
    assert m2.opt.timestep == m1.opt.timestep and m2.nu == m1.nu and m2.nsensor == m1.nsensor
    assert red.tuning is tm.tuning and red.loading == tm.loading


def test_planes_argument_is_checked():
    with pytest.raises(ConfigError, match="planes must be one of"):
        PhysicalSubstructure(_tower(False), 0.01, planes="side-side")


def _metrics(planes: str) -> dict:
    code = (
        "import json, sys; from rthm_mj import physical; physical.DEFAULT_PLANES = sys.argv[1];"
        "from rthm_mj.loadcases import load_case; from rthm_mj.virtual_test import run_test;"
        "r = run_test(load_case(2, duration_full_s=40.0));"
        "json.dump({k: r.metrics[k] for k in ('rot_thrust', 'tower_top_displacement')}, sys.stdout)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, planes], env=dict(os.environ), capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_a_whole_test_gives_the_same_metrics_in_the_fore_aft_plane():
    """LC2 (40 s), test and reference on the full and on the reduced rig: J1-J3 within 1e-7 relative. The
    round-off differences (~1e-12 per reading) are carried through the closed loop (rotor, controller,
    compensator): measured on LC1-LC5 x {none, adaptive, preview-inverse}, 380 s, at most 2e-8 relative
    (README Performance); the sync delays, a sub-sample peak position, within 1e-6 ms."""
    a, b = _metrics("both"), _metrics("fore-aft")
    for obj in a:
        for k, v in a[obj].items():
            if k.endswith("delay_ms"):
                assert b[obj][k] == pytest.approx(v, abs=1e-6), (obj, k)
            else:
                assert b[obj][k] == pytest.approx(v, rel=1e-7, abs=1e-12), (obj, k)
    assert math.isfinite(a["rot_thrust"]["J1_percent"])
