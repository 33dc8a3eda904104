"""MuJoCo's stage timers are paused over the rig's steps (``rthm_mj.tower.mj_timers``): the library's callback is
found, pausing stops the clock reads (``duration`` stays, ``number`` counts), the rig leaves a user's callback as
it was, and the rig's numbers are those of a rig stepped with the timers running."""

from __future__ import annotations

import math
import sys

import mujoco
import numpy as np
import pytest

from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.tower import mj_timers
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.params import LoadingParams, TowerParams

_STEP = int(mujoco.mjtTimer.mjTIMER_STEP)
_XML = '<mujoco><worldbody><body><joint type="hinge"/><geom size="0.1" mass="1"/></body></worldbody></mujoco>'


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the library's file name is checked on Linux")
def test_the_callback_of_the_loaded_library_is_found():
    assert mj_timers.available()


@pytest.mark.skipif(not mj_timers.available(), reason="mjcb_time not reachable here")
def test_pause_stops_the_clock_reads_and_resume_restores_the_callback():
    m = mujoco.MjModel.from_xml_string(_XML)
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 5)
    installed = mj_timers._SLOT.value
    assert installed is not None  # the bindings' steady clock
    before = d.timer[_STEP].duration
    assert before > 0.0
    saved = mj_timers.pause()
    assert saved == installed and mj_timers._SLOT.value is None
    mujoco.mj_step(m, d, 50)
    assert d.timer[_STEP].duration == before  # no clock read: the duration did not move
    assert d.timer[_STEP].number == 55  # the steps are still counted
    mj_timers.resume(saved)
    assert mj_timers._SLOT.value == installed
    mujoco.mj_step(m, d, 5)
    assert d.timer[_STEP].duration > before  # timing again


@pytest.mark.skipif(not mj_timers.available(), reason="mjcb_time not reachable here")
def test_the_rig_pauses_only_its_own_steps():
    rig = PhysicalSubstructure(build_tower(TowerParams.design(), LoadingParams()), 0.01)
    rig.reset(preload_N=1.0)
    installed = mj_timers._SLOT.value
    before = rig.data.timer[_STEP].duration
    for _ in range(3):
        rig.set_command(1.2)
        rig.advance()
    rig.drive(np.full(4, 1.1))
    assert rig.data.timer[_STEP].duration == before  # the rig's steps read no clock
    assert mj_timers._SLOT.value == installed  # and leave the process's callback as it was


def test_the_rig_with_paused_timers_gives_the_numbers_of_one_with_timers_running(monkeypatch):
    """Timers are bookkeeping: the same state and readings, bit for bit, with and without them."""
    tm = build_tower(TowerParams.design(), LoadingParams())
    paused, timed = (PhysicalSubstructure(tm, 0.01, seed=5, force_noise_N=0.01) for _ in range(2))
    for rig in (paused, timed):
        rig.reset(preload_N=1.5)
    for i in range(120):
        f = 1.5 + 0.6 * math.sin(0.2 * i)
        paused.set_command(f)
        paused.advance()
        with monkeypatch.context() as mp:
            mp.setattr(mj_timers, "_SLOT", None)  # pause() and resume() do nothing: the timers run
            timed.set_command(f)
            timed.advance()
        assert paused.read() == timed.read()
        np.testing.assert_array_equal(paused.data.qpos, timed.data.qpos)
        np.testing.assert_array_equal(paused.data.qvel, timed.data.qvel)
        np.testing.assert_array_equal(paused.data.act, timed.data.act)
    if mj_timers.available():
        assert paused.data.timer[_STEP].duration < timed.data.timer[_STEP].duration
