"""The built-in load cases of the paper's RTHM test (Table 5). Full-scale mean wind and turbulence intensity.

LC3 (18 m/s) runs without pitch control, as in the paper (Section 4.1: "variable pitch control was not applied to
the wind turbine at ... 18 m/s"); the rotor then holds the pitch of the steady operating point of the mean wind.
"""

from __future__ import annotations

from rthm_mj.config import TestConfig
from rthm_mj.errors import ConfigError

#: Table 5: load case -> (mean wind m/s, TI %, pitch control)
TABLE5 = {
    1: (8.0, 17.0, True),
    2: (11.4, 17.0, True),
    3: (18.0, 17.0, False),
    4: (11.4, 20.3, True),
    5: (11.4, 14.4, True),
}

DEFAULT_LC = 2


def load_case(lc, **changes) -> TestConfig:
    """The TestConfig of built-in load case ``lc`` (1-5), with optional field changes."""
    if isinstance(lc, bool) or not isinstance(lc, int) or lc not in TABLE5:
        raise ConfigError(f"lc must be one of {', '.join(map(str, TABLE5))}, got {lc!r}")
    wind, ti, pitch = TABLE5[lc]
    # One seed per load case (the paper used one TurbSim file per case); users override with --seed.
    base = TestConfig(name=f"LC{lc}", wind_mps=wind, ti_percent=ti, pitch_control=pitch, seed=lc)
    return base.replace(**changes) if changes else base
