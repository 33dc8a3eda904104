"""A virtual RTHM test of one configuration: identification, the test, the reference simulation, the metrics.

The pieces are built here from a validated ``TestConfig`` and handed to the loop (``rthm_mj.hybrid.run_loop``):
the wind field and the rotor (full scale), the tuned MuJoCo tower with its loading hardware (model scale), the
compensator. The reference runs the same loop, wind and rotor with the ideal loading system on the reference tower
(no actuator hardware, no delay, no noise) — our counterpart of the paper's OpenFAST run.
"""

from __future__ import annotations

import math
import time
from functools import lru_cache

import numpy as np

from rthm_mj.aero import wind as w
from rthm_mj.aero.operating_point import operating_point
from rthm_mj.aero.rotor_geometry import ElementPoints
from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.turbine import load_turbine
from rthm_mj.aero.wind.kaimal import MAX_VALUES
from rthm_mj.compensation import make_compensator as build_compensator
from rthm_mj.compensation.registry import NEEDS_BROADBAND
from rthm_mj.config import TestConfig
from rthm_mj.energy import energy_metrics
from rthm_mj.errors import ConfigError, Interrupted, RthmError, RunFailedError
from rthm_mj.fatigue import fatigue_metrics
from rthm_mj.hybrid import SafetyLimits, run_loop
from rthm_mj.identify import Identification, identify_loading_system
from rthm_mj.linear_reference import LinearReferenceTower
from rthm_mj.metrics import sync_metrics
from rthm_mj.objects import SYNC_QUANTITIES
from rthm_mj.physical import PhysicalSubstructure
from rthm_mj.result import HybridTestResult, RunRecord
from rthm_mj.scaling import FROUDE_90
from rthm_mj.setup_phase import check_compensator, compensator_params, setup_failed
from rthm_mj.tower.build import build_tower
from rthm_mj.tower.modal import modal_analysis
from rthm_mj.tower.params import LoadingParams, TowerParams

SCALE = FROUDE_90


def dt_full(cfg: TestConfig) -> float:
    """Full-scale rotor step of one exchange."""
    return cfg.dt_exchange_s * SCALE.factor("time")


def n_exchanges(cfg: TestConfig) -> int:
    return int(round(cfg.duration_full_s / dt_full(cfg)))


# -- the pieces ------------------------------------------------------------------------------------------------
#: Time step of the Kaimal wind field (full-scale s; TurbSim-like), on a 13 x 13 grid.
WIND_DT_S = 0.05
WIND_GRID_POINTS = 13 * 13


def max_kaimal_duration_s() -> float:
    """The longest test the built-in Kaimal generator can make wind for (its field-size limit), full-scale s."""
    return math.floor(MAX_VALUES / WIND_GRID_POINTS) * WIND_DT_S


def check_kaimal_duration(cfg: TestConfig) -> None:
    """ConfigError when a Kaimal-wind test is longer than the generator can make (before anything is computed)."""
    longest = max_kaimal_duration_s()
    if cfg.bts_file is None and cfg.duration_full_s > longest:
        raise ConfigError(
            f"duration_full_s = {cfg.duration_full_s:g} s is longer than the built-in Kaimal wind generator makes "
            f"({longest:g} s at {WIND_DT_S:g} s on 13 x 13 points); run several seeds, or give a TurbSim bts_file"
        )


def check_duration_for_metrics(cfg: TestConfig) -> None:
    """ConfigError when the test is too short to leave MIN_METRIC_SAMPLES after the start-up transient."""
    n = n_exchanges(cfg)
    skip = min(cfg.metrics_skip_full_s, 0.25 * cfg.duration_full_s)
    left = n - int(round(skip / dt_full(cfg)))
    if left < MIN_METRIC_SAMPLES:
        # shortest duration: 3/4 of it after the skip at most (skip <= duration / 4)
        need = MIN_METRIC_SAMPLES * dt_full(cfg) / 0.75
        raise ConfigError(
            f"duration_full_s = {cfg.duration_full_s:g} s gives {n} exchanges, {max(left, 0)} after the start-up "
            f"transient; the metrics need {MIN_METRIC_SAMPLES}: use duration_full_s >= {math.ceil(need)} s"
        )


def make_wind(cfg: TestConfig):
    """The full-scale wind: the .bts file if given, else an IEC Kaimal field (seeded)."""
    if cfg.bts_file is not None:
        field = w.read_bts(cfg.bts_file)
        check_bts_field(cfg, field)
        return field
    check_kaimal_duration(cfg)
    # a whole number of wind steps covering the test (the periodic field needs nt * dt = its length)
    nt = math.ceil(cfg.duration_full_s / WIND_DT_S - 1e-9)
    return w.kaimal_field(
        mean_mps=cfg.wind_mps,
        ti_percent=cfg.ti_percent,
        duration_s=nt * WIND_DT_S,
        dt_s=WIND_DT_S,
        seed=cfg.seed,
        shear_exponent=cfg.shear_exponent,
    )


#: Tolerance (m, full scale) between a .bts header's hub height and the turbine's (NREL 5 MW: 90 m, Jonkman 2009
#: Table 1-1). A file made for another hub height puts its grid and its recorded hub wind elsewhere than the rotor.
HUB_HEIGHT_TOL_M = 0.5


def most_upwind_x_m(turbine) -> float:
    """The smallest x (m, full scale; x downwind of the tower axis) any point of the rotor reaches over a turn:
    the blade tip at the bottom of its turn, with overhang, precone and tilt (aero.rotor_geometry)."""
    psi = np.linspace(0.0, 2.0 * math.pi, 721)
    pts = ElementPoints(turbine, np.array([[0.0], [turbine.tip_radius_m]]))
    x, _, _ = pts.at(np.sin(psi)[None, :], np.cos(psi)[None, :])
    return float(x.min())


def check_bts_field(cfg: TestConfig, field, hub_height_m: float | None = None) -> None:
    """Refuse a .bts field the test cannot use to its end: too short once the time shift of a non-periodic file
    (FileID 7: data time = t + (W/2) / U, ``WindField.time_offset_s``) and the last step are counted, or made
    for another hub height than the turbine's."""
    turbine = load_turbine()
    if field.periodic:  # wraps around: it must hold the whole test once (no repeated wind)
        if field.duration_s < cfg.duration_full_s - 1e-9:
            raise ConfigError(
                f"bts_file {cfg.bts_file} holds {field.duration_s:.1f} s of wind, the test needs "
                f"duration_full_s = {cfg.duration_full_s:.1f} s"
            )
    else:
        # the rotor samples t = 0 .. (n - 1) dt; InflowWind reads data time t + time_offset_s - x / U up to one
        # step past the last sample, nt * dt (WindField._time_steps); x < 0 upwind of the tower axis, where the
        # blade tips reach (overhang, precone, tilt)
        last = (n_exchanges(cfg) - 1) * dt_full(cfg)
        lead = max(0.0, -most_upwind_x_m(turbine)) / field.mean_mps
        usable = field.nt * field.dt_s - field.time_offset_s - lead
        if last > usable + 1e-9:
            raise ConfigError(
                f"bts_file {cfg.bts_file} (not periodic) holds {usable:.1f} s of usable wind after its time shift "
                f"of {field.time_offset_s:.2f} s (half the grid width / mean wind, as InflowWind) and the "
                f"{lead:.2f} s by which the rotor's most upwind point leads the tower axis; the test needs "
                f"duration_full_s = {cfg.duration_full_s:.1f} s"
            )
    hub = turbine.hub_height_m if hub_height_m is None else hub_height_m
    if abs(field.hub_height_m - hub) > HUB_HEIGHT_TOL_M:
        raise ConfigError(
            f"bts_file {cfg.bts_file} was made for a hub height of {field.hub_height_m:g} m; the turbine's hub is "
            f"at {hub:g} m (the rotor would sample the grid around {hub:g} m while the file's hub wind is at "
            f"{field.hub_height_m:g} m); regenerate the file for {hub:g} m"
        )


@lru_cache(maxsize=1)
def _turbine():
    """The NREL 5 MW turbine (read once per process: every rotor of a run, a table or a sweep uses it)."""
    return load_turbine()


@lru_cache(maxsize=32)
def _initial_state(mean_mps: float):
    """The steady operating point the rotor starts from at this mean wind (solved once per process and wind)."""
    return operating_point(_turbine(), mean_mps)


def make_rotor(cfg: TestConfig, wind):
    turbine = _turbine()
    initial = _initial_state(float(wind.mean_mps))
    return AeroSubstructure(turbine, wind, dt_full(cfg), pitch_control=cfg.pitch_control, initial=initial)


def make_tower(cfg: TestConfig, variant: str, with_loading: bool):
    preset = TowerParams.design if variant == "design" else TowerParams.as_built
    tower = preset(segments=cfg.segments, dt_physics_s=cfg.physics_step_s)
    if with_loading and cfg.tower_f1_hz is not None:  # the test's physical tower, as built to another frequency
        tower = tower.replace(target_f1_hz=cfg.tower_f1_hz)
    loading = None
    if with_loading:
        keys = ("transport_delay_s", "force_lag_s", "link_stiffness_N_per_m", "rod_mass_kg")
        loading = LoadingParams(**{k: getattr(cfg, k) for k in keys if getattr(cfg, k) is not None})
    return build_tower(tower, loading)


def make_physical(cfg: TestConfig, tower_model, noisy: bool):
    return PhysicalSubstructure(
        tower_model,
        cfg.dt_exchange_s,
        force_noise_N=cfg.force_noise_N if noisy else 0.0,
        disp_noise_m=cfg.disp_noise_m if noisy else 0.0,
        seed=cfg.seed,
        rate_sensors=cfg.rate_sensors if noisy else "ideal",
    )


def make_compensator(cfg: TestConfig, ident: Identification | None):
    params = compensator_params(cfg)
    # the factory turns an unknown parameter name into a ValueError naming the compensator
    try:
        return build_compensator(
            cfg.compensator,
            dt=cfg.dt_exchange_s,
            tau=ident.compensator_tau_s if ident else 0.0,
            identification=(ident.command, ident.measured) if ident else None,
            broadband=ident.broadband if ident else None,
            **params,
        )
    except (TypeError, ValueError) as exc:  # an unknown or out-of-range parameter: bad input
        raise ConfigError(f"[compensator] {cfg.compensator}: {exc}") from None


# -- the run ---------------------------------------------------------------------------------------------------
#: Fewest samples after the start-up transient that the metrics are computed on (Welch PSD segments and the
#: cross-correlation delay need a few hundred; 16 would give numbers but meaningless ones).
MIN_METRIC_SAMPLES = 64


def compute_metrics(test: RunRecord, reference: RunRecord, cfg: TestConfig) -> dict:
    """J1, J2, J3 and delay of the rotor thrust and the tower-top displacement, test vs reference (full scale),
    after the start-up transient ``metrics_skip_full_s``, over the samples both runs recorded."""
    n = min(test.n, reference.n)
    skip = min(cfg.metrics_skip_full_s, 0.25 * cfg.duration_full_s)
    k0 = int(round(skip / dt_full(cfg)))
    pairs = tuple((q.key, q.channel) for q in SYNC_QUANTITIES)
    # only the finite prefix (a test stopped by a non-finite reading records that reading last)
    for _, ch in pairs:
        for rec in (test, reference):
            bad = np.flatnonzero(~np.isfinite(rec[ch][:n]))
            if bad.size:
                n = int(bad[0])
    out: dict = {"samples": max(n - k0, 0), "skip_full_s": skip}
    if n - k0 < MIN_METRIC_SAMPLES:
        out["error"] = (
            f"too few samples for metrics: {max(n - k0, 0)} after the {skip:g} s start-up transient "
            f"(at least {MIN_METRIC_SAMPLES} needed)"
        )
        return out
    dt = dt_full(cfg)
    for key, ch in pairs:
        try:
            m = sync_metrics(test[ch][k0:n], reference[ch][k0:n], dt, max_lag_s=2.0)
        except (ValueError, ArithmeticError) as exc:  # e.g. a flat reference: say so, keep the rest
            out[key] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        d = m.as_dict()
        delay_full = d.pop("delay_s")
        d["sync_delay_ms"] = delay_full / SCALE.factor("time") * 1e3  # model-scale ms, as the lab reads it
        out[key] = d
    for key, fn in (
        ("energy", lambda: energy_metrics(test, reference, SCALE.factor("moment"))),  # force x length, lambda^4
        ("fatigue", lambda: fatigue_metrics(test, reference, m=cfg.wohler_exponent, k0=k0, dt_full_s=dt)),
    ):
        try:
            out[key] = fn()
        except (ValueError, ArithmeticError, IndexError) as exc:  # keep the other metrics, say why
            out[key] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


def run_reference(cfg: TestConfig, wind=None, *, sink=None) -> RunRecord:
    """The reference simulation alone (ideal loading system on the reference tower)."""
    check_duration_for_metrics(cfg)
    wind = make_wind(cfg) if wind is None else wind
    rotor = make_rotor(cfg, wind)
    f0 = rotor.initial_thrust_N / SCALE.factor("force")
    tower = make_tower(cfg, cfg.reference_tower, with_loading=False)
    phys = make_physical(cfg, tower, noisy=False)
    phys.reset(preload_N=f0)
    if cfg.reference_solver == "linear":
        phys = LinearReferenceTower(phys)
    meta = {
        "run": "reference",
        "load_case": cfg.name,
        "tower": cfg.reference_tower,
        "tower_f1_model_hz": tower_f1_hz(tower),
    }
    return run_loop(
        phys,
        rotor,
        n_exchanges(cfg),
        scale=SCALE,
        compensator=None,
        run_name="reference",
        sink=sink,
        meta=meta,
        initial_force_N=f0,
        limits=_limits(cfg),
    )


def tower_f1_hz(tower_model) -> float:
    """First fore-aft frequency (Hz, model scale) of the model as built (with the loading hardware if attached)."""
    if not tower_model.attached:
        return float(tower_model.tuning.f1_tuned_hz)
    return float(modal_analysis(tower_model.model).f_fa_hz[0])


def _limits(cfg: TestConfig) -> SafetyLimits:
    return SafetyLimits(
        force_limit_N=cfg.force_limit_N,
        stroke_limit_m=cfg.stroke_limit_m,
        tracking_limit_N=cfg.tracking_limit_N,
        error_rms_limit_N=cfg.error_rms_limit_N,
        error_window_s=cfg.error_window_s,
        oscillation_limit_N=cfg.oscillation_limit_N,
        oscillation_count=cfg.oscillation_count,
        energy_limit_J=cfg.energy_limit_J,
    )


def identify(cfg: TestConfig, phys, f0: float, broadband: bool = False) -> Identification:
    """The identification records on the test rig (the PRBS record only where a compensator or the diagnostics
    fit a loading-system model)."""
    wide = broadband or cfg.compensator in NEEDS_BROADBAND
    return identify_loading_system(
        phys,
        offset_N=f0,
        excitation_s=cfg.identification_s,
        seed=cfg.seed,
        prbs_order=cfg.prbs_order if wide else None,
        prbs_amplitude_N=cfg.prbs_amplitude_N,
    )


def identify_test_rig(cfg: TestConfig, wind, broadband: bool = False) -> Identification:
    """The identification ``run_test`` makes on the test rig of ``cfg`` in ``wind`` (the same records)."""
    f0 = make_rotor(cfg, wind).initial_thrust_N / SCALE.factor("force")
    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)
    return identify(cfg, phys, f0, broadband)


def run_test(
    cfg: TestConfig,
    *,
    sink=None,
    reference: RunRecord | None = None,
    wind=None,
    broadband: bool = False,
    identify_on: TestConfig | None = None,
    edit_identification=None,
    identification: Identification | None = None,
) -> HybridTestResult:
    """Identification (always: it gives the loop delay), the test, and the reference (unless given).
    ``broadband``: take the PRBS identification record even if the compensator does not need it (diagnostics).
    ``identification``: the identification already made on this configuration's rig (``identify_test_rig``:
    it does not depend on the compensator, so a table shares one among them); the rig then goes straight to the
    test, which is the same as after identifying (``PhysicalSubstructure.reset`` restarts the rig and its
    noise).
    ``identify_on``: identify on the rig of this configuration instead (a robustness study: the loading system
    then differs from the one the compensator was built for, e.g. in its delay). ``edit_identification``: a
    function Identification -> Identification applied before the compensator is built (a robustness study: an
    identification that is wrong in a known way).

    Every input is checked before computing (ConfigError). Once computing, a failure or safety stop ends in a
    result whose status says why, with the records so far; SIGINT raises ``Interrupted`` holding the partial
    result."""
    t0 = time.perf_counter()
    check_duration_for_metrics(cfg)
    check_compensator(cfg)  # its parameters, before the rig runs (bad input)
    wind = make_wind(cfg) if wind is None else wind
    try:
        rotor = make_rotor(cfg, wind)
        f0 = rotor.initial_thrust_N / SCALE.factor("force")
        tower = make_tower(cfg, cfg.tower, with_loading=True)
        phys = make_physical(cfg, tower, noisy=True)
        if identification is not None:
            ident = identification
        elif identify_on is None:
            ident = identify(cfg, phys, f0, broadband)
        else:
            rig = make_physical(identify_on, make_tower(identify_on, identify_on.tower, with_loading=True), noisy=True)
            ident = identify(cfg, rig, f0, broadband)
        if edit_identification is not None:
            ident = edit_identification(ident)
    except RthmError:
        raise
    except Exception as exc:  # nothing is recorded yet: a runtime failure with its reason
        raise RunFailedError(f"setting up the test failed: {type(exc).__name__}: {exc}") from exc
    try:  # computing has started (the identification ran): any failure here is a runtime failure, never bad input
        comp = make_compensator(cfg, ident)
        phys.reset(preload_N=f0)
        comp.reset()
    except Exception as exc:
        return setup_failed(cfg, ident, exc, time.perf_counter() - t0)
    meta = {
        "run": "test",
        "load_case": cfg.name,
        "tower": cfg.tower,
        "compensator": cfg.compensator,
        "tower_f1_model_hz": tower_f1_hz(tower),
    }
    test = run_loop(
        phys,
        rotor,
        n_exchanges(cfg),
        scale=SCALE,
        compensator=comp,
        run_name="test",
        sink=sink,
        meta=meta,
        initial_force_N=f0,
        limits=_limits(cfg),
    )
    interrupted = test.status.startswith("interrupted")
    if reference is None and not interrupted:
        reference = run_reference(cfg, wind, sink=sink)
        interrupted = reference.status.startswith("interrupted")
    if reference is None:
        reference = RunRecord({k: v[:0] for k, v in test.channels.items() if not k.startswith("Comp.")}, {}, "not run")
    metrics = compute_metrics(test, reference, cfg)
    if callable(getattr(comp, "describe", None)):  # what an identified compensator fitted and chose (its fallbacks)
        metrics["compensator_model"] = comp.describe()
    result = HybridTestResult(
        config=cfg.as_dict(),
        test=test,
        reference=reference,
        metrics=metrics,
        identification=ident.summary(),
        wall_s=time.perf_counter() - t0,
        parts={"identification": ident, "compensator": comp, "wind": wind},
    )
    if interrupted:
        raise Interrupted(f"interrupted: {result.status}", partial=result)
    return result
