"""Issue 9's acceptance study: the compensators on the load cases beside the oracle bound of the same runs, with a
wrong identified delay, on the as-built tower, and the cost per exchange (``benchmarks/bench_compensation.py``
prints it; the slow tests check it).

Every row is one virtual test (identification, test, the shared reference) on the full 380 s load case unless
``duration_full_s`` says otherwise; J in percent, full scale, as ``rthm run`` reports them.
"""

from __future__ import annotations

import numpy as np

from rthm_mj.loadcases import load_case
from rthm_mj.oracle import attach_diagnostics
from rthm_mj.virtual_test import make_wind, run_reference, run_test

OBJECTS = ("rot_thrust", "tower_top_displacement")
#: the design rig's transport delay and identified loop delay (s, model scale)
NOMINAL_TRANSPORT_DELAY_S = 0.010
NOMINAL_LOOP_DELAY_S = 0.0219


def rig_delay_errors(fraction: float = 0.2) -> dict[str, float]:
    """+-``fraction`` of the identified loop delay put on the actuator's transport delay, in whole 0.5 ms physics
    steps: 20 % -> 10 ms -> 14.5 / 5.5 ms; 10 % -> 12.0 / 8.0 ms."""
    step = 0.0005
    d = round(fraction * NOMINAL_LOOP_DELAY_S / step) * step
    pct = f"{fraction:.0%}"
    return {f"+{pct}": round(NOMINAL_TRANSPORT_DELAY_S + d, 4), f"-{pct}": round(NOMINAL_TRANSPORT_DELAY_S - d, 4)}


# Two readings of "a 20 % error in the identified delay": the rig's delay changes after the identification
# (``delay_error_rows``), or the identification itself is off by 20 % (``identified_delay_error_rows``).


def _js(metrics: dict) -> dict:
    return {k: {j: metrics[k][f"{j}_percent"] for j in ("J1", "J2", "J3")} for k in OBJECTS if k in metrics}


def _row(result) -> dict:
    m = result.metrics
    wall = result.test["StepWall_[s]"]
    row = {"status": result.status, **_js(m), "step_us_median": float(np.median(wall) * 1e6)}
    for key in ("oracle", "tracking", "error_split"):
        if key in m:
            row[key] = {**_js(m[key]), "status": m[key].get("status")} if key == "oracle" else m[key]
    return row


def load_case_rows(lc: int, compensators=("preview-inverse", "none"), duration_full_s: float = 380.0) -> dict:
    """The compensators on load case ``lc`` (one shared reference and wind); the first one's row carries the
    oracle bound and the diagnostics."""
    cfg = load_case(lc, duration_full_s=duration_full_s)
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    out = {}
    for n, comp in enumerate(compensators):
        c = cfg.replace(compensator=comp)
        r = run_test(c, wind=wind, reference=ref, broadband=n == 0)
        if n == 0:
            attach_diagnostics(r, c)
        out[comp] = _row(r)
    return out


def _delayed(x: np.ndarray, steps: float) -> np.ndarray:
    """``x`` delayed by ``steps`` samples (>= 0, linear interpolation, causal; at rest at x[0] before the start)."""
    n = int(np.floor(steps))
    phi = steps - n
    xp = np.concatenate([np.full(n + 1, x[0]), x])
    return ((1.0 - phi) * xp[1 : 1 + x.size] + phi * xp[: x.size]).copy()


def _shift_identification(delay_steps: float):
    """An identification whose records say the loading system is ``delay_steps`` exchanges slower (> 0) or faster
    (< 0) than it is: the measured records delayed, or the commands delayed instead, by linear interpolation
    (causal, as a real extra delay would be); the delay test's result moved with them."""
    import dataclasses

    def edit(ident):
        d = abs(delay_steps)
        changes = {"delay_s": ident.delay_s + delay_steps * ident.dt_s}
        pairs = (("measured", "command"), ("prbs_measured", "prbs_command"))
        for meas, cmd in pairs:
            if getattr(ident, meas) is None:
                continue
            key = meas if delay_steps > 0 else cmd
            changes[key] = _delayed(getattr(ident, key), d)
        return dataclasses.replace(ident, **changes)

    return edit


def identified_delay_error_rows(
    lc: int = 2, compensator: str = "preview-inverse", duration_full_s: float = 380.0, fraction: float = 0.2
) -> dict:
    """``compensator`` built from an identification that is wrong in the delay by +-``fraction`` of the identified
    loop delay (the records shifted), on the nominal rig; ``none`` on the same rig."""
    cfg = load_case(lc, duration_full_s=duration_full_s)
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    plain = run_test(cfg.replace(compensator="none"), wind=wind, reference=ref)
    none = _row(plain)
    # the identified loop delay, from the plain run's own identification
    loop_delay_steps = plain.identification["loop_delay_ms"] * 1e-3 / cfg.dt_exchange_s
    out = {}
    for sign, label in ((1.0, f"+{fraction:.0%}"), (-1.0, f"-{fraction:.0%}")):
        edit = _shift_identification(sign * fraction * loop_delay_steps)
        r = run_test(cfg.replace(compensator=compensator), wind=wind, reference=ref, edit_identification=edit)
        out[label] = {compensator: _row(r), "none": none}
    return out


def delay_error_rows(
    lc: int = 2, compensator: str = "preview-inverse", duration_full_s: float = 380.0, fractions=(0.2,), params=None
) -> dict:
    """``compensator`` (with ``params``) identified on the nominal rig, tested on one whose transport delay is
    off by +-``fractions`` of the loop delay; ``none`` on the same rigs."""
    cfg = load_case(lc, duration_full_s=duration_full_s)
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    out = {}
    errors = {k: v for f in fractions for k, v in rig_delay_errors(f).items()}
    for label, delay in errors.items():
        rig = cfg.replace(transport_delay_s=delay)
        c = rig.replace(compensator=compensator, compensator_params=dict(params or {}))
        comp = run_test(c, wind=wind, reference=ref, identify_on=cfg)
        none = run_test(rig.replace(compensator="none"), wind=wind, reference=ref)
        out[label] = {compensator: _row(comp), "none": _row(none)}
    return out


def as_built_rows(lc: int = 2, compensator: str = "preview-inverse", duration_full_s: float = 380.0) -> dict:
    """The as-built tower (3.28 Hz) in the test against the design tower's reference, with the oracle."""
    cfg = load_case(lc, duration_full_s=duration_full_s, tower="as-built", reference_tower="design")
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    out = {}
    for n, comp in enumerate((compensator, "none")):
        c = cfg.replace(compensator=comp)
        r = run_test(c, wind=wind, reference=ref)
        if n == 0:
            attach_diagnostics(r, c)
        out[comp] = _row(r)
    return out


#: the compensators timed by ``cost_rows``: name -> (compensator, parameters). "adaptive" is the default before
#: issue 9 as it was then, the baseline of the 1.5x target: least-squares RLS on the numpy path (the compiled
#: kernels of 2026-12-22 give the same numbers ~100 us an exchange faster: "adaptive-ls"); "adaptive-iv" the same
#: with instrumental variables (``estimator="iv"``; this row ran least squares until 2026-12-22, its parameters
#: had been left empty)
COST_ROWS = {
    "adaptive": ("adaptive", {"estimator": "ls", "compiled": False}),
    "adaptive-ls": ("adaptive", {"estimator": "ls"}),
    "adaptive-iv": ("adaptive", {"estimator": "iv"}),
    "preview-inverse": ("preview-inverse", {}),
}


def cost_rows(lc: int = 2, rows=tuple(COST_ROWS), duration_full_s: float = 120.0, repeats: int = 3) -> dict:
    """Compute time per exchange of the test loop (us) of each of ``rows`` (``COST_ROWS``), in one process: the
    runs interleaved ``repeats`` times (row 1, row 2, ..., row 1, ...), each run's lower quartile of its exchanges
    taken, and the least of a row's quartiles kept. A shared machine only ever adds time (another process on the
    core, the hypervisor): within one process the same run's median moved 319-450 us on this project's 2-core VM
    while its lower quartile moved ~10 %, and a two-repeat mean of medians once read preview/adaptive 1.54x on CI
    where undisturbed runs give 1.0-1.2x. Every exchange of these compensators does the same work (the preview
    looks ahead on every exchange), so the lower quartile is the undisturbed cost, not a lucky subset. Ratios only
    mean something within one call."""
    cfg = load_case(lc, duration_full_s=duration_full_s)
    wind = make_wind(cfg)
    ref = run_reference(cfg, wind)
    seen: dict[str, list[float]] = {k: [] for k in rows}
    for _ in range(repeats):
        for key in rows:
            comp, params = COST_ROWS[key]
            r = run_test(cfg.replace(compensator=comp, compensator_params=params), wind=wind, reference=ref)
            seen[key].append(float(np.percentile(r.test["StepWall_[s]"], 25.0) * 1e6))
    return {k: float(min(v)) for k, v in seen.items()}
