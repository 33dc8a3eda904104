"""WindField sampling (bilinear in space, linear in time, InflowWind time rules) and steady/step wind."""

import numpy as np
import pytest

from rthm_mj.aero.wind import SteadyWind, StepWind, WindField, kaimal_field, steady_wind, step_wind


def _linear_field(periodic=True, nt=6):
    """u = 10 + 0.1 y + 0.05 z + 0.5 t_index: bilinear/linear interpolation reproduces it exactly."""
    y = np.linspace(-20.0, 20.0, 5)
    z = np.linspace(70.0, 110.0, 5)
    t = np.arange(nt)[:, None, None]
    u = 10.0 + 0.1 * y[None, :, None] + 0.05 * z[None, None, :] + 0.5 * t
    v = np.zeros_like(u) + 0.25
    w = -u
    return WindField(u, v, w, y, z, dt_s=0.2, hub_height_m=90.0, mean_mps=12.0, periodic=periodic)


def test_grid_nodes_and_exact_linear_interpolation():
    f = _linear_field()
    # Nodes reproduce the stored values exactly.
    assert f.u_at(0.4, np.array([-10.0]), np.array([80.0]))[0] == f.u[2, 1, 1]
    # Bilinear in (y, z) and linear in t reproduce a field linear in each: exact to round-off (1e-12).
    rng = np.random.default_rng(0)
    y = rng.uniform(-20, 20, (3, 19))
    z = rng.uniform(70, 110, (3, 19))
    for t in (0.0, 0.13, 0.5, 0.999):
        got = f.u_at(t, y, z)
        assert got.shape == y.shape
        np.testing.assert_allclose(got, 10.0 + 0.1 * y + 0.05 * z + 0.5 * (t / 0.2), rtol=1e-12)
        np.testing.assert_allclose(f.w_at(t, y, z), -got, rtol=1e-12)
        np.testing.assert_allclose(f.v_at(t, y, z), 0.25, rtol=1e-12)
    assert f.hub_u(0.13) == pytest.approx(10.0 + 0.05 * 90.0 + 0.5 * 0.65, rel=1e-12)


def test_bilinear_on_a_nonlinear_cell():
    # u = y * z in one cell: bilinear interpolation of a bilinear function is exact, but of y^2 it is the
    # chord: at the cell centre (a, b) between nodes, y^2 interpolates to the mean of the node values.
    y = np.array([0.0, 2.0, 4.0])
    z = np.array([10.0, 12.0, 14.0])
    u = np.broadcast_to((y[:, None] ** 2) + 0 * z[None, :], (2, 3, 3)).copy()
    f = WindField(u, u, u, y, z, 1.0, 12.0, 5.0)
    assert f.u_at(0.0, np.array([1.0]), np.array([11.0]))[0] == pytest.approx(2.0, rel=1e-12)  # (0+4)/2


def test_periodic_wraps_between_last_and_first_sample():
    f = _linear_field(periodic=True, nt=6)
    assert f.duration_s == pytest.approx(1.2)
    y = np.array([0.0])
    z = np.array([90.0])
    # Between the last sample (index 5, t = 1.0 s) and the first (t = 1.2 s = 0): the average.
    mid = 0.5 * (f.u[5, 2, 2] + f.u[0, 2, 2])
    assert f.u_at(1.1, y, z)[0] == pytest.approx(mid, rel=1e-12)
    assert f.u_at(1.1 + 1.2 * 7, y, z)[0] == pytest.approx(mid, rel=1e-12)
    assert f.u_at(-0.1, y, z)[0] == pytest.approx(mid, rel=1e-12)


def test_non_periodic_uses_inflowwind_time_shift_and_refuses_beyond():
    f = _linear_field(periodic=False, nt=6)
    # InflowWind: data time = t + (half grid width) / mean speed = t + 20 / 12 s (IfW_FlowField.f90).
    assert f.time_offset_s == pytest.approx(20.0 / 12.0)
    assert f.duration_s == pytest.approx(1.0)
    f2 = _linear_field(periodic=False, nt=20)
    assert f2.hub_u(0.0) == pytest.approx(10 + 4.5 + 0.5 * (20.0 / 12.0) / 0.2, rel=1e-12)
    with pytest.raises(ValueError, match="t_s"):
        f2.hub_u(10.0)
    with pytest.raises(ValueError, match="t_s"):
        f2.hub_u(-5.0)


def test_outside_grid_is_an_error_naming_the_coordinate():
    f = _linear_field()
    with pytest.raises(ValueError, match="y_m"):
        f.u_at(0.0, np.array([0.0, 25.0]), np.array([90.0, 90.0]))
    with pytest.raises(ValueError, match="z_m"):
        f.u_at(0.0, np.array([0.0]), np.array([60.0]))
    with pytest.raises(ValueError, match="same shape"):
        f.u_at(0.0, np.zeros(3), np.zeros(2) + 90)
    with pytest.raises(ValueError, match="t_s"):
        f.u_at(float("nan"), np.zeros(1), np.zeros(1) + 90)
    # Grid edges are inside (round-off tolerance 1e-6 cells).
    edge = f.u_at(0.0, np.array([20.0 + 1e-9, -20.0]), np.array([110.0, 70.0 - 1e-9]))
    assert np.all(np.isfinite(edge))


def test_constructor_rejects_bad_arrays():
    y = np.linspace(-1, 1, 3)
    z = np.linspace(1, 3, 3)
    good = np.ones((4, 3, 3))
    bad = good.copy()
    bad[1, 1, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        WindField(bad, good, good, y, z, 0.1, 2.0, 1.0)
    with pytest.raises(ValueError, match="shape"):
        WindField(np.ones((4, 2, 3)), good, good, y, z, 0.1, 2.0, 1.0)
    with pytest.raises(ValueError, match="uniformly"):
        WindField(good, good, good, np.array([0.0, 1.0, 3.0]), z, 0.1, 2.0, 1.0)
    with pytest.raises(ValueError, match="dt_s"):
        WindField(good, good, good, y, z, 0.0, 2.0, 1.0)
    with pytest.raises(ValueError, match="mean_mps"):
        WindField(good, good, good, y, z, 0.1, 2.0, -1.0)


def test_steady_wind_power_law():
    s = SteadyWind(11.4)
    z = np.array([[30.0, 90.0, 150.0]])
    np.testing.assert_allclose(s.u_at(3.0, np.zeros_like(z), z), 11.4 * (z / 90.0) ** 0.2, rtol=1e-14)
    assert s.hub_u(123.0) == 11.4 and s.mean_mps == 11.4 and s.hub_height_m == 90.0
    flat = steady_wind(8.0, hub_height_m=100.0, shear_exponent=0.0)
    np.testing.assert_array_equal(flat.u_at(0.0, np.zeros(2), np.array([50.0, 150.0])), 8.0)
    with pytest.raises(ValueError, match="mean_mps"):
        SteadyWind(-2.0)
    with pytest.raises(ValueError, match="z_m"):
        s.u_at(0.0, np.zeros(1), np.zeros(1))


def test_step_wind():
    s = StepWind(8.0, 12.0, 30.0)
    assert s.hub_u(29.999) == 8.0 and s.hub_u(30.0) == 12.0
    assert s.mean_mps == 8.0  # the speed the run starts from
    z = np.array([45.0, 90.0])
    np.testing.assert_allclose(s.u_at(40.0, np.zeros(2), z), 12.0 * (z / 90.0) ** 0.2, rtol=1e-14)
    assert step_wind(5.0, 6.0, 1.0).u_after == 6.0
    with pytest.raises(ValueError, match="u_after"):
        StepWind(8.0, float("nan"), 1.0)
    with pytest.raises(ValueError, match="t_step_s"):
        StepWind(8.0, 9.0, float("inf"))


def test_field_copies_what_may_change_and_keeps_what_cannot():
    """A writeable array is copied (writing to it later leaves the field as it was); an array read-only with its
    base (a generator's own, handed over: ``kaimal_field``) is kept, not copied (30 MB for a 380 s field)."""
    y, z = np.array([-10.0, 0.0, 10.0]), np.array([80.0, 90.0, 100.0])
    u = np.full((4, 3, 3), 10.0)
    frozen = np.zeros((4, 3, 3))
    frozen.flags.writeable = False
    f = WindField(u, frozen, frozen[...], y, z, 0.1, 90.0, 10.0)
    u[...] = 99.0
    assert np.all(f.u == 10.0) and not f.u.flags.writeable
    assert f.v is frozen and np.shares_memory(f.w, frozen)
    k = kaimal_field(8.0, 10.0, 20.0, 0.05, seed=1)
    assert not k.u.flags.writeable and not k.u.base.flags.writeable
