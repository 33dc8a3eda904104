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

from rthm_mj.compensation.base import Compensator, check_int, check_range
from rthm_mj.compensation.loading_fit import (
    RationalModel,
    delay_of,
    dominant_mode_hz,
    fit_steiglitz_mcbride,
    inverse_error,
    inverse_fir,
)
from rthm_mj.compensation.preview_inverse_linear import LookAheadFilter, lookahead_filter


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


class PreviewInverseCompensator(Compensator):
    """Previewed targets through the regularised inverse of the identified loading system.

    Parameters (beyond ``Compensator``'s)
    -------------------------------------
    broadband : (command, measured, offset_N) of an identification record that starts at rest at ``offset_N``
        (``rthm_mj.identify``: a PRBS at the exchange rate). Required.
    lead_steps : look-ahead D of the inverse and of the preview it asks for (steps beyond the desired force of
        the next exchange), 1..20. Default 1: on the MuJoCo rig the fitted model is minimum phase with one step of
        dead time (h_0 = 0, h_1 = 0.86), so its inverse error is the same at D = 1, 2, 3, 4, 6 (0.07 %), and the
        one-step preview is the most accurate and the cheapest (one BEM solve, no coasting). Measured on LC3
        (100 s): thrust / displacement J3 0.52 / 0.60 % at D = 1, 0.74 / 0.89 % at D = 2. A rig whose model has
        zeros outside the unit circle needs a longer look-ahead (their inverse is anti-causal).
    taps : length of the inverse FIR, 16..8192. The inverse rings at the lightly damped antiresonance (zero at
        |z| = 0.998: a time constant of ~480 exchanges), so the default 4096 keeps the truncation error of
        h * g - delta_D at 0.2 % (1024: 2.4 %; measured on the design tower's fitted model).
    regularisation : lambda of the inverse relative to max |H|^2, [0, 1] (limits its gain where |H| is small).
        Default 1e-6: it must stay far below |H|^2 / max |H|^2 at the antiresonance (0.36^2 / 2.7^2 = 0.018 on
        the rig), or the inverse misses the pair it is there to remove.
    nb, na, nk : orders of the fitted model z^-nk B / A (numerator, denominator, dead time in samples).
    """

    name = "preview-inverse"

    def __init__(
        self,
        dt: float,
        tau: float,
        *,
        broadband=None,
        lead_steps: int = 1,
        taps: int = 4096,
        regularisation: float = 1e-6,
        nb: int = 8,
        na: int = 6,
        nk: int = 1,
        refresh: bool = False,
        force_limit=None,
        rate_limit=None,
    ):
        super().__init__(dt, tau, force_limit=force_limit, rate_limit=rate_limit)
        self.lead_steps = check_int("lead_steps", lead_steps, 1, 20)
        self.taps = check_int("taps", taps, 16, 8192)
        if self.taps <= self.lead_steps:
            raise ValueError(f"taps must exceed lead_steps ({self.lead_steps}), got {self.taps}")
        self.regularisation = check_range("regularisation", regularisation, 0.0, 1.0)
        self.nb = check_int("nb", nb, 0, 30)
        self.na = check_int("na", na, 0, 30)
        self.nk = check_int("nk", nk, 0, 20)
        if broadband is None:
            raise ValueError("preview-inverse needs a broadband identification record (command, measured, offset_N)")
        u, y = _record(broadband)
        self.model: RationalModel = fit_steiglitz_mcbride(u, y, nb=self.nb, na=self.na, nk=self.nk)
        if not self.model.stable:
            raise ValueError(
                "preview-inverse: the loading-system model fitted to the identification record is unstable "
                f"(poles |z| up to {np.max(np.abs(self.model.poles())):.3f}); lower na/nb or lengthen the record"
            )
        g = inverse_fir(self.model.response, lead=self.lead_steps, taps=self.taps, regularisation=regularisation)
        # the steady-state gain made exact: the mean thrust is ~10x its variation, so a DC error of the truncated,
        # regularised inverse costs more than the same error anywhere else (0.14 % -> 1.3 mN on a test plant whose
        # over-parameterised fit rings on both sides of the look-ahead; 1.5e-6 on the MuJoCo rig's model)
        dc = float(np.sum(g) * self.model.response(np.array([0.0]))[0].real)
        self.g = g / dc if dc > 0.0 else g
        h = self.model.pulse_response(self.taps)
        self.inverse_error = inverse_error(h, self.g, self.lead_steps)
        self.model_delay_steps = delay_of(self.model)
        self._g_rev = self.g[::-1].copy()
        if not isinstance(refresh, bool):
            raise ValueError(f"refresh must be true or false, got {refresh!r}")
        self.refresh = refresh
        #: what the loop is asked to preview: the desired force lead_steps beyond f_{i+1} (``refresh``: every
        #: lead 1..lead_steps again at each exchange, one BEM solve each)
        self.preview_leads = tuple(range(1, self.lead_steps + 1)) if refresh else (self.lead_steps,)
        #: the tower mode seen in the identified model (its most lightly damped pole pair), model-scale Hz: the
        #: rotor's look-ahead extrapolates the tower-top velocity as an oscillation at it
        self.preview_mode_hz = dominant_mode_hz(self.model, self.dt)
        self.reset()

    def loading_response(self, w) -> np.ndarray:
        """The compensator's own loading-system model (frequency response at w rad per sample), for the
        diagnostics' error split."""
        return self.model.response(w)

    # targets live in a doubled ring (every sample written twice) so the newest N are one contiguous slice
    def _reset(self) -> None:
        n = self.taps
        self._buf = np.full(2 * n, math.nan)
        self._pos = -1  # index of F_{i+1+D} (the newest target)
        self._ahead = None

    def _put(self, back: int, value: float) -> None:
        """Write target ``value`` at ``back`` samples before the newest."""
        n = self.taps
        k = (self._pos - back) % n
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
        n, D = self.taps, self.lead_steps
        if self._pos < 0:  # first call: the past and the gap hold the present desired force (start at rest)
            self._buf.fill(desired_next)
            self._pos = 0
        self._pos = (self._pos + 1) % n
        ok = ahead is not None and bool(np.all(np.isfinite(ahead)))
        if not ok:  # no preview: hold the newest target
            self._put(0, desired_next)
        else:
            for lead, value in zip(self.preview_leads, ahead, strict=True):
                self._put(D - lead, float(value))
        self._put(D, desired_next)  # the real f_{i+1} replaces its preview
        start = (self._pos + 1) % n
        return float(np.dot(self._g_rev, self._buf[start : start + n]))

    def linear_lookahead(self) -> LookAheadFilter:
        """The command as a linear filter of the desired force and of the previews, at the identified parameters
        (``compensation.preview_inverse_linear``: for a linear stability analysis of the loop)."""
        return lookahead_filter(self)

    def _estimates(self) -> dict[str, float]:
        return {"inverse_error": self.inverse_error, "model_delay_steps": self.model_delay_steps}
