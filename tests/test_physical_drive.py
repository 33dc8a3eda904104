"""The rig's open-loop drive (``PhysicalSubstructure.drive``, used by the identification and the oracle's pulse
response through ``rthm_mj.identify.drive_open_loop``) gives the readings of ``set_command`` / ``advance`` /
``read`` bit for bit and leaves the rig exactly where those calls leave it."""

from __future__ import annotations

import numpy as np
import pytest

from rthm_mj.errors import RthmError
from rthm_mj.identify import drive_open_loop
from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.params import LoadingParams, TowerParams


def _rig(rates: str, noisy: bool) -> PhysicalSubstructure:
    tm = build_tower(TowerParams.design(), LoadingParams())
    noise = {"force_noise_N": 0.002, "disp_noise_m": 2e-6} if noisy else {}
    rig = PhysicalSubstructure(tm, 0.01, seed=4, rate_sensors=rates, **noise)
    rig.reset(preload_N=1.2)
    return rig


def _commands(rig, n: int) -> np.ndarray:
    c = 1.2 + 0.4 * np.random.default_rng(1).standard_normal(n)
    c[n // 3] = 2.0 * rig.force_limit_N  # one command beyond the actuator's limit: saturated and counted
    return c


def _by_calls(rig, commands) -> np.ndarray:
    out = np.empty(len(commands))
    for i, c in enumerate(commands):
        rig.set_command(float(c))
        rig.advance()
        out[i] = rig.read().load_cell_N
    return out


@pytest.mark.parametrize(("rates", "noisy"), [("derived", True), ("ideal", True), ("derived", False)])
def test_drive_is_bit_for_bit_the_exchanges_it_replaces(rates, noisy):
    a, b = _rig(rates, noisy), _rig(rates, noisy)
    cmd = _commands(a, 400)
    np.testing.assert_array_equal(b.drive(cmd), _by_calls(a, cmd))
    assert b.read() == a.read()  # the last sample, its rates and base moment included
    assert b.n_saturated == a.n_saturated == 1
    assert b.load_cell_clean_N == a.load_cell_clean_N
    np.testing.assert_array_equal(b.data.qpos, a.data.qpos)
    np.testing.assert_array_equal(b.data.act, a.data.act)
    # and the rig goes on as the other: the noise sequence and the rate history are where they were
    more = _commands(a, 50)
    np.testing.assert_array_equal(_by_calls(b, more), _by_calls(a, more))
    assert b.read() == a.read()


def test_drive_refuses_bad_commands_and_a_rig_without_hardware():
    rig = _rig("derived", True)
    with pytest.raises(RthmError, match=r"finite, got nan at exchange 2"):
        rig.drive([1.0, 1.1, float("nan")])
    with pytest.raises(RthmError, match="1-D"):
        rig.drive(np.ones((2, 2)))
    assert rig.drive([]).size == 0
    alone = PhysicalSubstructure(build_tower(TowerParams.design(), None), 0.01)
    with pytest.raises(RthmError, match="loading hardware"):
        alone.drive([1.0])


class _LinkLike:
    """A rig with only the loop's three calls (as a lab link): ``drive_open_loop`` drives it call by call."""

    def __init__(self, rig):
        self._rig = rig

    def set_command(self, f):
        self._rig.set_command(f)

    def advance(self):
        self._rig.advance()

    def read(self):
        return self._rig.read()


def test_drive_open_loop_takes_either_rig():
    a, b = _rig("derived", True), _rig("derived", True)
    cmd = _commands(a, 120)
    np.testing.assert_array_equal(drive_open_loop(_LinkLike(a), cmd), drive_open_loop(b, cmd))
