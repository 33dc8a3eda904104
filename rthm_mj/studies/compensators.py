"""The numerical verification study of the compensators (paper Section 3, Table 1, Figs. 3-5).

Open loop, full scale: the desired rotor thrust F_e of a load case passes through each compensator and a
loading-system model (default: a pure 22 ms delay, dt = 0.01 s, as Section 3); the applied force F_a is
compared with F_e by the correlation error Ec = F_a / F_e (eq. 18). Per algorithm the maximum of
|Ec - 1| and its RMS (percent) over the record after a warm-up.

Timing (compensation.base): c_k = comp.command(f_k, m_{k-1}); m_k = loading.step(c_k); F_a[k] is the
loading system's force at step k before load-cell noise.

Noise (both optional, full-scale newtons, defaults below): load-cell noise on the measurement the adaptive
compensators see, and noise on the desired force itself (in a real test the rotor sees the measured, noisy
tower motion). Ec is taken against the clean thrust: it measures what the compensator makes of the rotor's
thrust, including the noise it amplifies.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import butter, lfilter

from rthm_mj.aero.substructure import AeroSubstructure
from rthm_mj.aero.turbine import load_turbine
from rthm_mj.aero.wind import kaimal_field
from rthm_mj.compensation import LoadingSystem, make_compensator
from rthm_mj.errors import ConfigError
from rthm_mj.jsonio import dumps
from rthm_mj.paper_values import PAPER_STUDY_MAX_EC_PERCENT
from rthm_mj.studies.compensator_settings import ALGORITHMS as ALGORITHMS
from rthm_mj.studies.compensator_settings import DEFAULT_NOISE_DESIRED_N as DEFAULT_NOISE_DESIRED_N
from rthm_mj.studies.compensator_settings import DEFAULT_NOISE_MEASURED_N as DEFAULT_NOISE_MEASURED_N
from rthm_mj.studies.compensator_settings import LOAD_CASES, SOURCES, SYNTHETIC_THRUST_N, StudySettings
from rthm_mj.studies.compensator_settings import STUDY_RANGES as STUDY_RANGES


# -- the thrust source (one function) ---------------------------------------------------------------
def desired_thrust(lc: int, duration_s: float, dt_s: float, seed: int, source: str = "aero", wind_dt_s: float = 0.05):
    """The desired full-scale rotor thrust F_e of load case ``lc`` (N, one sample per dt_s), and a dict
    saying where it came from. ``source="aero"``: the aero substructure (rigid tower, hub velocity 0);
    ``"synthetic"``: the labelled stand-in of ``synthetic_thrust``."""
    if source == "synthetic":
        return synthetic_thrust(lc, duration_s, dt_s, seed), {
            "source": "synthetic",
            "note": "SYNTHETIC thrust: low-pass random signal with the load case's "
            "mean/std plus a 3P ripple; not the rotor's thrust",
        }
    if source != "aero":
        raise ConfigError(f"source must be one of {', '.join(SOURCES)}, got {source!r}")
    mean, ti, pitch = LOAD_CASES[lc]
    n = int(round(duration_s / dt_s))
    wind_dt = wind_dt_s
    wind_s = math.ceil(n * dt_s / wind_dt) * wind_dt
    wind = kaimal_field(mean, ti, wind_s, wind_dt, seed=seed)
    rotor = AeroSubstructure(load_turbine(), wind, dt_s, pitch_control=pitch)
    thrust = np.array([rotor.step(0.0).thrust_N for _ in range(n)])
    return thrust, {
        "source": "aero",
        "mean_wind_mps": mean,
        "ti_percent": ti,
        "pitch_control": pitch,
        "wind_seed": seed,
        "wind_dt_s": wind_dt,
        "hub_velocity": "0 (rigid tower, open loop)",
    }


def synthetic_thrust(lc: int, duration_s: float, dt_s: float, seed: int) -> np.ndarray:
    """SYNTHETIC stand-in for the rotor thrust (N): Gaussian noise through a 2nd-order Butterworth
    low-pass at 0.3 Hz scaled to the load case's mean/std (SYNTHETIC_THRUST_N), plus a 3P ripple
    (0.6 Hz, 12.1 rpm rated) of 5 % of the std. For fast tests."""
    mean, std = SYNTHETIC_THRUST_N[lc]
    n = int(round(duration_s / dt_s))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    b, a = butter(2, 2 * 0.3 * dt_s)
    x = lfilter(b, a, rng.standard_normal(n + 2000))[2000:]
    t = np.arange(n) * dt_s
    return mean + std * (x / x.std() + 0.05 * math.sqrt(2) * np.sin(2 * math.pi * 0.6 * t))


# -- pieces ----------------------------------------------------------------------------------------
def _streams(seed: int) -> dict[str, int]:
    """Independent integer seeds for the random sources of one study, from one seed."""
    kids = np.random.SeedSequence([seed, 4]).spawn(3)
    return {
        k: int(s.generate_state(1)[0]) for k, s in zip(("load_cell", "desired", "identification"), kids, strict=True)
    }


def make_loading(s: StudySettings, noise_seed: int) -> LoadingSystem:
    lag = ("first", s.lag_s) if s.lag_s > 0 else None
    return LoadingSystem(s.dt_s, s.loop_delay_s, lag=lag, noise_std=s.noise_measured_N, seed=noise_seed)


def identification_record(s: StudySettings, mean_N: float, std_N: float, seeds: dict[str, int]):
    """Offline test for the start (9)-(11): a band-limited (0-5 Hz) random command with the thrust's
    mean and std through the study's loading model (with its load-cell noise), ``identification_s`` long."""
    n = int(round(s.identification_s / s.dt_s))
    rng = np.random.default_rng(seeds["identification"])
    b, a = butter(2, min(0.99, 2 * 5.0 * s.dt_s))
    x = lfilter(b, a, rng.standard_normal(n + 500))[500:]
    c = mean_N + std_N * x / x.std()
    ls = make_loading(s, seeds["identification"] + 1)
    m = np.array([ls.step(v) for v in c])
    return c, m


def run_one(name: str, s: StudySettings, fed: np.ndarray, clean: np.ndarray, ident, seeds, **params) -> dict:
    """One algorithm through the loading model. Stops early (flagged) if the applied force leaves
    10x the largest desired force (a diverged compensator)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the poly noise-gain warning: reported in the JSON
        comp = make_compensator(name, dt=s.dt_s, tau=s.loop_delay_s, identification=ident, **params)
    ls = make_loading(s, seeds["load_cell"])
    n = fed.size
    cmd = np.full(n, np.nan)
    applied = np.full(n, np.nan)
    bound = 10.0 * float(np.max(np.abs(clean)))
    m = fed[0]
    diverged_at = None
    t0 = time.perf_counter()
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n):
            c = comp.command(fed[k], m)
            m = ls.step(c)
            cmd[k] = c
            applied[k] = ls.true_force
            if not (abs(applied[k]) < bound):
                diverged_at = k
                break
    steps = (diverged_at + 1) if diverged_at is not None else n
    per_call_us = (time.perf_counter() - t0) / steps * 1e6  # includes the loading model's step
    return {
        "command": cmd,
        "applied": applied,
        "diverged_at": diverged_at,
        "estimates": comp.estimates,
        "us_per_step": per_call_us,
    }


def ec_metrics(applied: np.ndarray, expected: np.ndarray, skip: int) -> dict[str, float]:
    """max |Ec - 1| and RMS(Ec - 1) in percent, Ec = F_a / F_e (eq. 18), from sample ``skip`` on."""
    ec = applied[skip:] / expected[skip:] - 1.0
    return {
        "max_abs_ec_error_percent": float(100.0 * np.max(np.abs(ec))),
        "rms_ec_error_percent": float(100.0 * np.sqrt(np.mean(ec * ec))),
        # robust companion of the maximum: a few isolated steps of the thrust can set the max alone
        "p99_9_abs_ec_error_percent": float(100.0 * np.quantile(np.abs(ec), 0.999)),
    }


@dataclass
class StudyResult:
    settings: StudySettings
    time_s: np.ndarray
    desired_clean_N: np.ndarray
    desired_fed_N: np.ndarray
    runs: dict[str, dict]
    metrics: dict[str, dict]
    meta: dict = field(default_factory=dict)


def run_study(s: StudySettings, on_algorithm=None) -> StudyResult:
    """Run every algorithm of ``s``; ``on_algorithm(name, time_s, desired_N, run)`` is called as each one
    finishes (e.g. to stream it), with ``run`` the dict of its series (``command``, ``applied``, ...)."""
    seed = s.effective_seed
    seeds = _streams(seed)
    clean, source_info = desired_thrust(s.lc, s.duration_s, s.dt_s, seed, s.source, s.wind_dt_s)
    if not np.all(np.isfinite(clean)) or np.min(np.abs(clean)) <= 0.0:
        raise ConfigError("the desired thrust is not finite or crosses zero: Ec = F_a / F_e is undefined")
    noise = np.random.default_rng(seeds["desired"]).standard_normal(clean.size) * s.noise_desired_N
    fed = clean + noise
    ident = identification_record(s, float(clean.mean()), float(clean.std()), seeds)
    skip = int(round(s.warmup_s / s.dt_s))
    runs, metrics = {}, {}
    for name in s.algorithms:
        params = {}
        if name == "adaptive" and s.adaptive_predictor_order is not None:
            params["predictor_order"] = s.adaptive_predictor_order
        r = run_one(name, s, fed, clean, ident, seeds, **params)
        runs[name] = r
        if on_algorithm is not None:
            on_algorithm(name, np.arange(clean.size) * s.dt_s, clean, r)
        est = r["estimates"]
        entry = {"diverged": r["diverged_at"] is not None}
        if entry["diverged"]:
            entry.update(
                {
                    "max_abs_ec_error_percent": None,
                    "rms_ec_error_percent": None,
                    "p99_9_abs_ec_error_percent": None,
                    "diverged_at_s": r["diverged_at"] * s.dt_s,
                }
            )
        else:
            entry.update(ec_metrics(r["applied"], clean, skip))
        entry["us_per_step"] = r["us_per_step"]
        for key in (
            "noise_gain",
            "delay_s",
            "lead_steps",
            "n_unstable",
            "n_fallback",
            "n_trace_clips",
            "n_covariance_resets",
            "start_regularised",
            "a0",
            "a1",
            "a2",
        ):
            if key in est and math.isfinite(est[key]):
                entry[key] = est[key]
        metrics[name] = entry
    meta = {
        "thrust": source_info,
        "seeds": {"wind": seed, **seeds},
        "thrust_mean_N": float(clean.mean()),
        "thrust_std_N": float(clean.std()),
        "thrust_min_N": float(clean.min()),
        "thrust_max_N": float(clean.max()),
    }
    return StudyResult(s, np.arange(clean.size) * s.dt_s, clean, fed, runs, metrics, meta)


def summary(result: StudyResult) -> dict:
    """The JSON report: per algorithm the Ec metrics, plus the settings used and the paper's values."""
    s = result.settings
    settings = asdict(s)
    settings["algorithms"] = list(s.algorithms)
    settings["seed"] = s.effective_seed
    settings["ec_reference"] = "clean desired thrust (before the desired-force noise)"
    settings["loading_model"] = f"pure delay {s.loop_delay_s * 1e3:g} ms (linear interpolation)" + (
        f" + first-order lag {s.lag_s * 1e3:g} ms" if s.lag_s > 0 else ""
    )
    return {
        "study": "compensators",
        "lc": s.lc,
        "settings": settings,
        "algorithms": result.metrics,
        "paper_max_abs_ec_error_percent": PAPER_STUDY_MAX_EC_PERCENT[s.lc],
        **result.meta,
    }


def channels(result: StudyResult) -> dict[str, np.ndarray]:
    """Time histories with OpenFAST-style names and units (kN, full scale)."""
    ch = {
        "Time_[s]": result.time_s,
        "DesiredThrust_[kN]": result.desired_clean_N / 1e3,
        "DesiredFed_[kN]": result.desired_fed_N / 1e3,
    }
    for name, r in result.runs.items():
        ch[f"Command_{name}_[kN]"] = r["command"] / 1e3
        ch[f"Applied_{name}_[kN]"] = r["applied"] / 1e3
        ch[f"Ec_{name}_[-]"] = r["applied"] / result.desired_clean_N
    return ch


def write_outputs(result: StudyResult, out_dir) -> list:
    """Write the time histories (.npz, named channels) and the JSON summary (the figures of Figs. 3-5 are
    ``rthm_mj.viz.study_figures``: the CLI draws them)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    lc = result.settings.lc
    paths = []
    npz = out / f"compensators_lc{lc}.npz"
    np.savez_compressed(npz, **channels(result))
    paths.append(npz)
    js = out / f"compensators_lc{lc}.json"
    js.write_text(dumps(summary(result)))
    paths.append(js)
    return paths
