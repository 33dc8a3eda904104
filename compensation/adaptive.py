"""Adaptive delay compensation from an online-identified inverse loading-system model (paper Sec. 2.2).

Two forms share one implementation, differing in the *lead* d (steps between a command and the
measurement it is regressed against) and in the guards:

* ``adaptive-paper`` (:class:`PaperAdaptiveCompensator`): eqs. (3)-(17) as printed, d = 0. The model
  (3) regresses the command c_i on c_{i-1..i-p} and on m_i..m_{i-q+1}; the command law (15)-(17) puts
  the desired force f_{i+1} in place of m_{i+1}. With a loading delay of eta > 1 steps, m_i has not yet
  responded to c_i, so (3) cannot represent the loading system and (16) has no look-ahead.
* ``adaptive`` (:class:`AdaptiveCompensator`, the default): the delay-aligned form. With d ~ eta the
  model is
      c_{i-d} = sum_{j=1..p} th_c^j c_{i-d-j} + sum_{l=1..q} th_m^l m_{i+1-l}                  (A1)
  (the inverse of an ARX loading model with a d-step dead time, C(q^-1) c_{i-d} = M(q^-1) m_i), updated by
  RLS (7)-(8) when m_i arrives and started offline by (9)-(11). The command law (``past_output="model"``)
  makes the *model's* output d+1 steps ahead equal the predicted desired force:
      C(q^-1) c_{i+1} = M(q^-1) F_{i+1+d},   F_{i+1+d} = f^_{i+1+d}  (older F: the earlier targets)   (A3-A4)
  a feedforward filter M/C of the targets, in which no measured force appears; zeros of the identified
  model outside the stability radius are replaced by their DC gain (NPZ-ignore). f^ comes from an online AR
  model of the desired force's increments (``predictor="ar"``) or a Lagrange/least-squares polynomial.
  ``past_output="measured"`` is the law first built, (A2): X_t = f_{i+1}, f^_t, and the measured m_t
  (t <= i) in place of the outputs; in a closed loop with d = 1, q = 3 it has the unstable root
  z = -th_m^2/th_m^1 (1.72 on the MuJoCo tower), which the check of C alone does not see.
See docs/compensators.md for the derivation.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.compensation import rls_jit
from rthm_mj.compensation.base import Compensator, check_bool, check_int, check_positive, check_range
from rthm_mj.compensation.dsp import lfilter
from rthm_mj.compensation.instrumental import InstrumentalVariables, instrumental_start
from rthm_mj.compensation.polynomial import lagrange_extrapolation_coefficients, noise_gain
from rthm_mj.compensation.prefilter import LowPass
from rthm_mj.compensation.rls import RecursiveLeastSquares, offline_start

#: Largest noise gain reported (``_noise_gain``): an unstable recursion's impulse response overflows beyond it.
NOISE_GAIN_CEILING = 1e12

#: relative distance |r_C - r_M| <= tol * max(1, |r_C|) at which a zero of C beyond the stability radius and a root
#: of M count as one common factor (IV estimator; ``AdaptiveCompensator._law_polynomials``)
COMMON_ROOT_TOL = 0.05


def regression_rows(commands, measured, *, p: int, q: int, lead: int):
    """Rows of model (A1) from an identification record: Y_i = c_{i-d},
    phi_i = [c_{i-d-1}, ..., c_{i-d-p}, m_i, ..., m_{i-q+1}] for every i with a complete row.
    With lead = 0 these are the rows of eqs. (3)-(5) and (11)."""
    c = np.asarray(commands, dtype=float).reshape(-1)
    m = np.asarray(measured, dtype=float).reshape(-1)
    if c.shape != m.shape:
        raise ValueError(f"identification: command and measured histories differ in length ({c.size} vs {m.size})")
    d = lead
    i0 = max(d + p, q - 1)
    idx = np.arange(i0, c.size)
    if idx.size == 0:
        raise ValueError(f"identification record too short: {c.size} samples, need > {i0}")
    cols = [c[idx - d - j] for j in range(1, p + 1)] + [m[idx - k] for k in range(q)]
    return np.column_stack(cols), c[idx - d]


def instrument_rows(commands, *, p: int, q: int, lead: int, lags: int):
    """Instruments of the batch IV start for the rows of ``regression_rows`` (same rows, same order): the commands
    c_{i-d}, c_{i-d-1}, ..., c_{i-d-K} (K = max(p, q - 1 + lags)) of the identification record, which is computed,
    not measured, so its samples are uncorrelated with the load-cell noise in the m regressors. The c regressors
    are among them; the m regressors m_i ... m_{i-q+1} are projected on the command history that produced them.
    Lags before the record's start are NaN (the caller drops those rows)."""
    c = np.asarray(commands, dtype=float).reshape(-1)
    d = lead
    K = max(p, q - 1 + lags)
    idx = np.arange(max(d + p, q - 1), c.size)
    cols = []
    for j in range(K + 1):
        k = idx - d - j
        cols.append(np.where(k >= 0, c[np.maximum(k, 0)], np.nan))
    return np.column_stack(cols)


def ls_extrapolation_coefficients(order: int, window: int, s: float) -> np.ndarray:
    """Weights w_0..w_{W-1} with p(s) = sum_k w_k y(-k) for the least-squares polynomial of degree ``order``
    through the ``window`` newest samples y(0), y(-1), ..., y(-(W-1)), evaluated s steps ahead (a
    Savitzky-Golay-type extrapolator, Savitzky & Golay 1964). Exact on every polynomial of degree <= order;
    with W = order + 1 it is the Lagrange extrapolation of Sec. 2.1, a longer window lowers the noise gain."""
    if window < order + 1:
        raise ValueError(f"predictor_window must be >= predictor_order + 1 = {order + 1}, got {window}")
    nodes = -np.arange(window, dtype=float)
    V = np.vander(nodes, order + 1, increasing=True)  # V[k, j] = t_k^j
    v = float(s) ** np.arange(order + 1)
    return v @ np.linalg.pinv(V)


def _unpack(identification):
    try:
        cmd, meas = identification
    except (TypeError, ValueError):
        raise ValueError("identification must be a pair (command_history, measured_history)") from None
    return cmd, meas


def schur_stable(a, radius: float = 1.0) -> bool:
    """True if all roots of z^p + a_1 z^(p-1) + ... + a_p lie strictly inside |z| < radius.

    Schur-Cohn test by the step-down (reverse Levinson) recursion: the polynomial is stable iff every
    reflection coefficient has magnitude < 1 (e.g. Proakis & Manolakis, *Digital Signal Processing*,
    Sec. 3.6.7). Roots scale with z -> z/radius by a_j -> a_j / radius^j."""
    p = len(a)
    if p == 0:
        return True
    b = [float(a[j]) / radius ** (j + 1) for j in range(p)]
    for m in range(p, 0, -1):
        k = b[m - 1]
        if not (abs(k) < 1.0):
            return False
        den = 1.0 - k * k
        b = [(b[j] - k * b[m - 2 - j]) / den for j in range(m - 1)]
    return True


class AdaptiveCompensator(Compensator):
    """Delay-aligned adaptive compensator (the default ``adaptive``).

    Parameters
    ----------
    dt, tau : exchange period and loading delay (same unit).
    p, q : numbers of command and measurement parameters (>= 1). p = 1, q = 1 represents a linearly
        interpolated fractional delay exactly, p = 2, q = 3 (default) adds a first-order lag (FOH).
    forgetting : RLS lambda in [0.9, 1].
    lead : d, whole steps between a command and the measurement regressed on it. Default: with
        identification data, chosen from them (see ``_choose_lead``); without, the integer nearest eta,
        at least 1 (floor(eta) = 2 at eta = 2.2).
    predictor_order : degree of the polynomial extrapolation of the desired force over the d steps
        beyond f(i+1) (0..3; default 1), used by ``predictor="lagrange"`` and during the AR warm-up.
    predictor_window : samples of the least-squares polynomial fit (default predictor_order + 1: Lagrange).
    predictor : "ar" (default for ``adaptive``): AR model of order ``ar_order`` of the desired force's
        increments, fitted online by RLS with ``ar_forgetting`` after ``ar_warmup`` exchanges; "lagrange".
    past_output : "model" (default): command law (A4); "measured": the measured-feedback law (A2).
    estimator : "ls" (the default) or "iv": instrumental variables, online (recursive IV
        with the model law's targets as instruments for the measured forces, anchored at a least-squares
        recursion run beside it in the directions the instruments do not determine: ``compensation.instrumental``)
        and in the offline start (two-stage least squares on the identification record's command lags):
        consistent under load-cell noise, but with a start-up transient on slow rigs (LC3, 30 ms / 15 ms rig: force
        error 0.54 N RMS over the first second against 0.15 N with least squares; found by ``rthm study
        interlock``), so it is opt-in. "ls": the recursive least squares (7)-(8) and the least-squares start
        (9)-(11), biased under load-cell noise (errors in variables: the noisy measured force is a regressor); the
        only one with ``past_output="measured"``, whose commands feed back the measured force (no IV: refused). See
        docs/compensators.md, "Errors in variables".
    iv_lags : command lags beyond the q - 1 of the regressors that the IV start projects the measured forces on
        (1..200, default 16).
    iv_ridge : relative Tikhonov weight of the IV's anchoring at least squares (``InstrumentalVariables``;
        (0, 1e-3], default 1e-10).
    prefilter_hz, prefilter_order : optional Butterworth low-pass (cut-off in cycles per time unit of ``dt``, below
        the exchange Nyquist; order 1 or 2) applied to every signal of the regression (commands, measurements,
        targets; online and in the start): weighs the fit toward low frequencies (docs/compensators.md). Default
        None: no prefilter.
    adapt : True (default): the RLS update (7)-(8) and the AR predictor run online; False: the compensator keeps
        its offline start and the fixed predictor rows (a frozen, linear filter: ``linear_filter`` describes
        it for the whole test).
    identification : (command_history, measured_history) of an offline test for the start (9)-(11).
        Without it the start is a pure d-step delay with a loose covariance (flagged).
    trace_factor : trace(P) bound = trace_factor * max(1, (1 - lambda) L) * trace(P0), L the number of
        identification rows ((1 - lambda) L P0 is about the steady covariance under forgetting with the
        identification record's excitation); None disables the bound.
    stability_radius : largest accepted root radius of the command polynomial (0 < r <= 1).
    cond_max : condition-number bound of the offline start before it is regularised.
    compiled : True (default): the per-exchange work (RLS or IV update, AR predictor, stability test, model law)
        by compiled kernels where numba runs (``compensation.rls_jit``: the same arithmetic, the same numbers);
        False: the numpy path alone (the reference the tests compare with, and this compensator's code and cost
        before the kernels).
    force_limit, rate_limit : optional actuator limits (see Compensator).
    """

    name = "adaptive"
    _check_stability_default = True
    _past_output_default = "model"
    _predictor_default = "ar"
    # least squares: the IV's start-up transient on slow rigs trips the calibrated interlocks (see estimator)
    _estimator_default = "ls"

    def __init__(
        self,
        dt: float,
        tau: float,
        *,
        p: int = 2,
        q: int = 3,
        forgetting: float = 0.999,
        lead: int | None = None,
        predictor_order: int = 1,
        identification=None,
        trace_factor: float | None = 100.0,
        stability_radius: float = 0.98,
        cond_max: float = 1e12,
        check_stability: bool | None = None,
        past_output: str | None = None,
        predictor_window: int | None = None,
        predictor: str | None = None,
        ar_order: int = 4,
        ar_forgetting: float = 0.9995,
        ar_warmup: int = 100,
        adapt: bool = True,
        estimator: str | None = None,
        iv_lags: int = 16,
        iv_ridge: float = 1e-10,
        prefilter_hz: float | None = None,
        prefilter_order: int = 2,
        compiled: bool = True,
        **limits,
    ):
        super().__init__(dt, tau, **limits)
        self.compiled = check_bool("compiled", compiled)
        po = self._past_output_default if past_output is None else past_output
        if po not in ("model", "measured"):
            raise ValueError(f"past_output must be 'model' or 'measured', got {past_output!r}")
        self.past_output = po
        if estimator is None:
            estimator = self._estimator_default if po == "model" else "ls"
        if estimator not in ("iv", "ls"):
            raise ValueError(f"estimator must be 'iv' or 'ls', got {estimator!r}")
        if estimator == "iv" and po != "model":
            raise ValueError(
                "estimator 'iv' needs past_output='model' (its instruments are the model law's targets; the "
                "measured-feedback law's commands carry the load-cell noise)"
            )
        self.estimator = estimator
        self.iv_lags = check_int("iv_lags", iv_lags, 1, 200)
        self.iv_ridge = check_range("iv_ridge", iv_ridge, 1e-300, 1e-3)
        self.prefilter_hz = check_positive("prefilter_hz", prefilter_hz, allow_none=True)
        check_int("prefilter_order", prefilter_order, 1, 2)
        self._pf = None if prefilter_hz is None else [LowPass(dt, self.prefilter_hz, prefilter_order) for _ in range(3)]
        self.p = check_int("p", p, 1)
        self.q = check_int("q", q, 1)
        self.forgetting = check_range("forgetting (lambda)", forgetting, 0.9, 1.0)
        self._auto_lead = lead is None
        self.lead = max(1, int(math.floor(self.eta + 0.5))) if lead is None else check_int("lead", lead, 0)
        self.predictor_order = check_int("predictor_order", predictor_order, 0, 3)
        predictor = self._predictor_default if predictor is None else predictor
        if predictor not in ("lagrange", "ar"):
            raise ValueError(f"predictor must be 'lagrange' or 'ar', got {predictor!r}")
        self.predictor = predictor
        self.ar_order = check_int("ar_order", ar_order, 1, 32)
        self.ar_forgetting = check_range("ar_forgetting", ar_forgetting, 0.9, 1.0)
        self.ar_warmup = check_int("ar_warmup", ar_warmup, 0)
        self.adapt = check_bool("adapt", adapt)
        self.predictor_window = (
            self.predictor_order + 1
            if predictor_window is None
            else check_int("predictor_window", predictor_window, self.predictor_order + 1, 200)
        )
        self.trace_factor = check_positive("trace_factor", trace_factor, allow_none=True)
        self.stability_radius = check_range("stability_radius", stability_radius, 1e-6, 1.0)
        self.cond_max = check_positive("cond_max", cond_max)
        self.check_stability = self._check_stability_default if check_stability is None else bool(check_stability)
        # the compiled per-exchange kernels (rls_jit; None: the numpy paths) and what they need that never changes:
        # radius ** (j + 1) as schur_stable computes it, work buffers
        self._kernels = rls_jit.KERNELS if compiled else None
        ns = max(self.p, self.ar_order)
        self._radius_pow, self._radius_at = np.empty(ns), math.nan
        self._schur_b, self._schur_b_new, self._neg = np.empty(ns), np.empty(ns), np.empty(self.p)
        n = self.p + self.q
        if self._auto_lead and identification is not None:
            # the model law (A4) handles unstable zeros itself (NPZ-ignore): d = floor(eta), the dead time
            # that the record's transport delay guarantees; the literal law needs a stable fit (_choose_lead)
            self.lead = (
                max(1, int(math.floor(self.eta))) if self.past_output == "model" else self._choose_lead(identification)
            )
        d = self.lead
        r = self.predictor_order
        # predictor rows: E[s] gives f^_{i+1+s} from [f_{i+1}, f_i, ..., f_{i+1-r}] for s = 0..d
        W = self.predictor_window
        if self.predictor == "ar":
            W = max(W, self.ar_order + 2)
        self._E = np.vstack([ls_extrapolation_coefficients(r, W, float(s)) for s in range(d + 1)])
        # the l-th measurement parameter (l = 1..q) looks at X_{i+d+2-l}: future (desired) if l <= d+1
        self._n_future = min(self.q, d + 1)
        self._future_idx = np.array([d + 1 - k for k in range(1, self._n_future + 1)], dtype=int)
        self._fir = np.empty(W)
        self._fallback = np.zeros(W)
        self._fallback[: r + 1] = lagrange_extrapolation_coefficients(r, self.eta)  # Sec. 2.1 over the full eta
        lfilter([1.0], [1.0, -0.5], np.zeros(2))  # the compiled filter loaded now, not at a logged step in the loop
        self._theta0, self._P0, self._start_info = self._start(identification)
        if self.estimator == "iv":
            # the IV moments start from the identification record's (A0, b0); without one from the loose start
            A0, b0 = self._iv_moments0
            self._rls = InstrumentalVariables(
                n,
                self.forgetting,
                theta_ls0=self._theta0,
                P_ls0=self._P0,
                A0=A0,
                b0=b0,
                ridge=self.iv_ridge,
                compiled=compiled,
            )
        else:
            self._rls = RecursiveLeastSquares(n, self.forgetting, theta0=self._theta0, P0=self._P0, compiled=compiled)
        self._E_fixed = self._E.copy()
        self._ar = RecursiveLeastSquares(
            self.ar_order,
            self.ar_forgetting,
            P0=1e6 * np.eye(self.ar_order),
            trace_max=1e6 * self.ar_order,
            compiled=compiled,
        )
        self._ar_phi = np.empty(self.ar_order)
        eye = np.eye(W)
        self._ar_inc0 = eye[: self.ar_order] - eye[1 : self.ar_order + 1]
        self._ar_inc = np.empty_like(self._ar_inc0)
        self._ar_new = np.empty(W)  # a . inc of the compiled rows
        self._C = np.empty(self.p + d + 1)  # c_i, c_{i-1}, ...   (commands sent)
        self._M = np.empty(max(self.q, 1))  # m_i, m_{i-1}, ...
        self._F = np.empty(self.q + d)  # targets F_{i+1+d}, F_{i+d}, ... of the model law (A4); the IV's instruments
        self._z = np.empty(n)  # instruments of the recursive IV
        if self._pf is None:
            self._Cf, self._Mf, self._Ff = self._C, self._M, self._F  # the regression sees the raw signals
        else:  # the prefiltered commands, measurements and targets that the regression sees
            self._Cf, self._Mf, self._Ff = np.empty_like(self._C), np.empty_like(self._M), np.empty_like(self._F)
        self._D = np.empty(W)  # f_{i+1}, f_i, ...
        self._phi = np.empty(n)
        self._theta_good = np.empty(n)
        self._log = self._log_buffers()
        self.reset()

    # -- start (9)-(11) -----------------------------------------------------------------------------
    def _start(self, identification):
        """Start (9)-(11). For the IV also the start moments (A0, b0) in ``_iv_moments0``: those of the two-stage
        least squares on the identification record, or, without one, A0 = I and b0 = theta0 (set again at the
        first call, when the loose start's covariance is known). theta0 and P0 are the least-squares start (the
        IV's anchor)."""
        n = self.p + self.q
        if identification is None:
            theta0 = np.zeros(n)
            theta0[self.p] = 1.0  # pure d-step delay: c_{i-d} = m_i
            self._iv_moments0 = (np.eye(n), theta0.copy())
            # no record, no offline fit: its condition number is reported as 0 (start_identified = 0 says why)
            return theta0, None, {"cond": 0.0, "regularised": 0.0, "rows": 0.0, "identified": 0.0}
        cmd, meas = _unpack(identification)
        if self._pf is not None:
            cmd, meas = self._pf[0].filter(cmd), self._pf[1].filter(meas)
        Phi, Y = regression_rows(cmd, meas, p=self.p, q=self.q, lead=self.lead)
        k0 = 0
        if self._pf is not None:  # drop the filters' start (their steady state at the first sample is a guess)
            k0 = min(int(math.ceil(2.0 / (self.prefilter_hz * self.dt))), Y.size // 2)
            Phi, Y = Phi[k0:], Y[k0:]
        theta0, P0, info = offline_start(Phi, Y, cond_max=self.cond_max)
        if self.estimator == "iv":
            Z = instrument_rows(cmd, p=self.p, q=self.q, lead=self.lead, lags=self.iv_lags)[k0:]
            ok = np.all(np.isfinite(Z), axis=1)
            if np.count_nonzero(ok) < Z.shape[1]:
                raise ValueError(
                    f"identification record too short for the IV start: {np.count_nonzero(ok)} rows for "
                    f"{Z.shape[1]} instruments (lower iv_lags or take a longer record)"
                )
            _, _, _, Phi_hat = instrumental_start(Phi[ok], Y[ok], Z[ok], cond_max=self.cond_max)
            self._iv_moments0 = (Phi_hat.T @ Phi_hat, Phi_hat.T @ Y[ok])
        info["identified"] = 1.0
        return theta0, P0, info

    def _choose_lead(self, identification) -> int:
        """Automatic lead from the identification record: the smallest d in d0 .. d0 + 3
        (d0 = max(1, floor(eta))) whose offline fit has a stable command polynomial. The loading
        system's own dynamics (a force-loop lag) add to the transport delay tau, and a lead shorter than
        the effective delay makes the inverse model non-minimum-phase (an unstable recursion (A2));
        a longer lead than needed loses the commands the inverse needs and fits worse."""
        cmd, meas = _unpack(identification)
        d0 = max(1, int(math.floor(self.eta)))
        for d in range(d0, d0 + 4):
            try:
                Phi, Y = regression_rows(cmd, meas, p=self.p, q=self.q, lead=d)
                theta, _, _ = offline_start(Phi, Y, cond_max=self.cond_max)
            except ValueError:
                continue
            if self._model_ok(theta, lead=d):
                return d
        return d0  # none stable: keep d0; the run-time check then falls back (flagged)

    def reset(self) -> None:
        if hasattr(self, "_rls"):
            self._rls.reset()
            self._ar.reset()
            self._E[:] = self._E_fixed
            self._set_trace_bound(self._P0)
        super().reset()

    def _set_trace_bound(self, P0) -> None:
        if self.trace_factor is None or P0 is None:
            self._rls.trace_max = None
            return
        L = max(1.0, self._start_info["rows"])
        self._rls.trace_max = self.trace_factor * max(1.0, (1.0 - self.forgetting) * L) * float(np.trace(P0))

    def _reset(self) -> None:
        self._ng, self._ng_at = math.nan, None
        self._n_seen = 0
        self._n_valid_m = 0  # consecutive good measurements (a NaN blocks rows that contain it)
        self._n_unstable = 0
        self._flag_unstable = False
        self._have_good = False
        self._flag_fallback = False
        self._n_fallback = 0
        self._C.fill(0.0)
        self._M.fill(0.0)
        self._F.fill(0.0)
        self._D.fill(0.0)

    # -- one exchange -------------------------------------------------------------------------------
    def _step(self, desired_next: float, measured: float, measured_ok: bool) -> float:
        C, M, D = self._C, self._M, self._D
        p, q, d = self.p, self.q, self.lead
        if self._n_seen == 0:
            # flat start: before the test the system rested at the first desired force
            C.fill(desired_next)
            M.fill(measured if measured_ok else desired_next)
            self._F.fill(desired_next)  # at rest the model output equals its (flat) input
            D.fill(desired_next)
            if self._pf is not None:
                m0 = measured if measured_ok else desired_next
                for f, x0 in zip(self._pf, (desired_next, m0, desired_next), strict=True):
                    f.reset(x0)
                self._Cf.fill(desired_next)
                self._Mf.fill(m0)
                self._Ff.fill(desired_next)
            if self._P0 is None:
                # no identification: a loose start, as weak as one sample of 1 % of this magnitude
                s = 1e-2 * max(abs(desired_next), 1e-12)
                P0 = np.eye(p + q) / (s * s)
                if self.estimator == "iv":
                    self._rls.reset(P0=P0, A0=np.linalg.inv(P0))
                else:
                    self._rls.reset(P0=P0)
                self._P0 = P0
                self._start_info["rows"] = 1.0
                self._set_trace_bound(P0)
            self._mark_if_stable(self._rls.theta)
        else:
            M[1:] = M[:-1]
            M[0] = measured
            if self._pf is not None:
                self._Mf[1:] = self._Mf[:-1]
                self._Mf[0] = self._pf[1].step(measured)
            D[1:] = D[:-1]
            D[0] = desired_next
        if self.predictor == "ar":
            self._ar_predictor(D)
        self._n_valid_m = self._n_valid_m + 1 if measured_ok else 0
        # RLS update (7)-(8) on the row that m_i completes: y = c_{i-d}, phi = [c_{i-d-1..i-d-p}, m_i..m_{i-q+1}]
        if self.adapt and self._n_seen > d + p and self._n_valid_m >= q:
            phi, Cf = self._phi, self._Cf
            phi[:p] = Cf[d + 1 : d + 1 + p]
            phi[p:] = self._Mf[:q]
            if self.estimator == "iv":
                # instruments: the same commands, and for m_i..m_{i-q+1} the targets F_i..F_{i-q+1} set when the
                # commands that produce them were computed (noise-free; F[0] is still F_{i+d} here)
                z = self._z
                z[:p] = phi[:p]
                z[p:] = self._Ff[d : d + q]
                self._rls.update(phi, Cf[d], z)
            else:
                self._rls.update(phi, Cf[d])
        theta = self._rls.theta
        self._flag_unstable = False
        if self.past_output == "model":
            self._n_seen += 1
            F = self._F
            F[1:] = F[:-1]
            F[0] = float(self._E[d] @ D)  # new target: the desired force predicted d steps beyond f_{i+1}
            if self._pf is not None:
                self._Ff[1:] = self._Ff[:-1]
                self._Ff[0] = self._pf[2].step(F[0])
            return self._model_law(theta)
        if self.check_stability:
            if self._mark_if_stable(theta):
                th = theta
            else:
                self._flag_unstable = True
                self._n_unstable += 1
                th = self._theta_good if self._have_good else None
        else:
            th = theta
        self._n_seen += 1
        self._flag_fallback = th is None
        if th is None:
            # no stable parameters yet: plain polynomial extrapolation of the desired force (Sec. 2.1)
            self._n_fallback += 1
            return float(self._fallback @ D)
        # command law (A2) / (16)
        c = float(np.dot(th[:p], C[:p]))
        nf = self._n_future
        np.dot(th[p : p + nf], self._E[self._future_idx], out=self._fir)
        c += float(np.dot(self._fir, D))
        if q > nf:
            c += float(np.dot(th[p + nf :], M[: q - nf]))
        return c

    def _ar_predictor(self, D) -> None:
        """Wiener-type predictor (A5): an AR model of the desired force's increments, fitted online by RLS,
        iterated over the d steps beyond f_{i+1}; stored as rows of _E (linear in the buffer D)."""
        n, d = self.ar_order, self.lead
        if not self.adapt:
            return  # frozen: the fixed (Lagrange / LS) rows
        if self._kernels is not None:  # the steps below in one compiled call (the same arithmetic)
            ar = self._ar
            code, scale = self._kernels.ar_predictor(
                D,
                self._n_seen > n + 1,
                self._n_seen >= self.ar_warmup,
                *ar.kernel_state(self._ar_phi, 0.0),
                self._radius_powers(),
                self._schur_b,
                self._schur_b_new,
                self._ar_inc0,
                self._ar_inc,
                self._E,
                self._ar_new,
            )
            if code >= 0:
                ar.record(code, scale)
            return
        if self._n_seen > n + 1:
            phi = self._ar_phi
            phi[:] = D[1 : n + 1] - D[2 : n + 2]
            self._ar.update(phi, D[0] - D[1])
        if self._n_seen < self.ar_warmup:
            return  # keep the fixed (Lagrange) rows until the AR has data
        a = self._ar.theta
        # accept only an AR model whose increment recursion is stable (else keep the previous rows)
        if not schur_stable([-float(x) for x in a], self.stability_radius):
            return
        inc = self._ar_inc
        inc[:] = self._ar_inc0  # increments f_{i+1-j} - f_{i-j} (j = 0..n-1) as rows over D
        E = self._E
        E[0] = 0.0
        E[0, 0] = 1.0
        for s_ in range(1, d + 1):
            new = a @ inc
            E[s_] = E[s_ - 1] + new
            inc[1:] = inc[:-1]
            inc[0] = new

    def _stable_kernel(self, a) -> bool:
        """``schur_stable(-a, stability_radius)`` by the compiled kernel (``a``: a float array)."""
        return self._kernels.schur_step_down(a, -1.0, self._radius_powers(), self._schur_b, self._schur_b_new)

    def _radius_powers(self):
        """stability_radius ** (j + 1), j = 0.., as ``schur_stable`` computes them (again when the radius changed)."""
        if self._radius_at != self.stability_radius:
            self._radius_at = r = self.stability_radius
            self._radius_pow[:] = [r ** (j + 1) for j in range(self._radius_pow.size)]
        return self._radius_pow

    def _command_polynomial(self, theta):
        """C(q^-1) = 1 - sum th_c^j q^-j of the recursion, with NPZ-ignore where it has zeros at or beyond
        the stability radius: each such factor (1 - r q^-1) is replaced by its DC value (1 - r)
        (Butterworth, Pao & Abramovitch 2012, Mechatronics 22:577, "NPZ-Ignore"). Returns (coefficients,
        replaced) with coefficients[0] != 0."""
        p = self.p
        cpoly = np.empty(p + 1)
        cpoly[0] = 1.0
        cpoly[1:] = -theta[:p]
        if not self.check_stability:
            return cpoly, False
        if (
            self._stable_kernel(theta[:p])
            if self._kernels is not None
            else schur_stable(cpoly[1:], self.stability_radius)
        ):
            return cpoly, False
        r = np.roots(cpoly)
        bad = np.abs(r) >= self.stability_radius
        gain = float(np.real(np.prod(1.0 - r[bad])))
        return gain * np.atleast_1d(np.real(np.poly(r[~bad]))), True

    def _law_polynomials(self, theta):
        """(C, M, replaced) of the model law: C after NPZ-ignore (``_command_polynomial``) and M = th_m. With the IV
        estimator a zero of C beyond the stability radius that M shares (a root of M within
        ``COMMON_ROOT_TOL`` of it) is a common factor of the model q^-d C/M, which it leaves unchanged and which
        an over-parameterised model's IV estimate may carry anywhere (docs/compensators.md, "Anchoring");
        NPZ-ignore then replaces that factor by its DC value in M too, so the pair still cancels."""
        p, q = self.p, self.q
        cpoly, replaced = self._command_polynomial(theta)
        mpoly = theta[p : p + q]
        if not replaced or self.estimator != "iv" or q < 2 or not mpoly[0] != 0.0:
            return cpoly, mpoly, replaced
        rc = np.roots(np.concatenate(([1.0], -theta[:p])))
        rm = list(np.roots(mpoly))
        kept, gain = [], 1.0
        for r in rc[np.abs(rc) >= self.stability_radius]:
            if rm:
                k = int(np.argmin([abs(r - x) for x in rm]))
                if abs(r - rm[k]) <= COMMON_ROOT_TOL * max(1.0, abs(r)):
                    gain *= 1.0 - rm.pop(k)
        if gain == 1.0:
            return cpoly, mpoly, replaced
        kept = np.real(np.poly(rm)) if rm else np.ones(1)
        m_new = np.zeros(q)
        m_new[: kept.size] = float(mpoly[0]) * float(np.real(gain)) * kept
        return cpoly, m_new, replaced

    def _model_law(self, th) -> float:
        """(A4): c_{i+1} = [sum_l th_m^l F_{i+d+2-l} - sum_{j>=1} C_j c_{i+1-j}] / C_0 with the targets F, the
        predicted desired forces, each set when its command was computed (= the model's own output y^
        while no limit clips the command): a feedforward filter M(q^-1)/C(q^-1) of the targets, stable
        whenever C is (NPZ-ignore makes it so); no measured force enters the command."""
        C, F, q = self._C, self._F, self.q
        if self._kernels is not None:  # the compiled law where C needs no NPZ-ignore (the same arithmetic)
            pw = self._radius_powers()
            ok, c = self._kernels.model_law(
                th, self.p, q, F, C, self.check_stability, pw, self._schur_b, self._schur_b_new, self._neg
            )
            if ok:
                self._flag_unstable = False
                return c
        cpoly, mpoly, replaced = self._law_polynomials(th)
        self._flag_unstable = replaced
        if replaced:
            self._n_unstable += 1
        k = cpoly.size - 1
        c = float(np.dot(mpoly, F[:q])) - float(np.dot(cpoly[1:], C[:k]))
        return c / float(cpoly[0])

    def _model_ok(self, theta, lead: int | None = None) -> bool:
        """Command polynomial z^p - th_c^1 z^(p-1) - ... - th_c^p inside the stability radius (a stable
        recursion (A2)). Only C is checked: the output polynomial th_m^1 z^(q-1) + ... + th_m^q is not (the
        measured-feedback law's unstable root z = -th_m^2/th_m^1 of the module docstring is not caught here).
        ``lead`` is accepted for the caller's readability and does not change the check."""
        if self._kernels is not None:
            return self._stable_kernel(np.asarray(theta[: self.p], dtype=float))
        if not schur_stable([-theta[j] for j in range(self.p)], self.stability_radius):
            return False
        return True

    def _mark_if_stable(self, theta) -> bool:
        if self._model_ok(theta):
            self._theta_good[:] = theta
            self._have_good = True
            return True
        return False

    def _commit(self, command: float) -> None:
        C = self._C
        C[1:] = C[:-1]
        C[0] = command
        if self._pf is not None:
            self._Cf[1:] = self._Cf[:-1]
            self._Cf[0] = self._pf[0].step(command)

    # -- logging ------------------------------------------------------------------------------------
    def _estimates(self) -> dict[str, float]:
        # logged every exchange: the names, the index ramps and the buffer of C are made once (_log_buffers)
        th, rls, p = self._rls.theta, self._rls, self.p
        names, c_poly, c_tail, ramp_c, ramp_m = self._log
        out = dict(zip(names, th.tolist(), strict=True))
        np.negative(th[:p], out=c_tail)  # C(z^-1) = 1 - sum th_c^j z^-j
        m_poly = th[p:]  # M(z^-1) = sum th_m^l z^-(l-1)
        c1, m1 = float(c_poly.sum()), float(m_poly.sum())
        if abs(c1) > 1e-12 and abs(m1) > 1e-12:
            delay = self.lead + float(ramp_c @ c_poly) / c1 - float(ramp_m @ m_poly) / m1
            gain = c1 / m1
        else:
            delay = gain = math.nan  # model has no defined DC gain
        info = self._start_info
        out["delay_steps"] = delay
        out["delay_s"] = delay * self.dt if math.isfinite(delay) else math.nan
        out["dc_gain"] = gain
        out["lead_steps"] = float(self.lead)
        out["noise_gain"] = self._noise_gain()
        out["trace_P"] = float(np.trace(rls.P))
        out["trace_clipped"] = float(rls.trace_clipped)
        out["n_trace_clips"] = float(rls.n_trace_clips)
        out["n_covariance_resets"] = float(rls.n_covariance_resets)
        out["unstable_recursion"] = float(self._flag_unstable)
        out["n_unstable"] = float(self._n_unstable)
        out["fallback"] = float(self._flag_fallback)
        out["n_fallback"] = float(self._n_fallback)
        out["start_cond"] = float(info["cond"])
        out["start_regularised"] = float(info["regularised"])
        out["start_identified"] = float(info["identified"])
        return out

    def _log_buffers(self):
        """(theta names, C's coefficients [1, -th_c] with a view of their tail, the ramps 0..p and 0..q-1) of
        ``_estimates``."""
        n = self.p + self.q
        c_poly = np.ones(self.p + 1)
        return tuple(f"theta_{k}" for k in range(n)), c_poly, c_poly[1:], np.arange(self.p + 1), np.arange(self.q)

    def linear_filter(self):
        """The model law (A4) at the present parameters: targets F = E[d] . [f_{i+1}, f_i, ...] (the predictor's
        present rows: the fixed Lagrange/LS rows after ``reset``), command C(q^-1) c = M(q^-1) F with C after
        NPZ-ignore. The measured-feedback law (A2) feeds back the measured force: None."""
        if self.past_output != "model":
            return None
        cpoly, mpoly, _ = self._law_polynomials(self._rls.theta)
        return np.convolve(mpoly, self._E[self.lead]), cpoly.copy()

    def _noise_gain(self, n_impulse: int = 512, refresh: int = 50) -> float:
        """2-norm of the first ``n_impulse`` samples of the impulse response from white noise on the desired force
        to the command, with the current parameters (FIR part of (A2) or (A4) through 1/C(z)): the command's std
        for unit white noise over that horizon. Defined for every parameter set: for a stable C(z) it is the
        filter's noise gain (the tail beyond 512 samples is negligible), for an unstable one it grows like
        |z|^n_impulse and says "unusable"; capped at NOISE_GAIN_CEILING (a float that overflows there carries no
        more information). Cached and refreshed every ``refresh`` exchanges (the hybrid loop logs estimates every
        step)."""
        if self._ng_at is not None and self._n_calls - self._ng_at < refresh:
            return self._ng
        th = self._rls.theta
        p, nf = self.p, self._n_future
        x = np.zeros(n_impulse)
        x[0] = 1.0
        with np.errstate(over="ignore", invalid="ignore"):  # an unstable recursion may overflow: capped below
            if self.past_output == "model":
                # (A4): targets F = E[d] . f, command = M(q^-1) F through 1/C(q^-1) (after NPZ-ignore)
                cpoly, mpoly, _ = self._law_polynomials(th)
                h = lfilter(np.convolve(mpoly, self._E[self.lead]), cpoly, x)
            else:
                fir = th[p : p + nf] @ self._E[self._future_idx]
                h = lfilter(fir, np.concatenate(([1.0], -th[:p])), x)
            ng = noise_gain(h)
        ng = ng if math.isfinite(ng) and ng < NOISE_GAIN_CEILING else NOISE_GAIN_CEILING
        self._ng, self._ng_at = ng, self._n_calls
        return ng


class PaperAdaptiveCompensator(AdaptiveCompensator):
    """Eqs. (3)-(17) read literally (``adaptive-paper``): lead 0, no stability check, no trace bound,
    by default. NaN input and actuator limits are still guarded (the base class does that)."""

    name = "adaptive-paper"
    _check_stability_default = False
    _past_output_default = "measured"
    _predictor_default = "lagrange"
    _estimator_default = "ls"

    def __init__(
        self,
        dt: float,
        tau: float,
        *,
        p: int = 2,
        q: int = 3,
        forgetting: float = 0.999,
        identification=None,
        trace_factor: float | None = None,
        **kw,
    ):
        if "lead" in kw:
            raise ValueError("adaptive-paper has no lead parameter (eq. 3 regresses on the current measurement)")
        super().__init__(
            dt,
            tau,
            p=p,
            q=q,
            forgetting=forgetting,
            lead=0,
            identification=identification,
            trace_factor=trace_factor,
            **kw,
        )
