"""``preview-inverse``: the rotor's previewed targets through the inverse of an identified loading-system model.

The two parts of a delay compensator's error, treated separately:

* **prediction** — the desired force one loop delay ahead is not extrapolated from its past: the numerical
  substructure computes it from the known wind (``rthm_mj.aero.preview``) and hands it in (``command_ahead``);
* **inversion** — the command is the target sequence through a regularised inverse of the command -> load-cell
  model fitted to a broadband identification record (``rthm_mj.compensation.loading_fit``: a maximum-length
  PRBS, the Steiglitz-McBride output-error fit). The model holds the delay, the force-loop lag and the tower mode
  with and without the rod (the resonance / antiresonance pair), so the inverse removes them all.

Command law (compensation indexing, see ``compensation.base``; model m_k = sum_j h_j c_{k-j}):

    c_{i+1} = sum_{n=0}^{N-1} g_n F_{i+1+D-n},     h * g ~ delta_D   (``inverse_fir``)

with targets F_t = f_t (the desired force, t <= i+1) and F_{i+1+D} the preview of lead D made now; the targets
in between are the previews made at the earlier exchanges. No measured force enters the command (feedforward:
nothing to destabilise); without a preview (plain ``command``) the newest target is held, F_{i+1+D} = f_{i+1}.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.compensation.base import Compensator, check_bool, check_int, check_range
from rthm_mj.compensation.compiled import available, njit
from rthm_mj.compensation.loading_fit import delay_of, dominant_mode_hz
from rthm_mj.compensation.loading_model import LEAD_SEARCH, choose_lead, fit_stable
from rthm_mj.compensation.preview_inverse_linear import LookAheadFilter, lookahead_filter
from rthm_mj.compensation.timing_adapt import TimingEstimator

#: the longest look-ahead (exchanges beyond f_{i+1}); the rotor's preview reaches 100 steps
MAX_LEAD = 100
#: the longest timing correction (exchanges the command is delayed by when the rig has become faster than its
#: identified model); the rig becoming slower is not corrected (that would need one more exchange of preview)
MAX_TIMING_DELAY = 2.0


def _causal_cubic(d: float) -> np.ndarray:
    """Weights on x_k, x_{k-1}, x_{k-2}, x_{k-3} that give x at k - d, 0 <= d <= 1 (Lagrange through the four
    newest samples: gain within 0.5 % and phase within 0.6 degrees of a pure delay up to 10 Hz at 100 Hz)."""
    nodes = np.array([0.0, -1.0, -2.0, -3.0])
    w = np.ones(4)
    for j in range(4):
        for m in range(4):
            if m != j:
                w[j] *= (-d - nodes[m]) / (nodes[j] - nodes[m])
    return w


_causal_cubic_kernel = njit(_causal_cubic)


@njit
def _step_kernel(buf, ints, g_rev, raw, delay, weights, ahead, leads, has_ahead, desired_next, lead, timed, offset):
    """``PreviewInverseCompensator._step``'s numpy path after the timing estimator's ``measured`` (the caller's),
    compiled: the state arrays in place (``ints``: [pos]; ``delay``: [the delay the correction's ``weights`` were
    made for]), the raw command returned. ``offset``: the timing estimator's ``offset_steps``."""
    n = buf.size // 2
    pos = ints[0]
    if pos < 0:  # first call: the past and the gap hold the present desired force
        for i in range(buf.size):  # a loop, not buf[:] = x: the same values, ~1.3 s less to compile
            buf[i] = desired_next
        pos = 0
    pos = (pos + 1) % n
    ints[0] = pos
    ok = has_ahead
    if ok:
        total = 0.0
        for v in ahead:
            total += v
        ok = math.isfinite(total)
    if not ok:
        k = pos % n
        buf[k] = desired_next
        buf[k + n] = desired_next
    else:
        for j in range(leads.size):
            k = (pos - (lead - leads[j])) % n
            buf[k] = ahead[j]
            buf[k + n] = ahead[j]
    k = (pos - lead) % n
    buf[k] = desired_next
    buf[k + n] = desired_next
    start = (pos + 1) % n
    out = np.dot(g_rev, buf[start : start + n])
    if not timed:
        return out
    for j in range(raw.size - 1, 0, -1):
        raw[j] = raw[j - 1]
    raw[0] = out
    d = -offset
    if d <= 0.0:
        return out
    if d != delay[0]:
        delay[0] = d
        w = _causal_cubic_kernel(d - int(d))
        for i in range(weights.size):  # as above
            weights[i] = w[i]
    k = int(d)
    return np.dot(weights, raw[k : k + 4])


def _record(broadband):
    try:
        cmd, meas, offset = broadband
    except (TypeError, ValueError):
        raise ValueError(
            "preview-inverse needs a broadband identification record (command, measured, offset_N)"
        ) from None
    cmd = np.asarray(cmd, dtype=float).reshape(-1)
    meas = np.asarray(meas, dtype=float).reshape(-1)
    if cmd.shape != meas.shape or cmd.size < 200:
        raise ValueError(f"broadband record: command and measured must be equal and >= 200 samples, got {cmd.size}")
    if not (np.all(np.isfinite(cmd)) and np.all(np.isfinite(meas)) and math.isfinite(float(offset))):
        raise ValueError("broadband record holds non-finite values")
    return cmd - float(offset), meas - float(offset)


def _lead_param(value):
    if value is None or value == "auto":
        return None
    return check_int("lead_steps", value, 1, MAX_LEAD)


class PreviewInverseCompensator(Compensator):
    """Previewed targets through the regularised inverse of the identified loading system.

    Parameters (beyond ``Compensator``'s)
    -------------------------------------
    broadband : (command, measured, offset_N) of an identification record that starts at rest at ``offset_N``
        (``rthm_mj.identify``: a PRBS at the exchange rate). Required.
    lead_steps : look-ahead D of the inverse and of the preview it asks for (steps beyond the desired force of
        the next exchange), 1..100, or "auto" (the default): the shortest D whose inverse is within 0.5 % of exact
        (``loading_model.choose_lead``). On the design rig that is D = 1: the fitted model is minimum phase with
        one step of dead time (h_0 = 0, h_1 = 0.86), its inverse error is the same at D = 1..6 (0.07 %), and the
        one-step preview is the most accurate and the cheapest (one BEM solve, no coasting). Measured on LC3
        (100 s): thrust / displacement J3 0.52 / 0.60 % at D = 1, 0.74 / 0.89 % at D = 2. A rig with a longer
        dead time, or zeros outside the unit circle (anti-causal inverse), gets the longer look-ahead it needs
        (40 ms transport delay + 11-20 ms lag: D = 4-10).
    taps : length of the inverse FIR, 16..8192. The inverse rings at the lightly damped antiresonance (zero at
        |z| = 0.998: a time constant of ~480 exchanges), so the default 4096 keeps the truncation error of
        h * g - delta_D at 0.2 % (1024: 2.4 %; measured on the design tower's fitted model).
    regularisation : lambda of the inverse relative to max |H|^2, [0, 1] (limits its gain where |H| is small).
        Default 1e-6: it must stay far below |H|^2 / max |H|^2 at the antiresonance (0.36^2 / 2.7^2 = 0.018 on
        the rig), or the inverse misses the pair it is there to remove.
    nb, na, nk : orders of the fitted model z^-nk B / A (numerator, denominator, dead time in samples); nk
        "auto" (the default) reads the dead time off the record (``loading_model.dead_time``; a neighbour is kept
        where its fit reproduces the record clearly better, ``loading_model.fit_stable``). The fit is made
        stable if it is not (``loading_model.fit_stable``; ``fit_info`` says how).
    adapt_timing : follow the rig's timing error against the model online (``timing_adapt``: dead band 1.5 ms,
        at most 0.3 ms per second of test) and shift the inverse by it. Default true.
    compiled : True (default): the per-exchange step (the target ring, the inverse's product, the timing estimate
        and its correction) by compiled kernels where numba runs (``compensation.compiled``: the numpy path's
        arithmetic and order, the products by the same BLAS calls; command_ahead ~7 instead of ~51 us); False: the
        numpy path, the reference ``tests/test_comp_preview_inverse_jit.py`` compares it with.
    """

    name = "preview-inverse"

    def __init__(
        self,
        dt: float,
        tau: float,
        *,
        broadband=None,
        lead_steps="auto",
        taps: int = 4096,
        regularisation: float = 1e-6,
        nb: int = 8,
        na: int = 6,
        nk="auto",
        refresh: bool = False,
        adapt_timing: bool = True,
        compiled: bool = True,
        force_limit=None,
        rate_limit=None,
    ):
        super().__init__(dt, tau, force_limit=force_limit, rate_limit=rate_limit)
        lead = _lead_param(lead_steps)
        self.taps = check_int("taps", taps, 16, 8192)
        if lead is not None and self.taps <= lead:
            raise ValueError(f"taps must exceed lead_steps ({lead}), got {self.taps}")
        self.regularisation = check_range("regularisation", regularisation, 0.0, 1.0)
        self.nb = check_int("nb", nb, 0, 30)
        self.na = check_int("na", na, 0, 30)
        nk_fixed = None if nk is None or nk == "auto" else check_int("nk", nk, 0, 20)
        check_bool("refresh", refresh)
        check_bool("adapt_timing", adapt_timing)
        self.compiled = check_bool("compiled", compiled) and available()
        if broadband is None:
            raise ValueError("preview-inverse needs a broadband identification record (command, measured, offset_N)")
        u, y = _record(broadband)
        self.offset = float(broadband[2])
        self.model, self.fit_info = fit_stable(u, y, nb=self.nb, na=self.na, nk=nk_fixed)
        self.nk = self.model.nk
        # the regularised inverse on a fine grid, G = conj(H) e^{-jwD} / (|H|^2 + lambda max |H|^2) for a
        # look-ahead D (``loading_fit.inverse_fir``, the grid kept to try several D)
        grid = 1 << 15
        self._w = 2.0 * np.pi * np.arange(grid // 2 + 1) / grid
        self._H = self.model.response(self._w)
        lam = self.regularisation * float(np.max(np.abs(self._H))) ** 2
        self._G = np.conj(self._H) / (np.abs(self._H) ** 2 + lam)
        self._dc = float(self._H[0].real)
        if lead is None:
            first = max(1, self.nk)
            self.lead_steps, g, self.inverse_error = choose_lead(
                self._inverse, first=first, last=min(first + LEAD_SEARCH, MAX_LEAD)
            )
        else:
            self.lead_steps = lead
            g, self.inverse_error = self._inverse(lead)
        if self.taps <= self.lead_steps:
            raise ValueError(f"taps must exceed lead_steps ({self.lead_steps}), got {self.taps}")
        self.g = g
        self.model_delay_steps = delay_of(self.model)
        self.refresh = refresh
        self.adapt_timing = adapt_timing
        #: what the loop is asked to preview: the desired force lead_steps beyond f_{i+1} (``refresh``: every
        #: lead 1..lead_steps again at each exchange, one BEM solve each)
        self.preview_leads = tuple(range(1, self.lead_steps + 1)) if refresh else (self.lead_steps,)
        #: the tower mode seen in the identified model (its most lightly damped pole pair), model-scale Hz: the
        #: rotor's look-ahead extrapolates the tower-top velocity as an oscillation at it
        self.preview_mode_hz = dominant_mode_hz(self.model, self.dt)
        self._timing = None
        if adapt_timing:
            self._timing = TimingEstimator(
                self.model, self.offset, lowest=-MAX_TIMING_DELAY, highest=0.0, compiled=self.compiled
            )
        self.reset()

    def _inverse(self, lead: int) -> tuple[np.ndarray, float]:
        """The inverse FIR with look-ahead ``lead``, its steady-state gain made exact, and its error
        |h * g - delta_lead| (on the grid)."""
        n = 2 * (self._w.size - 1)
        g = np.fft.irfft(self._G * np.exp(-1j * self._w * lead), n)[: self.taps]
        # the steady-state gain made exact: the mean thrust is ~10x its variation, so a DC error of the truncated,
        # regularised inverse costs more than the same error anywhere else (0.14 % -> 1.3 mN on a test plant whose
        # over-parameterised fit rings on both sides of the look-ahead; 1.5e-6 on the MuJoCo rig's model)
        dc = float(np.sum(g)) * self._dc
        if dc > 0.0:
            g = g / dc
        E = self._H * np.fft.rfft(g, n) - np.exp(-1j * self._w * lead)
        # Parseval on the grid: the 2-norm of the error sequence (the rfft's bins between 0 and Nyquist count twice)
        wts = np.full(E.size, 2.0)
        wts[0] = wts[-1] = 1.0
        err = float(np.sqrt(np.sum(wts * np.abs(E) ** 2) / n))
        return g, err

    def loading_response(self, w) -> np.ndarray:
        """The compensator's own loading-system model (frequency response at w rad per sample), for the
        diagnostics' error split."""
        return self.model.response(w)

    def describe(self) -> dict:
        """What was identified and chosen (recorded in ``metrics.json`` as ``compensator_model``)."""
        out = {
            "fit": self.fit_info.as_dict(),
            "lead_steps": self.lead_steps,
            "inverse_error": self.inverse_error,
            "model_delay_steps": self.model_delay_steps,
            "max_pole": float(np.max(np.abs(self.model.poles()))) if self.model.a.size > 1 else 0.0,
        }
        if self._timing is not None:
            out["timing_offset_steps"] = self._timing.offset_steps
            out["timing_estimate_steps"] = self._timing.estimate_steps
        return out

    # targets live in a doubled ring (every sample written twice) so the newest N are one contiguous slice
    def _reset(self) -> None:
        n = self.taps
        self._buf = np.full(2 * n, math.nan)
        # in arrays, for the compiled step to update in place: the index of F_{i+1+D} (the newest target; -1 before
        # the first call); the delay the timing correction's weights were made for, and the weights
        self._ints = np.array([-1], dtype=np.int64)
        self._delay = np.zeros(1)
        self._weights = _causal_cubic(0.0)
        self._ahead = None
        self._g_rev = self.g[::-1].copy()
        self._raw = np.zeros(8)  # the inverse's newest outputs, newest first (for the timing correction)
        self._leads = np.asarray(self.preview_leads, dtype=np.int64)
        self._no_ahead = np.empty(0)
        if self._timing is not None:
            self._timing.reset()

    def _put(self, back: int, value: float) -> None:
        """Write target ``value`` at ``back`` samples before the newest."""
        n = self.taps
        k = (int(self._ints[0]) - back) % n
        self._buf[k] = value
        self._buf[k + n] = value

    def command_ahead(self, desired_next: float, measured: float, previewed) -> float:
        """``command`` with the previewed desired force of lead ``lead_steps`` (the loop's look-ahead)."""
        pv = np.asarray(previewed, dtype=float).reshape(-1)
        if pv.size != len(self.preview_leads):
            raise ValueError(f"previewed must hold the leads {self.preview_leads}, got {pv.size} values")
        self._ahead = pv
        return self.command(desired_next, measured)

    def _step(self, desired_next: float, measured: float, measured_ok: bool) -> float:
        ahead = self._ahead
        self._ahead = None
        if self.compiled:
            timing = self._timing
            if timing is not None and self._ints[0] >= 0:  # m_i answers the command sent at the last call
                timing.measured(measured if measured_ok else math.nan)
            has = ahead is not None
            return _step_kernel(
                self._buf, self._ints, self._g_rev, self._raw, self._delay, self._weights,
                ahead if has else self._no_ahead, self._leads, has, desired_next, self.lead_steps,
                timing is not None, 0.0 if timing is None else timing.offset_steps,
            )  # fmt: skip
        n, D = self.taps, self.lead_steps
        pos = int(self._ints[0])
        if pos < 0:  # first call: the past and the gap hold the present desired force (start at rest)
            self._buf.fill(desired_next)
            pos = 0
        elif self._timing is not None:  # m_i answers the command sent at the last call
            self._timing.measured(measured if measured_ok else math.nan)
        pos = self._ints[0] = (pos + 1) % n
        # every preview finite (a NaN or an infinity makes the sum non-finite: one reduction checks all, 1.3 instead
        # of 3.3 us for np.all(np.isfinite(...)) on one value)
        ok = ahead is not None and math.isfinite(float(ahead.sum()))
        if not ok:  # no preview: hold the newest target
            self._put(0, desired_next)
        else:
            for lead, value in zip(self.preview_leads, ahead, strict=True):
                self._put(D - lead, float(value))
        self._put(D, desired_next)  # the real f_{i+1} replaces its preview
        start = (pos + 1) % n
        raw = float(np.dot(self._g_rev, self._buf[start : start + n]))
        if self._timing is None:
            return raw
        self._raw[1:] = self._raw[:-1]
        self._raw[0] = raw
        d = -self._timing.offset_steps  # the rig is faster than the model by d exchanges: send the command later
        if d <= 0.0:
            return raw
        if d != self._delay[0]:
            self._delay[0] = d
            self._weights = _causal_cubic(d - int(d))
        k = int(d)
        return float(np.dot(self._weights, self._raw[k : k + 4]))

    def _commit(self, command: float) -> None:
        if self._timing is not None:
            self._timing.sent(command)

    def linear_lookahead(self) -> LookAheadFilter:
        """The command as a linear filter of the desired force and of the previews, at the identified parameters
        (``compensation.preview_inverse_linear``: for a linear stability analysis of the loop)."""
        return lookahead_filter(self)

    def _estimates(self) -> dict[str, float]:
        out = {"inverse_error": self.inverse_error, "model_delay_steps": self.model_delay_steps}
        if self._timing is not None:
            out["timing_offset_steps"] = self._timing.offset_steps
            out["timing_estimate_steps"] = self._timing.estimate_steps
        return out
