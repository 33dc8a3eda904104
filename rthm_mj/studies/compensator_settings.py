"""The settings of the compensator study (paper Section 3, ``rthm_mj.studies.compensators``): its algorithms,
load cases, default noise, allowed ranges and the validated ``StudySettings``. Apart from the study's numerics,
so that the CLI can offer them (``rthm study compensators --help``) without importing the rotor and scipy."""

from __future__ import annotations

from dataclasses import dataclass

from rthm_mj.compensation.registry import STUDY_NAMES
from rthm_mj.errors import ConfigError
from rthm_mj.loadcases import TABLE5
from rthm_mj.paper_values import PAPER_LOOP_DELAY_S
from rthm_mj.validate import Range

#: algorithms of the study, in report order (the compensator registry's study entries)
ALGORITHMS = STUDY_NAMES

#: Table 1 load cases: the first three of Table 5, lc -> (mean wind m/s, TI %, pitch control); LC3 without
#: pitch control (Section 4.1)
LOAD_CASES = {lc: TABLE5[lc] for lc in (1, 2, 3)}

#: Default load-cell noise, full scale: 1 mN rms at model scale (a ~10 N strain-gauge cell at 1e-4 of its
#: range) times 90^3 = 729 N.
DEFAULT_NOISE_MEASURED_N = 729.0
#: Default desired-force noise, full scale: a 1 um rms displacement sensor differentiated at 100 Hz gives
#: sqrt(2) 1e-6 / 0.01 = 1.4e-4 m/s at model scale, 1.34e-3 m/s full scale (x sqrt(90)); times the thrust
#: sensitivity near rated, dT/dU ~ 2 T / U = 2 * 700 kN / 11.4 m/s = 1.2e5 N s/m, gives ~160 N.
DEFAULT_NOISE_DESIRED_N = 160.0

#: Synthetic thrust (only when asked for, ``source="synthetic"``: fast tests): mean and std of the
#: real thrust measured with aero.substructure over 100 s of each load case's wind (seed = lc).
SYNTHETIC_THRUST_N = {1: (3.80e5, 4.8e4), 2: (5.79e5, 1.11e5), 3: (3.26e5, 8.8e4)}


#: The allowed interval of the study's numeric settings (full scale, SI); the CLI's flags read them.
STUDY_RANGES = {
    "duration_s": Range(0.0, 36000.0, lo_open=True),
    "dt_s": Range(0.0, 1.0, lo_open=True),
    "loop_delay_s": Range(0.0, 1.0),
    "noise_measured_N": Range(0.0, None),
    "noise_desired_N": Range(0.0, None),
    "lag_s": Range(0.0, 1.0),
    "warmup_s": Range(0.0, None),
    "identification_s": Range(0.0, 3600.0, lo_open=True),
    "wind_dt_s": Range(0.0, 1.0, lo_open=True),
}

#: where the desired thrust comes from
SOURCES = ("aero", "synthetic")


@dataclass(frozen=True)
class StudySettings:
    """Validated settings of one study run (full scale, SI)."""

    lc: int = 3
    duration_s: float = 380.0
    dt_s: float = 0.01
    loop_delay_s: float = PAPER_LOOP_DELAY_S  # the loop delay of the paper's Fig. 2, used in its Section 3 study
    seed: int | None = None  # None: the load case number (as rthm_mj.loadcases)
    noise_measured_N: float = DEFAULT_NOISE_MEASURED_N
    noise_desired_N: float = DEFAULT_NOISE_DESIRED_N
    lag_s: float = 0.0  # optional first-order force-loop lag of the loading model
    warmup_s: float = 10.0
    identification_s: float = 20.0
    source: str = "aero"  # "aero" (the rotor's thrust) | "synthetic" (labelled stand-in, for fast tests)
    wind_dt_s: float = 0.05  # time step of the Kaimal field (TurbSim-like); linear in time between
    algorithms: tuple[str, ...] = ALGORITHMS
    adaptive_predictor_order: int | None = None  # None: the compensator's default

    def __post_init__(self):
        if self.lc not in LOAD_CASES:
            raise ConfigError(f"lc must be one of 1, 2, 3 (Table 1), got {self.lc!r}")
        for name, rng in STUDY_RANGES.items():
            rng.check(name, getattr(self, name))
        if self.warmup_s >= self.duration_s:
            raise ConfigError(f"warmup_s ({self.warmup_s}) must be shorter than duration_s ({self.duration_s})")
        if round(self.duration_s / self.dt_s) < 10:
            raise ConfigError("duration_s must be at least 10 steps")
        if self.seed is not None and (not isinstance(self.seed, int) or self.seed < 0):
            raise ConfigError(f"seed must be an integer >= 0, got {self.seed!r}")
        po = self.adaptive_predictor_order
        if po is not None and (not isinstance(po, int) or not 0 <= po <= 3):
            raise ConfigError(f"adaptive_predictor_order must be an integer in [0, 3], got {po!r}")
        if self.source not in SOURCES:
            raise ConfigError(f"source must be one of {', '.join(SOURCES)}, got {self.source!r}")
        bad = [a for a in self.algorithms if a not in ALGORITHMS]
        if bad or not self.algorithms:
            raise ConfigError(f"algorithms must be a non-empty subset of {', '.join(ALGORITHMS)}, got {bad or '[]'}")

    @property
    def effective_seed(self) -> int:
        return self.lc if self.seed is None else self.seed
