"""Identification of the loading system on the tower, as a lab does before a hybrid test (paper Fig. 2, Sec. 3).

Two records, both at the exchange rate and model scale:

1. the paper's delay test: a sine force command (default 0.4 N, 2 Hz) through the loading system onto the tower;
   the loop delay is the cross-correlation delay of the load-cell force behind the command (after the start-up
   transient). The paper finds ~22 ms.
2. offline data for the adaptive compensator's start (eqs. 9-11): a sine alone excites only two parameters of the
   p + q of the model (3), so the least-squares start of (9) would be singular. We add a band-limited random-phase
   multisine (default 0.2-12 Hz model scale: the full-scale thrust content 0.02-1.3 Hz incl. 3P and 6P, scaled by
   sqrt(90)), seeded, which is what the paper means by "fully consider the frequency components of sufficient
   offline signals".

3. optionally (``prbs_order``), a broadband record for a loading-system model: one period of a maximum-length
   PRBS (``compensation.loading_fit.mls``) of +-``prbs_amplitude_N`` about the preload, held over each exchange:
   a flat spectrum up to the exchange Nyquist frequency, starting at rest (what an output-error fit needs).

Pairing convention of the returned ``command``/``measured`` arrays, that of ``compensation/`` (see
``compensation/base.py``): ``command[k]`` is the motor command held over the exchange [t_{k-1}, t_k] and
``measured[k]`` the load-cell reading at t_k, the end of that exchange. In that indexing the loading system's lag
is ``compensator_tau_s = delay_s - dt``: the loop delay ``delay_s`` (what a lab reads off the two records on one
clock, the paper's ~22 ms) counts from the instant t_{k-1} the command is issued.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rthm_mj.compensation.loading_fit import mls
from rthm_mj.errors import ConfigError
from rthm_mj.metrics import xcorr_delay


@dataclass
class Identification:
    delay_s: float
    sine_command: np.ndarray
    sine_measured: np.ndarray
    command: np.ndarray
    measured: np.ndarray
    dt_s: float
    amplitude_N: float
    freq_hz: float
    offset_N: float = 0.0
    prbs_command: np.ndarray | None = None
    prbs_measured: np.ndarray | None = None

    @property
    def broadband(self) -> tuple[np.ndarray, np.ndarray, float] | None:
        """(command, measured, offset_N) of the PRBS record, or None if none was taken."""
        if self.prbs_command is None:
            return None
        return self.prbs_command, self.prbs_measured, self.offset_N

    @property
    def compensator_tau_s(self) -> float:
        """The delay to give a compensator (``compensation/`` indexing, see the module docstring)."""
        return max(self.delay_s - self.dt_s, 0.0)

    def summary(self) -> dict:
        return {
            "loop_delay_ms": self.delay_s * 1e3,
            "compensator_tau_ms": self.compensator_tau_s * 1e3,
            "amplitude_N": self.amplitude_N,
            "freq_hz": self.freq_hz,
            "dt_s": self.dt_s,
            "sine_samples": int(self.sine_command.size),
            "excitation_samples": int(self.command.size),
            "prbs_samples": 0 if self.prbs_command is None else int(self.prbs_command.size),
        }


def multisine(n: int, dt: float, f_lo: float, f_hi: float, rms: float, seed: int) -> np.ndarray:
    """Random-phase multisine with a flat amplitude spectrum on [f_lo, f_hi] Hz and the given RMS (seeded)."""
    rng = np.random.default_rng(seed)
    freqs = np.fft.rfftfreq(n, dt)
    band = (freqs >= f_lo) & (freqs <= f_hi)
    if not np.any(band):
        raise ConfigError(f"excitation band [{f_lo}, {f_hi}] Hz holds no frequency of a {n * dt:.2f} s record")
    spec = np.zeros(freqs.size, complex)
    spec[band] = np.exp(2j * np.pi * rng.random(int(band.sum())))
    x = np.fft.irfft(spec, n)
    return x * (rms / np.sqrt(np.mean(x * x)))


def drive_open_loop(rig, commands) -> np.ndarray:
    """Apply ``commands`` one per exchange; return the load-cell reading at the end of each exchange. A rig with
    its own open-loop ``drive`` (the MuJoCo rig: the same numbers, less Python an exchange) runs it; any other
    (a lab link) is driven through ``set_command`` / ``advance`` / ``read``."""
    drive = getattr(rig, "drive", None)
    if callable(drive):
        return drive(commands)
    commands = np.asarray(commands, dtype=float)
    measured = np.empty(commands.size)
    for i, c in enumerate(commands):
        rig.set_command(float(c))
        rig.advance()
        measured[i] = rig.read().load_cell_N
    return measured


def identify_loading_system(
    phys,
    *,
    amplitude_N: float = 0.4,
    freq_hz: float = 2.0,
    sine_s: float = 5.0,
    excitation_s: float = 10.0,
    offset_N: float = 0.0,
    band_hz: tuple[float, float] = (0.2, 12.0),
    seed: int = 0,
    prbs_order: int | None = None,
    prbs_amplitude_N: float = 0.2,
) -> Identification:
    """Run the delay test and record offline identification data on ``phys`` (a PhysicalSubstructure with its
    loading hardware). Model scale throughout. ``offset_N`` is the mean force (the test's preload)."""
    dt = phys.dt_exchange
    if not 0 < amplitude_N <= 10:
        raise ConfigError(f"amplitude must be in (0, 10] N, got {amplitude_N}")
    if not 0 < freq_hz < 0.5 / dt:
        raise ConfigError(f"freq must be in (0, {0.5 / dt:g}) Hz (below the exchange Nyquist), got {freq_hz}")
    if sine_s * freq_hz < 4:
        raise ConfigError(f"sine_s must hold at least 4 periods, got {sine_s} s at {freq_hz} Hz")
    # 1. delay test (Fig. 2)
    phys.reset(preload_N=offset_N)
    n_sine = int(round(sine_s / dt))
    t = np.arange(n_sine) * dt
    cmd_sine = offset_N + amplitude_N * np.sin(2 * np.pi * freq_hz * t)
    meas_sine = drive_open_loop(phys, cmd_sine)
    # cmd_sine[k] is issued at t_k, meas_sine[k] read at t_{k+1}: the cross-correlation delay of the two sequences
    # plus one exchange step is the loop delay on one clock. It is the actuator's continuous delay plus half an
    # exchange step of zero-order hold (the command is held over the exchange).
    skip = int(round(max(1.0, 2.0 / freq_hz) / dt))  # start-up transient of the tower and the lag
    delay = xcorr_delay(meas_sine[skip:], cmd_sine[skip:], dt, max_lag_s=0.5 / freq_hz) + dt
    # 2. offline data for eqs. (9)-(11)
    phys.reset(preload_N=offset_N)
    n_exc = int(round(excitation_s / dt))
    exc = offset_N + multisine(n_exc, dt, band_hz[0], band_hz[1], amplitude_N / 2.0, seed)
    meas = drive_open_loop(phys, exc)
    prbs_c = prbs_m = None
    if prbs_order is not None:  # 3. broadband record, from rest
        if not 0 < prbs_amplitude_N <= 5:
            raise ConfigError(f"prbs_amplitude_N must be in (0, 5] N, got {prbs_amplitude_N}")
        phys.reset(preload_N=offset_N)
        prbs_c = offset_N + prbs_amplitude_N * mls(prbs_order, seed=seed + 1)
        prbs_m = drive_open_loop(phys, prbs_c)
    return Identification(
        delay_s=float(delay),
        sine_command=cmd_sine,
        sine_measured=meas_sine,
        command=exc,
        measured=meas,
        dt_s=dt,
        amplitude_N=amplitude_N,
        freq_hz=freq_hz,
        offset_N=float(offset_N),
        prbs_command=prbs_c,
        prbs_measured=prbs_m,
    )
