"""Robustness of a test design: Monte Carlo over the loading system and the set-up, on the sweep engine.

Each sample draws the rig as it might really be: transport delay, force-loop lag, link stiffness, rod mass, the
test tower's first frequency, and the sensors' noise levels, from distributions around the nominal values of the
base configuration (default: +-20 % uniform each). For every sample every compensator runs as in a lab: the
loading system is identified on the *perturbed* rig (``run_test`` always identifies first), then the test runs
against the reference (the same wind, the ideal loading system on the reference tower: the rig's uncertainty does
not touch it, so each worker process computes it once). Each run also records the linear stability of its loop
(``rthm_mj.stability``: the spectral radius of the sampled closed loop at the sample's delay).

Runs go through ``rthm_mj.sweep.run_sweep`` (local worker processes or a Dask cluster, resumable: finished runs
are skipped, failures recorded). Per compensator the report gives the median, 95th percentile and worst of
J1/J3 (thrust, tower-top displacement), of |DEL error| (thrust, tower-base moment), and the fractions of runs
stopped by the safety monitor and of linearly unstable loops.

The TOML file (all optional)::

    samples = 20
    seed = 1
    compensators = ["none", "poly2", "preview-inverse"]
    [distributions]
    transport_delay_s = { kind = "uniform", rel = 0.2 }        # +-20 % around the nominal
    tower_f1_hz = { kind = "uniform", low = 3.0, high = 3.3 }  # absolute bounds
    force_noise_N = { kind = "normal", rel = 0.1 }             # standard deviation 10 % of the nominal
    rod_mass_kg = { kind = "fixed" }                           # not varied
    [test]
    lc = 2
    duration_full_s = 380.0
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rthm_mj.config import COMPENSATORS, TestConfig
from rthm_mj.config_load import config_from_mapping
from rthm_mj.errors import ConfigError
from rthm_mj.stability import analyse, with_compensator
from rthm_mj.sweep import load_rows, run_sweep
from rthm_mj.tower.params import AS_BUILT_F1_HZ, DESIGN_F1_HZ, LoadingParams
from rthm_mj.validate import read_toml
from rthm_mj.virtual_test import make_wind, run_reference, run_test

#: The perturbed quantities (TestConfig fields, model scale) and their nominal value when the config leaves it None
PARAMETERS = (
    "transport_delay_s",
    "force_lag_s",
    "link_stiffness_N_per_m",
    "rod_mass_kg",
    "tower_f1_hz",
    "force_noise_N",
    "disp_noise_m",
)
KINDS = ("uniform", "normal", "fixed")


def nominal(cfg: TestConfig, name: str) -> float:
    """The nominal value of a perturbed quantity in ``cfg`` (the tower model's default where the config has None)."""
    v = getattr(cfg, name)
    if v is not None:
        return float(v)
    if name == "tower_f1_hz":
        return DESIGN_F1_HZ if cfg.tower == "design" else AS_BUILT_F1_HZ
    return float(getattr(LoadingParams(), name))


@dataclass(frozen=True)
class Distribution:
    """``uniform``: nominal x (1 +- rel), or [low, high]; ``normal``: nominal x (1 + rel N(0, 1)), or mean / std
    given as low / high; ``fixed``: the nominal."""

    kind: str = "uniform"
    rel: float | None = 0.2
    low: float | None = None
    high: float | None = None

    @classmethod
    def from_mapping(cls, name: str, data) -> Distribution:
        if not isinstance(data, dict):
            raise ConfigError(f'distributions.{name} must be a table like {{ kind = "uniform", rel = 0.2 }}')
        unknown = sorted(set(data) - {"kind", "rel", "low", "high"})
        if unknown:
            raise ConfigError(f"distributions.{name}: unknown key(s) {', '.join(unknown)}; known: kind, rel, low, high")
        kind = data.get("kind", "uniform")
        if kind not in KINDS:
            raise ConfigError(f"distributions.{name}.kind must be one of {', '.join(KINDS)}, got {kind!r}")
        low, high, rel = data.get("low"), data.get("high"), data.get("rel")
        if kind != "fixed":
            if (low is None) != (high is None):
                raise ConfigError(f"distributions.{name}: give both low and high, or rel")
            if low is None and rel is None:
                rel = 0.2
            for key, v in (("rel", rel), ("low", low), ("high", high)):
                if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                    raise ConfigError(f"distributions.{name}.{key} must be a number, got {v!r}")
            if rel is not None and low is None and not 0.0 <= rel < 1.0:
                raise ConfigError(f"distributions.{name}.rel must be in [0, 1), got {rel}")
            if low is not None and not (0.0 <= low <= high):
                raise ConfigError(f"distributions.{name}: need 0 <= low <= high, got {low}, {high}")
        return cls(kind, rel if low is None else None, low, high)

    def draw(self, rng: np.random.Generator, nom: float) -> float:
        if self.kind == "fixed":
            return nom
        if self.kind == "uniform":
            lo, hi = (self.low, self.high) if self.low is not None else (nom * (1 - self.rel), nom * (1 + self.rel))
            return float(rng.uniform(lo, hi))
        mean, std = (self.low, self.high) if self.low is not None else (nom, nom * self.rel)
        return float(max(rng.normal(mean, std), 0.0))


@dataclass(frozen=True)
class _SampleRun:
    """One (sample, compensator) run, in the shape ``rthm_mj.sweep.run_sweep`` asks of its spec's runs."""

    sample: int
    compensator: str
    values: tuple[tuple[str, float], ...]

    @property
    def run_id(self) -> str:
        return f"sample{self.sample:03d}_{self.compensator}"

    def params(self) -> dict:
        return {"sample": self.sample, "compensator": self.compensator, **dict(self.values)}

    def config(self, base: TestConfig) -> TestConfig:
        return with_compensator(base, self.compensator).replace(name=self.run_id, **dict(self.values))


@dataclass(frozen=True)
class RobustnessSpec:
    """N samples of the rig x the compensators, from one seed; ``base`` is the nominal test."""

    base: TestConfig
    compensators: tuple[str, ...] = ("none", "poly2", "preview-inverse")  # the baselines and the default
    samples: int = 20
    seed: int = 1
    distributions: dict = field(default_factory=dict)

    def __post_init__(self):
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or not 1 <= self.samples <= 100000:
            raise ConfigError(f"samples must be an integer in [1, 100000], got {self.samples!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0, got {self.seed!r}")
        comps = tuple(dict.fromkeys(self.compensators))
        if not comps:
            raise ConfigError("compensators must list at least one compensator")
        for c in comps:
            if c not in COMPENSATORS:
                raise ConfigError(f"compensators: {c!r} is not one of {', '.join(COMPENSATORS)}")
        object.__setattr__(self, "compensators", comps)
        dist = {
            k: (v if isinstance(v, Distribution) else Distribution.from_mapping(k, v))
            for k, v in dict(self.distributions).items()
        }
        unknown = sorted(set(dist) - set(PARAMETERS))
        if unknown:
            raise ConfigError(
                f"distributions: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(PARAMETERS)}"
            )
        object.__setattr__(self, "distributions", {p: dist.get(p, Distribution()) for p in PARAMETERS})
        for r in self.runs()[: len(comps)]:  # the first sample must make a valid configuration
            r.config(self.base)

    def sample_values(self) -> list[dict[str, float]]:
        """The drawn rig of every sample (one generator from ``seed``; parameters in PARAMETERS order)."""
        rng = np.random.default_rng([self.seed, 13])
        h = self.base_dt_physics_s
        out = []
        for _ in range(self.samples):
            vals = {p: self.distributions[p].draw(rng, nominal(self.base, p)) for p in PARAMETERS}
            # MuJoCo's actuator delay is a whole number of physics steps
            vals["transport_delay_s"] = round(vals["transport_delay_s"] / h) * h
            out.append(vals)
        return out

    @property
    def base_dt_physics_s(self) -> float:
        return self.base.physics_step_s

    def runs(self) -> list[_SampleRun]:
        return [
            _SampleRun(i, c, tuple(v.items())) for i, v in enumerate(self.sample_values()) for c in self.compensators
        ]


def spec_from_toml(path: str | Path, **overrides) -> RobustnessSpec:
    """Read a robustness definition (see the module docstring); ``overrides`` (not None) replace its keys."""
    data = read_toml(path, "robustness")
    known = {"samples", "seed", "compensators", "distributions", "test"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    base = config_from_mapping(data.get("test", {}), source=f"{path} [test]")
    kw = {k: data[k] for k in ("samples", "seed", "compensators", "distributions") if k in data}
    if "compensators" in kw:
        kw["compensators"] = tuple(kw["compensators"])
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return RobustnessSpec(base=base, **kw)


# ---------------------------------------------------------------------------------------------- one run
_REFERENCES: dict[str, tuple] = {}


def _reference_key(cfg: TestConfig) -> str:
    d = cfg.as_dict()
    # the reference depends on the wind, the rotor and the reference tower, not on the rig's parameters
    for k in (*PARAMETERS, "name", "compensator", "compensator_params", "tower", "energy_limit_J"):
        d.pop(k, None)
    return json.dumps(d, sort_keys=True, default=str)


def run_sample(cfg: TestConfig):
    """One robustness run (a top-level function: the sweep pickles it into its workers): the test on the
    perturbed rig against the shared reference, plus the loop's linear stability at the sample's delay."""
    key = _reference_key(cfg)
    if key not in _REFERENCES:
        wind = make_wind(cfg)
        _REFERENCES.clear()  # one reference per worker at a time (a robustness study shares one)
        _REFERENCES[key] = (wind, run_reference(cfg, wind))
    wind, reference = _REFERENCES[key]
    result = run_test(cfg, reference=reference, wind=wind)
    lin = analyse(cfg, [cfg.compensator], with_critical=False).compensators[cfg.compensator]
    result.metrics["linear_stability"] = {
        "spectral_radius": lin.spectral_radius,
        "unstable": None if lin.spectral_radius is None else bool(lin.spectral_radius >= 1.0),
        "tower_mode_zeta": lin.tower_mode_zeta,
    }
    return result


# ----------------------------------------------------------------------------------------------- report
#: (report key, where in a run's metrics.json, absolute value?)
STATS = (
    ("thrust_J1", ("rot_thrust", "J1_percent"), False),
    ("thrust_J3", ("rot_thrust", "J3_percent"), False),
    ("disp_J1", ("tower_top_displacement", "J1_percent"), False),
    ("disp_J3", ("tower_top_displacement", "J3_percent"), False),
    ("thrust_DEL_error", ("fatigue", "rot_thrust", "DEL_error_percent"), True),
    ("base_moment_DEL_error", ("fatigue", "tower_base_moment", "DEL_error_percent"), True),
)


def _dig(d, path):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _stats(values: list[float]) -> dict:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"median": None, "p95": None, "worst": None, "n": 0}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "worst": float(np.max(v)),
        "n": int(v.size),
    }


def summarise(spec: RobustnessSpec, out_dir: str | Path) -> dict:
    """Per compensator: statistics of the metrics over its samples, fractions stopped / unstable, and a
    ranking (fewest stopped or unstable runs first, then the lowest median thrust J3)."""
    out = Path(out_dir)
    rows = load_rows(out, spec)
    per: dict[str, dict] = {}
    for c in spec.compensators:
        mine = [r for r in rows if r.get("compensator") == c]
        full = []
        for r in mine:
            p = out / "runs" / r["run_id"] / "metrics.json"
            full.append(json.loads(p.read_text()) if p.is_file() else {})
        n = len(mine)
        stopped = sum(r.get("status") != "ok" or r.get("test_status") != "completed" for r in mine)
        failed = sum(r.get("status") != "ok" for r in mine)  # could not run (e.g. its identification refused)
        unstable = sum(bool(_dig(m, ("linear_stability", "unstable"))) for m in full)
        entry = {
            "runs": n,
            "fraction_stopped": stopped / n if n else None,
            "fraction_failed": failed / n if n else None,
            "fraction_unstable": unstable / n if n else None,
        }
        values = {}
        for key, path, absolute in STATS:
            vals = [_dig(m, path) for m in full]
            vals = [abs(v) if (absolute and v is not None) else v for v in vals]
            entry[key] = _stats(vals)
            values[key] = [v for v in vals if v is not None and math.isfinite(v)]
        entry["values"] = values
        per[c] = entry
    rank = sorted(
        per,
        key=lambda c: (
            (per[c]["fraction_stopped"] or 0.0) + (per[c]["fraction_unstable"] or 0.0),
            math.inf if per[c]["thrust_J3"]["median"] is None else per[c]["thrust_J3"]["median"],
        ),
    )
    return {
        "load_case": spec.base.name,
        "samples": spec.samples,
        "seed": spec.seed,
        "distributions": {k: v.__dict__ for k, v in spec.distributions.items()},
        "compensators": per,
        "ranking": rank,
    }


def run_robustness(spec: RobustnessSpec, out_dir: str | Path, *, workers: int = 1, scheduler=None, progress=None):
    """Run (or resume) the study on the sweep engine; returns (sweep report, summary)."""
    rep = run_sweep(spec, out_dir, workers=workers, scheduler=scheduler, run_fn=run_sample, progress=progress)
    summary = summarise(spec, out_dir)
    summary["sweep"] = rep.summary()
    return rep, summary


def format_summary(s: dict) -> str:
    head = f"{'compensator':<12}{'stat':<8}" + "".join(
        f"{k:>14}" for k in ("thrust_J1", "thrust_J3", "disp_J1", "disp_J3", "|DEL thr.|", "|DEL base|")
    )
    lines = [
        f"Robustness of {s['load_case']}: {s['samples']} samples of the rig (seed {s['seed']}); J and DEL errors in %",
        head,
        "-" * len(head),
    ]
    keys = [k for k, _, _ in STATS]
    for c, e in s["compensators"].items():
        for stat in ("median", "p95", "worst"):
            vals = "".join(f"{e[k][stat]:14.2f}" if e[k][stat] is not None else f"{'-':>14}" for k in keys)
            lines.append(f"{c if stat == 'median' else '':<12}{stat:<8}{vals}")
        lines.append(
            f"{'':<12}{'stopped':<8}{100 * (e['fraction_stopped'] or 0):13.0f}%   (of which failed to run "
            f"{100 * (e.get('fraction_failed') or 0):.0f}%)   unstable (linear) "
            f"{100 * (e['fraction_unstable'] or 0):.0f}%   ({e['runs']} runs)"
        )
    lines.append("ranking (fewest stopped/unstable, then lowest median thrust J3): " + " > ".join(s["ranking"]))
    return "\n".join(lines)
