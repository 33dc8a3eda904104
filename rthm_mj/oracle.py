"""The oracle bound of a test configuration, and the diagnostics of a run (prediction / inversion / noise split,
force-tracking transfer function, the RTHS benchmark's tracking criteria).

**Oracle.** The best any compensator could do on the same rig, wind, seed and sensor noise: the true future desired
force through the exact inverse of the loading system. It uses what no compensator has — the simulator's
noise-free pulse response h of command -> load cell (``true_pulse_response``) and the desired force of the run
itself — so it is a bound, not a method. The command is c_{i+1} = sum_n g_n F_{i+1+D-n} with h * g = delta_D
(8192 taps, no regularisation) and targets F_t = f_t up to the present (the closed loop runs for real: the
aerodynamic feedback through the tower is in it) and, for the D future steps, the present desired force plus
the increments of the previous pass's desired force, F_{i+1+k} = f_{i+1} + (f'_{i+1+k} - f'_{i+1}). The passes
converge fast: only k <= D step increments are carried over (a plain fixed point on whole records would not: at
the tower mode the aerodynamic damping exceeds the structural, and that iteration diverges there). Pass 1 starts
(``attach_oracle``) from the reference run's desired force where the reference is of the test's tower (the
default): the trajectory of perfect tracking on this rig, which the oracle approaches, and one that does not
depend on the test's compensator, so neither does the bound. (Started from the test's own desired force, 2 passes
left the bound depending on the compensator: on LC3 the tower-top J1 was 1.15 % from a ``none`` test, 0.67 % from
a preview-inverse one, 0.64 % converged. Against 4 passes from the reference, on LC1-LC5 2 passes from it are
within 0.007 pp, from a preview-inverse test's 0.036 pp, from a ``none`` test's 0.51 pp.) With another reference
tower (the as-built tower against the design reference) the reference's trajectory is not this rig's perfect
tracking, and pass 1 starts from the test's own desired force: on LC2 2 passes from the reference leave the
tower-top J1 0.08 pp from converged, from the preview-inverse test 0.0013 pp (``benchmarks/bench_oracle_start.py
--tower as-built``). ``passes`` (default 2), the start and the last pass's change are reported.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.config import TestConfig
from rthm_mj.diagnostics import error_split, force_tracking_tf, pure_delay_response, tracking_criteria
from rthm_mj.errors import RthmError
from rthm_mj.hybrid import run_loop
from rthm_mj.identify import drive_open_loop
from rthm_mj.result import HybridTestResult
from rthm_mj.virtual_test import (
    SCALE,
    _limits,
    compute_metrics,
    dt_full,
    make_physical,
    make_rotor,
    make_tower,
    make_wind,
    n_exchanges,
    run_reference,
)

PULSE_N = 0.1  # pulse of the noise-free response test (model scale); the rig is linear at this amplitude
PULSE_SAMPLES = 4096  # 41 s: the tower mode (1 % damping) has decayed to < 1e-5 of its start
ORACLE_LEAD = 3  # look-ahead of the exact inverse (steps beyond f_{i+1})
ORACLE_TAPS = 8192  # the exact inverse's length: its truncation error is below 1e-4 (it rings at the antiresonance)


def true_pulse_response(cfg: TestConfig, f0: float, n: int = PULSE_SAMPLES) -> np.ndarray:
    """Noise-free pulse response of the test rig (command -> load cell, model scale, exchange clock, pairing of
    ``rthm_mj.identify``): a pulse of ``PULSE_N`` over one exchange from rest at the preload ``f0``."""
    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=False)
    phys.reset(preload_N=f0)
    c = np.full(n, f0)
    c[0] += PULSE_N
    return (drive_open_loop(phys, c) - f0) / PULSE_N


def exact_inverse(h: np.ndarray, lead: int = ORACLE_LEAD, taps: int = ORACLE_TAPS) -> np.ndarray:
    """FIR g with h * g = delta_lead (no regularisation), from the pulse response h."""
    n = 1 << 16
    H = np.fft.rfft(h, n)
    w = 2.0 * np.pi * np.arange(H.size) / n
    return np.fft.irfft(np.exp(-1j * w * lead) / H, n)[:taps].copy()


class _Oracle:
    """The oracle's command law (see the module docstring); ``future``: the previous pass's desired force.

    The desired-force history is a doubled ring (each sample written at p and p + m): the m latest samples are
    always one contiguous slice, oldest first, so an exchange costs one dot product and no copy of the history."""

    estimates: dict[str, float] = {}

    def __init__(self, g: np.ndarray, lead: int, future: np.ndarray):
        self._g_rev = np.asarray(g, dtype=float)[::-1].copy()
        self._lead = int(lead)
        m = self._g_rev.size - self._lead
        self._g_past, self._g_ahead = self._g_rev[:m], self._g_rev[m:]
        self._future = np.asarray(future, dtype=float)
        last = self._future.size - 1
        # the future samples each step reads: j + 1 .. j + lead, held at the record's last one
        self._ahead_at = np.minimum(np.arange(last + 1)[:, None] + np.arange(1, self._lead + 1), last)
        self._ring = None
        self._pos = 0
        self._i = 0

    def command(self, desired_next: float, measured: float) -> float:
        m, fut = self._g_past.size, self._future
        if self._ring is None:
            self._ring = np.full(2 * m, desired_next)  # at rest before the start
        j = min(self._i, fut.size - 1)
        ahead = desired_next + fut[self._ahead_at[j]] - fut[j]
        p = self._pos = (self._pos + 1) % m
        ring = self._ring
        ring[p] = ring[p + m] = desired_next
        self._i += 1
        return float(self._g_past @ ring[p + 1 : p + 1 + m] + self._g_ahead @ ahead)


def run_oracle(cfg: TestConfig, wind, desired, *, passes: int = 2, h: np.ndarray | None = None) -> tuple:
    """(oracle run record, the change of the desired force in the last pass, N rms) from a first guess
    ``desired`` of the desired-force record (model scale)."""
    rotor = make_rotor(cfg, wind)
    f0 = rotor.initial_thrust_N / SCALE.factor("force")
    h = true_pulse_response(cfg, f0) if h is None else h
    g = exact_inverse(h)
    n = n_exchanges(cfg)
    guess = np.full(n, f0)
    d = np.asarray(desired, dtype=float)[:n]
    guess[: d.size] = d
    change = math.nan
    rec = None
    for _ in range(passes):
        rotor = make_rotor(cfg, wind)
        phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)
        phys.reset(preload_N=f0)
        rec = run_loop(
            phys,
            rotor,
            n,
            scale=SCALE,
            compensator=_Oracle(g, ORACLE_LEAD, guess),
            run_name="oracle",
            meta={"run": "oracle", "tower": cfg.tower},
            initial_force_N=f0,
            limits=_limits(cfg),
        )
        new = rec["FDes_[N]"]
        change = float(np.sqrt(np.mean((new - guess[: new.size]) ** 2)))
        if rec.n < n:
            break
        guess = new.copy()
    return rec, change


def loading_response_of(result: HybridTestResult):
    """The compensator's loading-system model (see rthm_mj.diagnostics.error_split)."""
    comp = result.parts.get("compensator")
    fn = getattr(comp, "loading_response", None)
    if callable(fn):
        return fn
    tau = result.identification.get("compensator_tau_ms", 0.0) * 1e-3
    return pure_delay_response(tau / result.config["dt_exchange_s"])


def _window(cfg: TestConfig, n: int) -> int:
    skip = min(cfg.metrics_skip_full_s, 0.25 * cfg.duration_full_s)
    return min(int(round(skip / dt_full(cfg))), max(n - 16, 0))


def tracking_diagnostics(result: HybridTestResult, cfg: TestConfig) -> dict:
    """Tracking criteria, the error split and the force-tracking transfer function of the test (model scale)."""
    t = result.test
    k0 = _window(cfg, t.n)
    f, m = t["FDes_[N]"], t["FMeas_[N]"]
    dt = cfg.dt_exchange_s
    out: dict = {"tracking": tracking_criteria(f[k0:], m[k0:], dt)}
    if "FMeasClean_[N]" in t.channels:
        out["error_split"] = error_split(f, m, t["FMeasClean_[N]"], t["FCmd_[N]"], loading_response_of(result), k0)
    fr, gain, delay, coh = force_tracking_tf(f[k0:], m[k0:], dt)
    marks = _marks_hz(result)
    at = {}
    for name, fm in marks.items():
        j = int(np.argmin(np.abs(fr - fm)))
        at[name] = {"f_hz": float(fr[j]), "gain": float(gain[j]), "delay_ms": float(delay[j])}
    keep = fr <= 25.0
    out["transfer"] = {
        "f_hz": fr[keep],
        "gain": gain[keep],
        "delay_ms": delay[keep],
        "coherence": coh[keep],
        "at": at,
    }
    return out


def _marks_hz(result: HybridTestResult) -> dict:
    """Tower frequency and rotor 1P / 3P, model scale (Hz)."""
    f_scale = SCALE.factor("time")  # model frequency = full-scale frequency x sqrt(lambda)
    rpm = float(np.nanmean(result.test["RotSpeed_[rpm]"])) if result.test.n else math.nan
    out = {"1P": rpm / 60.0 * f_scale, "3P": 3.0 * rpm / 60.0 * f_scale}
    f1 = result.test.meta.get("tower_f1_model_hz")
    if f1 is not None:
        out["tower"] = float(f1)
    return out


def attach_diagnostics(
    result: HybridTestResult, cfg: TestConfig, *, oracle: bool = True, passes: int = 2, computed=None
) -> None:
    """Add "tracking", "error_split", "transfer" and (``oracle``) "oracle" to ``result.metrics`` (``computed``:
    see ``attach_oracle``)."""
    result.metrics.update(tracking_diagnostics(result, cfg))
    if oracle:
        attach_oracle(result, cfg, passes=passes, computed=computed)


def oracle_from_reference(cfg: TestConfig, passes: int = 2) -> tuple:
    """(oracle record, last pass's change) of ``cfg`` started from its reference's desired force, computing the
    wind and the reference itself (the same numbers as the test's: both are deterministic). For a process beside
    the one that runs the test (``rthm run`` on two CPUs); ``attach_oracle(..., computed=...)`` takes it."""
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    if ref.n == 0 or not ref.completed:
        raise RthmError(f"the reference did not complete ({ref.status}): the oracle starts from the test instead")
    return run_oracle(cfg, wind, ref["FDes_[N]"], passes=passes)


def attach_oracle(result: HybridTestResult, cfg: TestConfig, *, passes: int = 2, wind=None, computed=None) -> None:
    """Add "oracle" to ``result.metrics`` and its record to ``result.parts`` (``wind``: the test's, where the
    result no longer holds it; ``computed``: ``oracle_from_reference(cfg, passes)``'s result, computed beside the
    test, taken where the oracle starts from the reference)."""
    wind = result.parts.get("wind") if wind is None else wind
    # the first guess: the reference's desired force where the reference is of the test's tower (see the module
    # docstring), else the test's
    ref = result.reference
    usable = ref is not None and ref.n > 0 and "FDes_[N]" in ref.channels
    start = "reference" if usable and cfg.reference_is_test_tower else "test"
    if computed is not None and start == "reference":
        rec, change = computed
    else:
        guess = (ref if start == "reference" else result.test)["FDes_[N]"]
        rec, change = run_oracle(cfg, wind, guess, passes=passes)
    om = compute_metrics(rec, result.reference, cfg)
    om["status"] = rec.status
    om["last_pass_change_N"] = change
    om["passes"] = passes
    om["start"] = start
    k0 = _window(cfg, rec.n)
    if rec.n - k0 >= 16:
        om["tracking"] = tracking_criteria(rec["FDes_[N]"][k0:], rec["FMeas_[N]"][k0:], cfg.dt_exchange_s)
    result.metrics["oracle"] = om
    result.parts["oracle_record"] = rec
