"""The one interface every delay compensator keeps, plus the guards they share.

Timing convention (the same for every compensator, see docs/compensators.md):
at exchange step i the caller holds the latest measured force ``m_i`` and has just computed the desired
force ``f_{i+1}`` for the next step. ``command(desired_next=f_{i+1}, measured=m_i)`` returns the command
``c_{i+1}`` that belongs to step i+1. ``tau`` is the lag, in the caller's time unit, between a command
sample and the measured sample that it produces: a loading system with delay tau gives
``m_k ~ c(t_k - tau)``, so a perfect compensator makes ``m_k = f_k``. ``eta = tau / dt``.

Units: whatever force unit the caller uses (N at model scale in the hybrid loop, N at full scale in the
study); ``dt`` and ``tau`` in the same time scale.
"""

from __future__ import annotations

import abc
import copy
import math

#: exchanges the shadow of ``Compensator.prime`` runs: every kernel of the built-in laws is called by then (the
#: adaptive law's RLS update first runs on the 5th exchange, the preview-inverse timing estimate on the 2nd)
PRIME_EXCHANGES = 8


def check_positive(name: str, value, *, allow_none: bool = False):
    """Return ``value`` as float if it is finite and > 0, else raise ValueError naming the field."""
    if value is None and allow_none:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_range(name: str, value, lo: float, hi: float):
    """Return ``value`` as float if lo <= value <= hi (finite), else raise ValueError naming the range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}") from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value!r}")
    return v


def check_bool(name: str, value) -> bool:
    """Return ``value`` if it is True or False, else raise ValueError naming the field."""
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return value


def check_int(name: str, value, lo: int, hi: int | None = None) -> int:
    """Return ``value`` as int if it is an integer in [lo, hi], else raise ValueError naming the range."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int,))
        and not (isinstance(value, float) and value.is_integer())
    ):
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ValueError(f"{name} must be an integer {rng}, got {value!r}")
    return v


class Compensator(abc.ABC):
    """Base class: validated ``dt``/``tau``, NaN guard, force and rate limits, logging estimates.

    Subclasses implement ``_reset()`` and ``_step(desired_next, measured, measured_ok) -> float``
    (the raw command) and may override ``_commit(command)`` to store the command actually sent
    (after the limits) and ``_estimates()`` for their own logged quantities.

    Parameters
    ----------
    dt : exchange period (> 0), caller's time unit.
    tau : loading-system delay (>= 0), same unit.
    force_limit : optional |command| bound (> 0), caller's force unit; commands beyond it are clipped.
    rate_limit : optional |d command / dt| bound (> 0), force unit per time unit; clipped likewise.
    """

    name = "base"

    def __init__(self, dt: float, tau: float, *, force_limit=None, rate_limit=None):
        self.dt = check_positive("dt", dt)
        try:
            tau_f = float(tau)
        except (TypeError, ValueError):
            raise ValueError(f"tau must be a number >= 0, got {tau!r}") from None
        if not (math.isfinite(tau_f) and tau_f >= 0.0):
            raise ValueError(f"tau must be a finite number >= 0, got {tau!r}")
        self.tau = tau_f
        self.eta = self.tau / self.dt
        self.force_limit = check_positive("force_limit", force_limit, allow_none=True)
        self.rate_limit = check_positive("rate_limit", rate_limit, allow_none=True)

    # -- public interface ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget all history (the next call starts a fresh test)."""
        self._last_command = math.nan
        self._last_desired = math.nan
        self._last_measured = math.nan
        self._n_calls = 0
        self._n_nan = 0
        self._n_sat_force = 0
        self._n_sat_rate = 0
        self._flag_nan = False
        self._flag_sat_force = False
        self._flag_sat_rate = False
        self._reset()

    def command(self, desired_next: float, measured: float) -> float:
        """Command for the next step from the desired force f(i+1) and the latest measurement m(i).

        A non-finite ``desired_next`` holds the last command (and is flagged); a non-finite
        ``measured`` is replaced by the last good measurement and excluded from any estimation.
        """
        d = float(desired_next)
        m = float(measured)
        d_ok = math.isfinite(d)
        m_ok = math.isfinite(m)
        self._flag_nan = not (d_ok and m_ok)
        if self._flag_nan:
            self._n_nan += 1
        if not d_ok:
            if not math.isfinite(self._last_desired):
                raise ValueError("desired_next is not finite on the first call: no command to hold")
            d = self._last_desired
        if not m_ok:
            m = self._last_measured if math.isfinite(self._last_measured) else d
        raw = self._step(d, m, m_ok)
        if not d_ok or not math.isfinite(raw):
            # hold the last command: never pass NaN on to an actuator
            raw = self._last_command if math.isfinite(self._last_command) else d
            self._flag_nan = True
        cmd = self._limit(raw)
        self._commit(cmd)
        self._last_command = cmd
        self._last_desired = d
        self._last_measured = m
        self._n_calls += 1
        return cmd

    @property
    def estimates(self) -> dict[str, float]:
        """Internal quantities for logging (all floats; flags are 0.0 / 1.0)."""
        out = {
            "nan_input": float(self._flag_nan),
            "n_nan_input": float(self._n_nan),
            "saturated_force": float(self._flag_sat_force),
            "saturated_rate": float(self._flag_sat_rate),
            "n_saturated_force": float(self._n_sat_force),
            "n_saturated_rate": float(self._n_sat_rate),
        }
        out.update(self._estimates())
        return out

    def prime(self, force_N: float) -> None:
        """Run the command law's compiled code once before a loop's clock starts, so that its first exchanges
        do not carry the load of that code from numba's disk cache (3-8 ms a kernel, the first time in a
        process: 13 ms over the first two exchanges of preview-inverse; a lab link counts that as overruns).

        A deep copy of this compensator takes ``PRIME_EXCHANGES`` exchanges at the constant force ``force_N``
        (desired = measured; a look-ahead law gets it as its preview too); this compensator is not touched.
        Best effort: a copy that cannot be made or a law that refuses the constant input is left alone (the
        real exchange reports its own errors)."""
        try:
            shadow = copy.deepcopy(self)
            f = float(force_N)
            leads = tuple(getattr(shadow, "preview_leads", ()) or ())
            ahead = getattr(shadow, "command_ahead", None) if leads else None
            for _ in range(PRIME_EXCHANGES):
                if ahead is not None:
                    ahead(f, f, [f] * len(leads))
                else:
                    shadow.command(f, f)
        except Exception:  # noqa: BLE001 (priming only saves time: nothing of the test depends on it)
            return

    def linear_filter(self):
        """The command as a linear filter of the desired force at the present parameters, for a linear
        stability analysis: (b, a) with c_{i+1} = [sum_j b_j f_{i+1-j} - sum_{j>=1} a_j c_{i+1-j}] / a_0, i.e.
        C(z) = B(z^-1) / A(z^-1) F(z). None when the command is not such a filter (it feeds back the measured
        force, or its law is nonlinear). Subclasses whose command is one override this."""
        return None

    # -- for subclasses -----------------------------------------------------------------------------
    @abc.abstractmethod
    def _reset(self) -> None: ...

    @abc.abstractmethod
    def _step(self, desired_next: float, measured: float, measured_ok: bool) -> float: ...

    def _commit(self, command: float) -> None:  # noqa: B027 (an optional hook: a no-op unless overridden)
        """Called with the command actually sent (after the limits)."""

    def _estimates(self) -> dict[str, float]:
        return {}

    def _limit(self, c: float) -> float:
        self._flag_sat_force = False
        self._flag_sat_rate = False
        if self.rate_limit is not None and math.isfinite(self._last_command):
            step = self.rate_limit * self.dt
            lo, hi = self._last_command - step, self._last_command + step
            if c > hi or c < lo:
                c = hi if c > hi else lo
                self._flag_sat_rate = True
                self._n_sat_rate += 1
        if self.force_limit is not None and abs(c) > self.force_limit:
            c = math.copysign(self.force_limit, c)
            self._flag_sat_force = True
            self._n_sat_force += 1
        return c

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dt={self.dt}, tau={self.tau})"
