"""Configuration of a virtual RTHM test, validated once into a frozen dataclass.

A test is read from the built-in load cases (paper Table 5, ``rthm_mj.loadcases``) or from a TOML file
(``rthm_mj.config_load.load_config``). Every field carries its unit in its name; bad fields raise ``ConfigError``
naming the field and its allowed range. Scales: wind, duration and the rotor are full scale; delays, noise, limits
and ``dt_exchange_s`` are model scale (what the lab's loading system and sensors see).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rthm_mj.compensation.registry import NAMES as COMPENSATORS
from rthm_mj.compensation.registry import check_params as check_compensator_params
from rthm_mj.errors import ConfigError
from rthm_mj.hybrid import SafetyLimits
from rthm_mj.tower.params import LoadingParams, TowerParams
from rthm_mj.validate import Range

TOWER_VARIANTS = ("design", "as-built")
RATE_SENSORS = ("derived", "ideal")
#: how the reference run steps its tower: MuJoCo's exchange linearised about the preload ("linear", exact to
#: second order in the tower's rotations: rthm_mj.linear_reference) or MuJoCo's step itself ("mujoco")
REFERENCE_SOLVERS = ("linear", "mujoco")

#: The allowed interval of every numeric field (units in the names). ``TestConfig`` checks them; the CLI's flags
#: that set a field take their range from here (``rthm_mj.cli._common.in_range_arg``).
RANGES = {
    "wind_mps": Range(3.0, 30.0),
    "ti_percent": Range(0.0, 100.0, lo_open=True),
    "shear_exponent": Range(0.0, 1.0),
    "duration_full_s": Range(1.0, 36000.0),
    "transport_delay_s": Range(0.0, 0.2),
    "force_lag_s": Range(0.0, 0.2),
    "link_stiffness_N_per_m": Range(1e2, 1e8),
    "rod_mass_kg": Range(0.0, 10.0, lo_open=True),
    "tower_f1_hz": Range(0.5, 20.0),
    "force_noise_N": Range(0.0, 1.0),
    "disp_noise_m": Range(0.0, 0.01),
    "force_limit_N": Range(0.0, 1000.0, lo_open=True),
    "stroke_limit_m": Range(0.0, 1.0, lo_open=True),
    "tracking_limit_N": Range(0.0, 1000.0, lo_open=True),
    "energy_limit_J": Range(0.0, 1e6, lo_open=True),
    "wohler_exponent": Range(1.0, 20.0),
    "error_rms_limit_N": Range(0.0, 1000.0, lo_open=True),
    "error_window_s": Range(0.01, 60.0),
    "oscillation_limit_N": Range(0.0, 1000.0, lo_open=True),
    "dt_exchange_s": Range(0.0005, 0.1),
    "dt_physics_s": Range(1e-5, 0.01),
    "identification_s": Range(1.0, 600.0),
    "metrics_skip_full_s": Range(0.0, 3600.0),
    "prbs_amplitude_N": Range(0.0, 5.0, lo_open=True),
}
#: fields that may be None (= the tower model's default, or off)
OPTIONAL = (
    "transport_delay_s",
    "force_lag_s",
    "link_stiffness_N_per_m",
    "rod_mass_kg",
    "tower_f1_hz",
    "energy_limit_J",
    "dt_physics_s",
)


class FrozenDict(dict):
    """A read-only dict that pickles (a config travels to sweep worker processes)."""

    def _readonly(self, *args, **kwargs):
        raise TypeError("compensator_params is read-only; use TestConfig.replace(compensator_params=...)")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _readonly  # type: ignore[assignment]

    def __reduce__(self):
        return (FrozenDict, (dict(self),))

    def __hash__(self):  # frozen dataclasses hash their fields
        return hash(tuple(sorted(self.items())))


@dataclass(frozen=True)
class TestConfig:
    """One virtual RTHM test (and its reference simulation)."""

    __test__ = False  # not a pytest test class

    name: str = "custom"
    # wind (full scale): either a Kaimal field from mean/TI/seed or a TurbSim .bts file
    wind_mps: float = 11.4
    ti_percent: float = 17.0
    bts_file: str | None = None
    shear_exponent: float = 0.2
    seed: int = 1
    duration_full_s: float = 380.0
    # rotor
    pitch_control: bool = True
    # compensator
    compensator: str = "preview-inverse"  # issue 9: the default since it wins on LC1-5 (README Results)
    compensator_params: Mapping[str, Any] = field(default_factory=lambda: FrozenDict())
    # loading system and sensors (model scale); None = the tower model's defaults
    transport_delay_s: float | None = None
    force_lag_s: float | None = None
    link_stiffness_N_per_m: float | None = None
    rod_mass_kg: float | None = None
    # the test tower's first fore-aft frequency (Hz, model scale, tower alone) instead of its variant's target
    tower_f1_hz: float | None = None
    force_noise_N: float = 0.002
    disp_noise_m: float = 2e-6
    # tower-top velocity and acceleration of the test: "derived" from the (noisy) displacement measurement, as in
    # the paper's rig (rthm_mj.physical), or "ideal" (noise-free); the reference's are always ideal
    rate_sensors: str = "derived"
    force_limit_N: float = SafetyLimits.force_limit_N
    stroke_limit_m: float = SafetyLimits.stroke_limit_m
    tracking_limit_N: float = SafetyLimits.tracking_limit_N  # force-error interlocks: hybrid.SafetyLimits (why)
    energy_limit_J: float | None = None  # energy-error interlock (model-scale J, None = off), rthm_mj.energy
    # fatigue: Woehler exponent of the damage-equivalent loads (4 steel tower, 10 composites), rthm_mj.fatigue
    wohler_exponent: float = 4.0
    error_rms_limit_N: float = SafetyLimits.error_rms_limit_N  # error RMS (energy) over error_window_s
    error_window_s: float = SafetyLimits.error_window_s
    oscillation_limit_N: float = SafetyLimits.oscillation_limit_N  # oscillation_count sign changes beyond this
    oscillation_count: int = SafetyLimits.oscillation_count
    # tower variants: the test's physical tower and the reference's
    tower: str = "design"
    reference_tower: str = "design"
    reference_solver: str = "linear"
    segments: int = 10
    dt_exchange_s: float = 0.01
    # MuJoCo's time step of the test rig and the reference tower (model-scale s; None = the tower model's 0.5 ms): a
    # whole divisor of dt_exchange_s and of the transport delay. For time-step convergence checks: the metrics carry
    # a first-order discretisation error (``rthm study step`` measures it)
    dt_physics_s: float | None = None
    # identification before the test (starts the adaptive compensator, eqs. 9-11), model-scale seconds
    identification_s: float = 10.0
    # broadband identification record (a PRBS of 2^order - 1 exchanges, +-amplitude) for compensators that fit a
    # loading-system model to it (preview-inverse) and for the diagnostics; order 12 = 40.95 s at 100 Hz
    prbs_order: int = 12
    prbs_amplitude_N: float = 0.2
    # metrics skip the start-up transient of the rotor and the tower (full-scale seconds; at most a quarter of
    # the run is skipped, so short runs still have metrics)
    metrics_skip_full_s: float = 20.0

    def __post_init__(self):
        # wind_mps and ti_percent are checked with a bts_file too: the file gives the wind, but a value out of
        # range is still a mistake (and would be recorded)
        for name, rng in RANGES.items():
            if name in OPTIONAL and getattr(self, name) is None:
                continue
            rng.check(name, getattr(self, name))
        if self.bts_file is not None and (not isinstance(self.bts_file, str) or not self.bts_file.strip()):
            raise ConfigError(f"bts_file must be a file name, got {self.bts_file!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))  # numpy integers too
        if (
            not isinstance(self.oscillation_count, numbers.Integral)
            or isinstance(self.oscillation_count, bool)
            or not (2 <= self.oscillation_count <= 10000)
        ):
            raise ConfigError(f"oscillation_count must be an integer in [2, 10000], got {self.oscillation_count!r}")
        if not isinstance(self.pitch_control, bool):
            raise ConfigError(f"pitch_control must be true or false, got {self.pitch_control!r}")
        if self.compensator not in COMPENSATORS:
            raise ConfigError(f"compensator must be one of {', '.join(COMPENSATORS)}, got {self.compensator!r}")
        if not isinstance(self.compensator_params, Mapping):
            raise ConfigError("compensator_params must be a table of parameter = value")
        object.__setattr__(self, "compensator_params", FrozenDict(self.compensator_params))
        try:
            check_compensator_params(self.compensator, self.compensator_params)
        except ValueError as exc:
            raise ConfigError(f"compensator_params: {exc}") from None
        for name in ("tower", "reference_tower"):
            if getattr(self, name) not in TOWER_VARIANTS:
                raise ConfigError(f"{name} must be one of {', '.join(TOWER_VARIANTS)}, got {getattr(self, name)!r}")
        if (
            isinstance(self.segments, bool)
            or not isinstance(self.segments, numbers.Integral)
            or not 2 <= self.segments <= 60
        ):
            raise ConfigError(f"segments must be an integer in [2, 60], got {self.segments!r}")
        if self.rate_sensors not in RATE_SENSORS:
            raise ConfigError(f"rate_sensors must be one of {', '.join(RATE_SENSORS)}, got {self.rate_sensors!r}")
        if self.reference_solver not in REFERENCE_SOLVERS:
            raise ConfigError(
                f"reference_solver must be one of {', '.join(REFERENCE_SOLVERS)}, got {self.reference_solver!r}"
            )
        if isinstance(self.prbs_order, bool) or not isinstance(self.prbs_order, int) or not 7 <= self.prbs_order <= 13:
            raise ConfigError(f"prbs_order must be an integer in [7, 13], got {self.prbs_order!r}")
        object.__setattr__(self, "segments", int(self.segments))
        if self.dt_physics_s is not None:
            self._check_physics_step()

    def _check_physics_step(self) -> None:
        """dt_physics_s divides the exchange and the transport delay (the loading system's own check)."""
        h = float(self.dt_physics_s)
        n = self.dt_exchange_s / h
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):  # the rig's own rule (rthm_mj.physical)
            raise ConfigError(
                f"dt_physics_s ({h} s) must divide dt_exchange_s ({self.dt_exchange_s} s) a whole number of times"
            )
        delay = {} if self.transport_delay_s is None else {"transport_delay_s": self.transport_delay_s}
        LoadingParams(**delay).delay_steps(h)

    @property
    def physics_step_s(self) -> float:
        """MuJoCo's step of the rig and the reference tower (model-scale s): ``dt_physics_s``, else the tower
        model's default."""
        return TowerParams().dt_physics_s if self.dt_physics_s is None else float(self.dt_physics_s)

    @property
    def reference_is_test_tower(self) -> bool:
        """The reference simulates the test's tower variant (then its desired force is the trajectory of perfect
        tracking on this rig, which the oracle bound starts from: ``rthm_mj.oracle``)."""
        return self.reference_tower == self.tower

    def replace(self, **changes) -> TestConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["compensator_params"] = dict(self.compensator_params)
        return d


FIELDS = {f.name for f in dataclasses.fields(TestConfig)}
