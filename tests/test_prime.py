"""Priming (``rthm_mj.hybrid.prime_pieces``): the rotor and every compensator run their compiled code once before
a loop's first exchange, and are left exactly as they were; in a fresh process no compiled code is then loaded
inside the exchanges (the first exchange was 34 ms on LC2, a lab link's overrun)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from rthm_mj.aero.compiled import available
from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.wind import kaimal_field
from rthm_mj.compensation import base as comp_base
from rthm_mj.compensation.registry import NAMES
from rthm_mj.loadcases import load_case
from rthm_mj.virtual_test import SCALE, identify_test_rig, make_compensator, make_rotor, make_wind

DT = 0.01 * math.sqrt(90.0)  # full-scale step of the 100 Hz model-scale exchange


@pytest.fixture(scope="module")
def field():
    return kaimal_field(18.0, 14.0, 60.0, 0.05, seed=5, ny=9, nz=9, grid_width_m=145.0, grid_height_m=145.0)


def _hub_v(i: int) -> float:
    return 0.15 * math.sin(0.21 * i) + 0.05 * math.sin(1.3 * i)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_primed_rotor_steps_bit_for_bit_as_an_unprimed_twin(turbine, field, compiled):
    a = AeroSubstructure(turbine, field, DT, compiled=compiled)
    b = AeroSubstructure(turbine, field, DT, compiled=compiled)
    a.prime()
    assert a.time_s == 0.0 and math.isnan(a.last_torque_Nm)
    for i in range(80):
        if i == 40:
            a.prime()  # in mid-run too: nothing moves
        assert a.step(_hub_v(i)) == b.step(_hub_v(i))  # every field, exactly
    assert np.array_equal(a.rotor.phi, b.rotor.phi)
    assert a.rotor.n_residual_evals == b.rotor.n_residual_evals  # the counters the record reports
    assert a.controller.int_speed_err == b.controller.int_speed_err


@pytest.fixture(scope="module")
def ident():
    # one identification with the PRBS record (preview-inverse needs it; the others ignore it)
    cfg = load_case(2, duration_full_s=60.0, identification_s=2.0, compensator="preview-inverse")
    wind = make_wind(cfg)
    f0 = make_rotor(cfg, wind).initial_thrust_N / SCALE.factor("force")
    return cfg, identify_test_rig(cfg, wind), f0


def _drive(comp, f0: float, n: int = 60) -> list:
    leads = tuple(getattr(comp, "preview_leads", ()) or ())
    out = []
    for i in range(n):
        f = f0 + 0.3 * math.sin(0.2 * i)
        m = f0 + 0.3 * math.sin(0.2 * (i - 2)) + 0.01 * math.cos(1.7 * i)
        if leads:
            pv = [f0 + 0.3 * math.sin(0.2 * (i + k)) for k in leads]
            c = comp.command_ahead(f, m, pv)
        else:
            c = comp.command(f, m)
        out.append((c, dict(comp.estimates)))
    return out


@pytest.mark.parametrize("name", NAMES)
def test_priming_runs_the_law_on_a_copy_and_leaves_the_compensator_as_it_was(ident, name, monkeypatch):
    cfg, idn, f0 = ident
    cfg = cfg.replace(compensator=name, compensator_params={"order": 2} if name == "poly" else {})
    a, b = make_compensator(cfg, idn), make_compensator(cfg, idn)
    calls = []
    step = type(a)._step
    monkeypatch.setattr(type(a), "_step", lambda self, *args: calls.append(self) or step(self, *args))
    a.prime(f0)
    # the law ran (not refused and skipped), on a copy only
    assert len(calls) == comp_base.PRIME_EXCHANGES and all(c is not a for c in calls)
    monkeypatch.undo()
    assert _drive(a, f0) == _drive(b, f0)  # commands and every estimate, exactly


def test_priming_is_best_effort(ident):
    cfg, idn, f0 = ident
    comp = make_compensator(cfg.replace(compensator="none"), idn)
    vars(comp)["held_open"] = (x for x in ())  # a generator cannot be deep-copied: priming is skipped, no error
    comp.prime(f0)
    assert comp.command(f0, f0) == f0


_FRESH = r"""
import json, sys
import numba.core.registry as reg
import rthm_mj.hybrid as hy
from rthm_mj.loadcases import load_case
from rthm_mj.virtual_test import (SCALE, identify_test_rig, make_compensator, make_physical, make_rotor,
                                  make_tower, make_wind)

def kernels():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("rthm_mj"):
            for k, v in vars(mod).items():
                if isinstance(v, reg.CPUDispatcher):
                    out[f"{name}.{k}"] = len(v.signatures)
    return out

loaded_inside = []
loop = hy._loop
def watched(st):
    before = kernels()
    status = loop(st)
    after = kernels()
    loaded_inside.extend(k for k, n in after.items() if n != before.get(k, 0))
    return status
hy._loop = watched

for name in ("preview-inverse", "adaptive"):
    cfg = load_case(2, duration_full_s=20.0, identification_s=2.0, compensator=name)
    wind = make_wind(cfg)
    rotor = make_rotor(cfg, wind)
    f0 = rotor.initial_thrust_N / SCALE.factor("force")
    comp = make_compensator(cfg, identify_test_rig(cfg, wind))
    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)
    phys.reset(preload_N=f0)
    comp.reset()
    rec = hy.run_loop(phys, rotor, 30, scale=SCALE, compensator=comp, initial_force_N=f0)
    assert rec.status == "completed", rec.status
print(json.dumps({"loaded_inside": loaded_inside, "kernels": len(kernels())}))
"""


@pytest.mark.skipif(not available(), reason="numba is off: no compiled code to load")
def test_in_a_fresh_process_no_compiled_code_is_loaded_inside_the_exchanges():
    env = {k: v for k, v in os.environ.items() if k != "RTHM_MJ_NUMBA"}
    out = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["kernels"] > 10  # the watch sees the package's kernels
    assert got["loaded_inside"] == []
