"""The closed-loop virtual RTHM test: the coordinator between the full-scale rotor and the model-scale tower.

Every exchange (period ``dt_exchange`` in model-scale time, ``dt_exchange * sqrt(lambda)`` for the rotor):

1. the tower-top velocity measured at t_i is brought to full scale and fed to the rotor, which advances one
   full-scale step and returns the desired thrust for t_{i+1};
2. the thrust is scaled down to the desired actuator force f(i+1);
3. the compensator turns f(i+1) and the latest measured force into the motor command (the test), or the force is
   applied straight onto the tower top (the reference simulation: an ideal loading system). The ideal system
   follows the sampled desired force with no delay: over [t_i, t_{i+1}] it applies the interval's mean of the
   straight line through f(i) and f(i+1), (f(i) + f(i+1)) / 2, whose zero-order hold is centred on the interval
   and so adds no phase lag (holding f(i+1) would lead by half a step, holding f(i) lag by half a step);
4. MuJoCo advances by whole physics steps to t_{i+1}; the sensors are read and recorded.

The loop only coordinates: the pieces (aero, compensation, physical substructure) compute. It stops safely when
the test diverges (force or stroke limit, non-finite value, the force-tracking interlocks of ``SafetyMonitor``),
keeping what was recorded and saying why (status ``stopped ...``). A piece that raises ends the run with status
``failed ...`` and the record so far; SIGINT ends it with ``interrupted ...`` (the caller decides what follows).
A sink (viewer) that fails is dropped with one warning: a viewer never stops or loses a test.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rthm_mj.energy import EnergyMeter
from rthm_mj.result import RunRecord
from rthm_mj.scaling import FroudeScale


class Sink(Protocol):
    """Receives the record while it grows (e.g. the rerun streamer). ``chunk`` is called with the rows
    [start, stop) that were written since the last call."""

    def chunk(self, run: str, record: RunRecord, start: int, stop: int) -> None: ...


class SensorSample(Protocol):
    """What the rig reports at the end of an exchange (model scale, SI): see ``rthm_mj.physical.Sensors``."""

    time_s: float
    load_cell_N: float
    top_disp_m: float
    top_vel_mps: float
    top_acc_mps2: float


class Rig(Protocol):
    """The physical side of the loop (model scale): the MuJoCo rig (``PhysicalSubstructure``), or any other rig
    (e.g. a lab rig reached over a network) with the same three calls. The test sets the actuator command; the
    reference (ideal loading system) applies the force straight onto the tower top. A rig may also hold
    ``halt_reason`` (a string, or None): once set, the loop stops with it (e.g. a lab link beyond its limits)."""

    dt_exchange: float

    def read(self) -> SensorSample: ...

    def set_command(self, force_N: float) -> None: ...

    def apply_ideal_force(self, force_N: float) -> None: ...

    def advance(self) -> None: ...


class RotorSample(Protocol):
    """One rotor step's output (full scale): see ``rthm_mj.aero.substructure.AeroSample``."""

    thrust_N: float
    torque_Nm: float
    power_W: float
    rotor_speed_rpm: float
    pitch_deg: float
    hub_wind_mps: float
    gen_torque_Nm: float


class Rotor(Protocol):
    """The numerical substructure (full scale): one step per exchange, fed the tower-top velocity. A rotor that
    can look ahead also offers ``preview(leads, hub_velocity_mps, hub_acceleration_mps2)`` (``rthm_mj.aero.preview``:
    the thrust ``leads`` steps after the last sample, the rotor left untouched)."""

    def step(self, hub_velocity_mps: float) -> RotorSample: ...

    # optional: ``prime()``, run the step's compiled code once and leave the rotor as it was (``prime_pieces``)


class Compensator(Protocol):
    """A delay compensator (``rthm_mj.compensation``): the motor command from the desired force of the next
    exchange and the latest measured force (model scale, N). ``estimates``: what it logs, name -> finite float,
    the same names at every exchange (recorded as ``Comp.<name>``; a value that is not finite has its channel
    left out, see ``_EstimateChannels``)."""

    estimates: dict[str, float]

    def command(self, desired_next: float, measured: float) -> float: ...

    # optional: ``prime(force_N)``, run the law's compiled code once, on a copy (``prime_pieces``)


class LookAheadCompensator(Compensator, Protocol):
    """A compensator that takes previewed desired forces (``rthm_mj.compensation.preview_inverse``): the loop asks
    the rotor for the thrust ``preview_leads`` steps beyond the desired force of the next exchange (whole steps,
    increasing) and hands it over, model scale, in that order. ``preview_mode_hz`` (model scale, or None): the
    tower mode the rotor's look-ahead extrapolates the tower-top velocity with (``rthm_mj.aero.preview``)."""

    preview_leads: tuple[int, ...]
    preview_mode_hz: float | None

    def command_ahead(self, desired_next: float, measured: float, previewed: np.ndarray) -> float: ...


@dataclass(frozen=True)
class SafetyLimits:
    """Lab safety (model scale): the test stops when a limit is passed."""

    force_limit_N: float = 10.0  # actuator force capability; commands are clipped to it, a load cell beyond stops
    stroke_limit_m: float = 0.05  # tower-top (actuator rod) stroke
    # A lab's force-error interlock: |measured - desired| beyond this for longer than tracking_window_s stops the
    # test (a compensator driving the actuator away from the desired force, e.g. into its force limit).
    tracking_limit_N: float = 0.5
    tracking_window_s: float = 0.2
    # energy interlock (model-scale J, None = off): |work of the measured - of the desired force on the tower
    # top| beyond this stops the test (rthm_mj.energy: the false energy the loading system puts in)
    energy_limit_J: float | None = None
    # Error energy over a window: the RMS of (measured - desired) over the last error_window_s beyond
    # error_rms_limit_N stops the test (an oscillating error that never stays beyond tracking_limit_N for long).
    error_rms_limit_N: float = 0.3
    error_window_s: float = 1.0
    # Oscillation: oscillation_count sign changes of the force error within error_window_s, each with
    # |error| > oscillation_limit_N, stop the test (a loop ringing up before its RMS grows large).
    oscillation_limit_N: float = 0.6
    oscillation_count: int = 4
    # The three thresholds are set from `rthm study interlock` (rthm_mj/studies/interlock.py; README "Exit codes,
    # safety stops"): free runs of LC1-LC5 x 7 compensators x 2 seeds x noise x1, x3 x the tower model's rig and a
    # slow one (30 ms delay, 15 ms lag), 60 s each, and 4 tests built to diverge. The largest values on the 196
    # runs that track (worst: poly2 on the slow rig at LC4) are 0.057 N sustained, 0.236 N RMS and 0.461 N
    # oscillation: each threshold is about 1.25 x that, rounded up (0.25 / 0.4 N before: 4 false trips), the
    # sustained one keeps its lab value (8.8 x). Then 0 false trips, and 42 of the 43 runaways are stopped within
    # 0.67 s (model), before any hard limit (the 43rd, `none` at 200 ms, grows with a force error of 0.12 N).


class SafetyMonitor:
    """The force-tracking interlocks of ``SafetyLimits``, fed one exchange at a time (O(1) per exchange):
    sustained error, windowed error RMS (energy), oscillation. ``update`` returns the reason to stop or None."""

    def __init__(self, limits: SafetyLimits, dt_exchange: float):
        self.limits = limits
        self.dt = float(dt_exchange)
        self.max_off_track = max(1, int(round(limits.tracking_window_s / self.dt)))
        self.window = max(1, int(round(limits.error_window_s / self.dt)))
        self._sq = np.zeros(self.window)  # ring buffer of squared errors
        self._sum = 0.0
        self._k = 0
        self.off_track = 0
        self._flips: list[int] = []
        self._sign = 0

    def update(self, f_meas: float, f_des: float) -> str | None:
        lim = self.limits
        err = f_meas - f_des
        k = self._k
        j = k % self.window
        e2 = err * err
        self._sum += e2 - self._sq[j]
        self._sq[j] = e2
        self._k = k + 1
        if j == self.window - 1:  # recompute once per window: no drift of the running sum
            self._sum = float(self._sq.sum())
        self.off_track = self.off_track + 1 if abs(err) > lim.tracking_limit_N else 0
        if self.off_track >= self.max_off_track:
            return (
                f"force tracking error beyond {lim.tracking_limit_N:g} N for {lim.tracking_window_s:g} s "
                f"(measured {f_meas:.3f} N, desired {f_des:.3f} N)"
            )
        if self._k >= self.window:
            rms = math.sqrt(max(self._sum, 0.0) / self.window)
            if rms > lim.error_rms_limit_N:
                energy = rms * rms * self.window * self.dt
                return (
                    f"force error RMS {rms:.3f} N over the last {lim.error_window_s:g} s beyond the limit "
                    f"{lim.error_rms_limit_N:g} N (error energy {energy:.3g} N^2 s)"
                )
        if abs(err) > lim.oscillation_limit_N:
            sign = 1 if err > 0 else -1
            if self._sign and sign != self._sign:
                self._flips.append(k)
            self._sign = sign
        while self._flips and k - self._flips[0] >= self.window:
            self._flips.pop(0)
        if len(self._flips) >= lim.oscillation_count:
            return (
                f"force error oscillating: {len(self._flips)} sign changes beyond +-{lim.oscillation_limit_N:g} N "
                f"within {lim.error_window_s:g} s"
            )
        return None


class _EstimateChannels:
    """The compensator's estimates into their channels ``Comp.<name>``: the one place they are written, and the
    one check that they are finite. An estimate that is ever not finite (NaN, inf: not defined for the present
    parameters) or not a number is never written: its channel is left out of the record, with one warning, and
    ``meta["estimates_left_out"]`` names it, the number of exchanges and the first time (so a record never
    carries a NaN silently). An estimate that appears after the first exchange has no channel: named there too."""

    def __init__(self, compensator: Compensator | None):
        self.names = () if compensator is None else tuple(f"Comp.{k}" for k in compensator.estimates)
        self.compensator = compensator
        self.left_out: dict[str, dict] = {}
        self._names: dict[str, str] = {}

    def write(self, data: dict, i: int, time_s: float) -> None:
        names = self._names  # estimate -> its channel name (made once per estimate, not at every exchange)
        for k, v in self.compensator.estimates.items():
            name = names.get(k)
            if name is None:
                name = names[k] = f"Comp.{k}"
            try:
                x = float(v)
            except (TypeError, ValueError):
                x = math.nan
            col = data.get(name)
            if col is not None and math.isfinite(x):
                col[i] = x
                continue
            note = self.left_out.get(name)
            if note is None:
                why = "not finite" if name in data else "appeared after the first exchange"
                note = self.left_out[name] = {"reason": why, "first_t_s": time_s, "exchanges": 0, "value": str(v)}
            note["exchanges"] += 1

    def finish(self, data: dict, meta: dict) -> None:
        if not self.left_out:
            return
        for name in self.left_out:
            data.pop(name, None)
        meta["estimates_left_out"] = self.left_out
        warnings.warn(
            "compensator estimate channels left out of the record (not finite): "
            + ", ".join(f"{k} ({v['reason']} from t = {v['first_t_s']:.3f} s)" for k, v in self.left_out.items()),
            stacklevel=3,
        )


class _Recorder:
    """Preallocated columnar record; rows are written in place (no per-step allocation)."""

    def __init__(self, n: int, extra: tuple[str, ...] = ()):
        self.names = _ROW + tuple(extra)
        # the channels of every exchange's row (``_ROW``, which is rthm_mj.result.CHANNELS) are the columns of one
        # table in column order, so that a row is one assignment (~1 us, against ~4 us for 24 column writes) and a
        # column is still one contiguous array
        self.rows = np.full((n, len(_ROW)), np.nan, order="F")
        self.data = {k: self.rows[:, j] for j, k in enumerate(_ROW)}
        self.data.update((k, np.full(n, np.nan)) for k in extra)
        self.n = 0

        self.arrays: dict[str, np.ndarray] = {}

    def record(self, meta: dict, status: str) -> RunRecord:
        return RunRecord(
            {k: v[: self.n] for k, v in self.data.items()},
            meta,
            status,
            {k: v[: self.n] for k, v in self.arrays.items()},
        )


def run_loop(
    phys: Rig,
    aero: Rotor,
    n_steps: int,
    *,
    scale: FroudeScale,
    compensator: Compensator | None = None,
    limits: SafetyLimits = SafetyLimits(),
    run_name: str = "test",
    sink: Sink | None = None,
    sink_every: int = 100,
    meta: dict | None = None,
    initial_force_N: float = 0.0,
    prime: bool = True,
) -> RunRecord:
    """Run ``n_steps`` exchanges. ``compensator=None`` is the reference (ideal loading: ``apply_ideal_force``).

    ``initial_force_N`` (model scale) is the force the tower is preloaded with at the start (the previous desired
    force of the first exchange). ``prime``: ``prime_pieces`` first (a caller whose rig's clock is already
    running, as a lab link's after its reset, primes before that and passes False). Never raises for a piece's
    failure or SIGINT: the status says what happened and the record holds every exchange completed before it."""
    ideal = compensator is None
    meta = dict(meta or {})
    estimates = _EstimateChannels(compensator)
    est_names = estimates.names
    clean = not ideal and hasattr(phys, "load_cell_clean_N")  # the simulated rig knows its noise-free reading
    rec = _Recorder(n_steps, est_names + (("FMeasClean_[N]",) if clean else ()))
    body_names = tuple(getattr(phys, "body_names", ()))
    body_pos = None
    if body_names:  # world positions of the bodies, for the 3-D view (model scale)
        body_pos = rec.arrays["body_pos"] = np.full((n_steps, len(body_names), 3), np.nan)
        meta["body_names"] = list(body_names)
    monitor = SafetyMonitor(limits, phys.dt_exchange)
    stream = _Stream(sink, run_name)
    state = _LoopState(
        phys=phys,
        aero=aero,
        n_steps=n_steps,
        compensator=compensator,
        limits=limits,
        monitor=monitor,
        rec=rec,
        body_pos=body_pos,
        stream=stream,
        sink_every=sink_every,
        meta=meta,
        scale=scale,
        f_prev=float(initial_force_N),
        estimates=estimates,
        clean=clean,
    )
    try:
        if prime:
            prime_pieces(aero, compensator, initial_force_N)
        status = _loop(state)
    except KeyboardInterrupt:
        status = f"interrupted at t = {_time_of(rec):.3f} s (model)"
    except Exception as exc:  # a piece failed while computing: keep the record, say why
        status = f"failed at t = {_time_of(rec):.3f} s (model): {type(exc).__name__}: {exc}"
    estimates.finish(rec.data, meta)
    record = rec.record(meta, status)
    stream.send(record, rec.n)
    return record


def prime_pieces(aero: Rotor, compensator: Compensator | None, force_N: float) -> None:
    """Before the first exchange: the rotor and the compensator run their compiled code once where they can
    (``prime()``, optional; neither is changed by it), so the first exchanges do not carry its load from numba's
    disk cache. Without it the first exchange of a process took 34 ms on LC2 with preview-inverse (the next
    8 ms), against 0.3 ms typical: on a lab link, overruns. ``force_N``: the preload (model scale)."""
    for piece, args in ((aero, ()), (compensator, (float(force_N),))):
        fn = getattr(piece, "prime", None) if piece is not None else None
        if callable(fn):
            fn(*args)


def _time_of(rec: _Recorder) -> float:
    return float(rec.data["Time_[s]"][rec.n - 1]) if rec.n else 0.0


class _Stream:
    """The sink of one run, isolated: a sink that raises is dropped with one warning (a viewer never stops or
    loses a test); ``sent`` rows have been handed over."""

    def __init__(self, sink: Sink | None, run_name: str):
        self.sink, self.run_name, self.sent = sink, run_name, 0

    def send(self, record: RunRecord, stop: int) -> None:
        if self.sink is None or stop <= self.sent:
            return
        try:
            self.sink.chunk(self.run_name, record, self.sent, stop)
        except Exception as exc:
            warnings.warn(f"viewer failed ({type(exc).__name__}: {exc}); the test goes on without it", stacklevel=3)
            self.sink = None
            return
        self.sent = stop


@dataclass
class _LoopState:
    """What the exchanges of one run work on (``run_loop`` builds it; ``_loop`` runs it). ``f_prev``: the desired
    force of the previous exchange (model scale, N); ``estimates``: writes the compensator's ``Comp.*``
    channels; ``clean``: the rig reports its noise-free load cell too."""

    phys: Rig
    aero: Rotor
    n_steps: int
    compensator: Compensator | None
    limits: SafetyLimits
    monitor: SafetyMonitor
    rec: _Recorder
    body_pos: np.ndarray | None
    stream: _Stream
    sink_every: int
    meta: dict
    scale: FroudeScale
    f_prev: float
    estimates: _EstimateChannels
    clean: bool


#: the channels the loop writes every exchange, in the order of ``_loop``'s row (rthm_mj.result.CHANNELS)
_ROW = (
    "Time_[s]",
    "TimeFull_[s]",
    "Wind1VelX_[m/s]",
    "RotSpeed_[rpm]",
    "BldPitch1_[deg]",
    "RotPwr_[kW]",
    "RotTorq_[kN-m]",
    "GenTq_[kN-m]",
    "RotThrustDes_[kN]",
    "RotThrust_[kN]",
    "FDes_[N]",
    "FCmd_[N]",
    "FMeas_[N]",
    "Ec_[-]",
    "TTDspFA_[m]",
    "TTVelFA_[m/s]",
    "MdlTTDspFA_[m]",
    "MdlTTVelFA_[m/s]",
    "MdlTTAccFA_[m/s^2]",
    "TwrBsMyt_[kN-m]",
    "MdlWorkMeas_[J]",
    "MdlWorkDes_[J]",
    "MdlEnergyErr_[J]",
    "StepWall_[s]",
)


def _loop(st: _LoopState) -> str:
    """The exchanges (see the module docstring); returns the status. Exceptions propagate to ``run_loop``."""
    phys, aero, compensator, limits, rec = st.phys, st.aero, st.compensator, st.limits, st.rec
    monitor, stream, body_pos = st.monitor, st.stream, st.body_pos
    ideal = compensator is None
    leads = () if ideal else tuple(getattr(compensator, "preview_leads", ()) or ())
    mode_hz = getattr(compensator, "preview_mode_hz", None) if leads else None
    scale = st.scale
    if mode_hz is not None:
        mode_hz = mode_hz / scale.factor("time")  # full-scale frequency of the rotor's clock
    d = rec.data
    # the record's table: one row per exchange, its columns the channels of ``_ROW`` (rthm_mj.result.CHANNELS,
    # in order, says what each holds and at which scale)
    rows = rec.rows
    clean_col = d["FMeasClean_[N]"] if st.clean else None
    energy = EnergyMeter()
    to_full_m = scale.factor("moment")
    # compute time of the rotor step and of the rig's exchange, per exchange (rthm_mj.timing summarises them)
    aero_wall = rec.arrays["aero_wall_s"] = np.full(st.n_steps, np.nan)
    phys_wall = rec.arrays["physics_wall_s"] = np.full(st.n_steps, np.nan)
    to_full_v = scale.factor("velocity")
    to_full_x = scale.factor("length")
    to_full_a = scale.factor("acceleration")
    f_scale = scale.factor("force")
    t_scale = scale.factor("time")
    f_lim = limits.force_limit_N
    energy_limit = limits.energy_limit_J
    perf = time.perf_counter
    f_prev = st.f_prev
    status = "completed"
    s = phys.read()
    energy.update(s.time_s, f_prev if ideal else s.load_cell_N, f_prev, s.top_vel_mps)
    for i in range(st.n_steps):
        t0 = perf()
        a = aero.step(s.top_vel_mps * to_full_v)
        t_aero = perf()
        f_des = a.thrust_N / f_scale
        if ideal:
            f_cmd = 0.5 * (f_prev + f_des)
            f_prev = f_des
            phys.apply_ideal_force(f_cmd)
        else:
            if leads:  # the rotor's look-ahead, with the tower-top velocity extrapolated from its latest rate
                v, acc = s.top_vel_mps * to_full_v, s.top_acc_mps2 * to_full_a
                pv = aero.preview(leads, v, acc, mode_hz=mode_hz) / f_scale
                f_cmd = compensator.command_ahead(f_des, s.load_cell_N, pv)
            else:
                f_cmd = compensator.command(f_des, s.load_cell_N)
            if not math.isfinite(f_cmd):
                status = f"stopped at t = {s.time_s:.3f} s (model): the compensator returned a non-finite command"
                break
            f_cmd = min(max(f_cmd, -f_lim), f_lim)
            phys.set_command(f_cmd)
        t_phys = perf()
        phys.advance()
        t_done = perf()
        s = phys.read()
        f_meas = f_des if ideal else s.load_cell_N
        energy.update(s.time_s, f_meas, f_des, s.top_vel_mps)
        wall = perf() - t0
        row = (
            s.time_s,
            s.time_s * t_scale,
            a.hub_wind_mps,
            a.rotor_speed_rpm,
            a.pitch_deg,
            a.power_W / 1e3,
            a.torque_Nm / 1e3,
            a.gen_torque_Nm / 1e3,
            a.thrust_N / 1e3,
            f_meas * f_scale / 1e3,
            f_des,
            f_cmd,
            f_meas,
            f_meas / f_des if f_des != 0.0 else math.nan,
            s.top_disp_m * to_full_x,
            s.top_vel_mps * to_full_v,
            s.top_disp_m,
            s.top_vel_mps,
            s.top_acc_mps2,
            getattr(s, "base_moment_Nm", math.nan) * to_full_m / 1e3,
            energy.work_measured_J,
            energy.work_desired_J,
            energy.error_J,
            wall,
        )
        rows[i] = row
        if clean_col is not None:
            clean_col[i] = phys.load_cell_clean_N
        aero_wall[i] = t_aero - t0
        phys_wall[i] = t_done - t_phys
        if not ideal:
            st.estimates.write(d, i, s.time_s)
        if body_pos is not None:
            phys.body_positions(out=body_pos[i])
        rec.n = i + 1
        reason = getattr(phys, "halt_reason", None) or _check(s, f_meas, limits) or monitor.update(f_meas, f_des)
        if reason is None and energy_limit is not None and abs(energy.error_J) > energy_limit:
            reason = f"energy error {energy.error_J:.3g} J beyond the limit {energy_limit:g} J (model scale)"
        if reason:
            status = f"stopped at t = {s.time_s:.3f} s (model): {reason}"
            break
        if stream.sink is not None and rec.n - stream.sent >= st.sink_every:
            stream.send(rec.record(st.meta, "running"), rec.n)
    return status


def _check(s, f_meas: float, limits: SafetyLimits) -> str | None:
    isfinite = math.isfinite
    if not (
        isfinite(s.load_cell_N)
        and isfinite(s.top_disp_m)
        and isfinite(s.top_vel_mps)
        and isfinite(s.top_acc_mps2)
        and isfinite(f_meas)
    ):
        return "a sensor reading is not finite (the simulation diverged)"
    if abs(s.top_disp_m) > limits.stroke_limit_m:
        return f"tower-top stroke {s.top_disp_m * 1e3:.1f} mm beyond the limit {limits.stroke_limit_m * 1e3:.1f} mm"
    if abs(s.load_cell_N) > 1.5 * limits.force_limit_N:
        return f"load-cell force {s.load_cell_N:.2f} N beyond 1.5 x the actuator limit {limits.force_limit_N:.2f} N"
    return None
