"""The loop coordinator with stand-in pieces: ordering, scaling, the ideal reference, safe stops."""

import math
from dataclasses import dataclass

import numpy as np

from rthm_mj import hybrid
from rthm_mj.hybrid import SafetyLimits, run_loop
from rthm_mj.result import CHANNELS
from rthm_mj.scaling import FROUDE_90


@dataclass
class FakeSensors:
    time_s: float
    load_cell_N: float
    top_disp_m: float
    top_vel_mps: float
    top_acc_mps2: float


class FakePhysical:
    """A massless spring tower: displacement = force / k; load cell = the force applied in the last exchange,
    delayed by ``lag`` exchanges."""

    def __init__(self, dt=0.01, k=100.0, lag=0, blow_up_at=None):
        self.dt_exchange, self.k, self.lag, self.blow_up_at = dt, k, lag, blow_up_at
        self.t, self.forces, self.ideal = 0.0, [0.0] * (lag + 1), []

    def reset(self, preload_N=0.0):
        self.t, self.forces = 0.0, [preload_N] * (self.lag + 1)

    def set_command(self, f):
        self.forces.append(f)

    def apply_ideal_force(self, f):
        self.ideal.append(f)
        self.forces.append(f)

    def advance(self):
        self.t += self.dt_exchange

    def read(self):
        f = self.forces[-1 - self.lag]
        x = f / self.k
        if self.blow_up_at is not None and self.t >= self.blow_up_at:
            x = 1.0
        return FakeSensors(self.t, f, x, 0.001 * f, 0.0)


@dataclass
class FakeSample:
    thrust_N: float
    torque_Nm: float = 1e6
    power_W: float = 1e6
    rotor_speed_rpm: float = 12.0
    pitch_deg: float = 0.0
    hub_wind_mps: float = 11.4
    gen_torque_Nm: float = 4e4


class FakeRotor:
    """Thrust ramps by 1 kN per step; records the hub velocities it was given."""

    def __init__(self):
        self.k, self.v = 0, []

    def step(self, hub_velocity_mps):
        self.v.append(hub_velocity_mps)
        self.k += 1
        return FakeSample(thrust_N=700e3 + 1e3 * self.k)


def test_reference_applies_interval_mean_and_records_desired():
    phys, rotor = FakePhysical(), FakeRotor()
    f0 = 700e3 / FROUDE_90.factor("force")
    rec = run_loop(phys, rotor, 5, scale=FROUDE_90, compensator=None, initial_force_N=f0)
    fdes = (700e3 + 1e3 * np.arange(1, 6)) / 729e3
    np.testing.assert_allclose(rec["FDes_[N]"], fdes)
    np.testing.assert_allclose(rec["FMeas_[N]"], fdes)  # ideal: the measured force is the desired one
    np.testing.assert_allclose(phys.ideal, 0.5 * (np.r_[f0, fdes[:-1]] + fdes))
    np.testing.assert_allclose(rec["RotThrust_[kN]"], fdes * 729.0)  # model N -> full kN: x 90^3 / 1e3
    np.testing.assert_allclose(rec["Ec_[-]"], 1.0)
    np.testing.assert_allclose(rec["Time_[s]"], 0.01 * np.arange(1, 6))
    np.testing.assert_allclose(rec["TimeFull_[s]"], 0.01 * np.arange(1, 6) * math.sqrt(90))
    assert rec.status == "completed" and rec.n == 5


class Passthrough:
    name = "none"

    def __init__(self):
        self.seen = []

    def reset(self):
        pass

    def command(self, desired_next, measured):
        self.seen.append((desired_next, measured))
        return desired_next

    @property
    def estimates(self):
        return {"calls": float(len(self.seen))}


def test_test_loop_feeds_measurement_back_and_scales_velocity():
    phys, rotor, comp = FakePhysical(lag=1), FakeRotor(), Passthrough()
    rec = run_loop(phys, rotor, 4, scale=FROUDE_90, compensator=comp)
    # the rotor gets the measured model velocity x sqrt(90), read before its step
    meas = [0.0] + list(rec["MdlTTVelFA_[m/s]"][:-1])
    np.testing.assert_allclose(rotor.v, np.array(meas) * math.sqrt(90))
    # the compensator sees the latest measured force (from the previous exchange)
    np.testing.assert_allclose([m for _, m in comp.seen][1:], rec["FMeas_[N]"][:-1])
    np.testing.assert_allclose(rec["Comp.calls"], [1, 2, 3, 4])
    np.testing.assert_allclose(rec["TTDspFA_[m]"], rec["MdlTTDspFA_[m]"] * 90)


def test_divergence_stops_safely_and_keeps_the_record():
    phys = FakePhysical(blow_up_at=0.035)
    rec = run_loop(
        phys, FakeRotor(), 100, scale=FROUDE_90, compensator=Passthrough(), limits=SafetyLimits(stroke_limit_m=0.05)
    )
    assert rec.n == 4  # stopped at the first exchange beyond the stroke limit, that row kept
    assert rec.status.startswith("stopped at t = 0.040 s") and "stroke" in rec.status
    assert np.all(np.isfinite(rec["FDes_[N]"]))


class NaNComp(Passthrough):
    def command(self, desired_next, measured):
        return float("nan")


def test_non_finite_command_stops():
    rec = run_loop(FakePhysical(), FakeRotor(), 10, scale=FROUDE_90, compensator=NaNComp())
    assert rec.n == 0 and "non-finite command" in rec.status


class Huge(Passthrough):
    def command(self, desired_next, measured):
        return 1e6


def test_commands_are_clipped_to_the_force_limit():
    rec = run_loop(
        FakePhysical(),
        FakeRotor(),
        3,
        scale=FROUDE_90,
        compensator=Huge(),
        limits=SafetyLimits(force_limit_N=5.0, stroke_limit_m=1.0),
    )
    np.testing.assert_allclose(rec["FCmd_[N]"], 5.0)


def test_sink_receives_every_row_once_in_chunks():
    got = []

    class Sink:
        def chunk(self, run, record, start, stop):
            got.append((run, start, stop, record.n))

    run_loop(
        FakePhysical(),
        FakeRotor(),
        250,
        scale=FROUDE_90,
        compensator=None,
        sink=Sink(),
        sink_every=100,
        run_name="reference",
    )
    assert [(s, e) for _, s, e, _ in got] == [(0, 100), (100, 200), (200, 250)]
    assert all(r == "reference" for r, *_ in got)


class Runaway(Passthrough):
    """Drives the actuator 1 N above the desired force."""

    def command(self, desired_next, measured):
        return desired_next + 1.0


def test_tracking_interlock_stops_a_runaway_compensator():
    rec = run_loop(
        FakePhysical(),
        FakeRotor(),
        200,
        scale=FROUDE_90,
        compensator=Runaway(),
        limits=SafetyLimits(tracking_limit_N=0.5, tracking_window_s=0.05, stroke_limit_m=1.0),
    )
    # the load cell shows the command at once (lag 0): 5 consecutive exchanges of 0.01 s beyond 0.5 N
    assert rec.n == 5 and "tracking error" in rec.status


def test_the_loops_row_is_every_channel_in_order():
    """The loop writes each exchange as one row of a table whose columns are ``_ROW``; the record's channels are
    those columns, named and ordered as ``rthm_mj.result.CHANNELS`` says."""
    assert hybrid._ROW == tuple(CHANNELS)
    rec = hybrid._Recorder(5, ("Comp.x",))
    rec.rows[2] = np.arange(len(CHANNELS))
    assert [float(rec.data[k][2]) for k in CHANNELS] == list(range(len(CHANNELS)))
    assert all(rec.data[k].flags.c_contiguous for k in rec.names) and np.isnan(rec.data["Comp.x"]).all()
