"""One range per field: the CLI's flags take the library's interval, so a value one side of a bound is accepted
or refused the same way by both (the five modules whose ranges disagreed now read one table)."""

import argparse

import pytest

from rthm_mj.cli._common import in_range_arg
from rthm_mj.config import RANGES, TestConfig
from rthm_mj.errors import ConfigError
from rthm_mj.studies.compensators import STUDY_RANGES, StudySettings
from rthm_mj.validate import Range


def _edges(rng: Range):
    """(value, inside?) just inside and just outside each finite bound."""
    out = []
    for bound, is_open, side in ((rng.lo, rng.lo_open, -1), (rng.hi, rng.hi_open, +1)):
        if bound is None:
            continue
        eps = 1e-9 * max(1.0, abs(bound))
        out += [(bound, not is_open), (bound + side * eps, False), (bound - side * eps, True)]
    return out


@pytest.mark.parametrize("field", sorted(RANGES))
def test_config_and_cli_agree_at_the_bounds(field):
    arg = in_range_arg("--x", RANGES[field])
    for value, inside in _edges(RANGES[field]):
        cli_ok = True
        try:
            arg(repr(value))
        except argparse.ArgumentTypeError:
            cli_ok = False
        try:
            TestConfig(**{field: value})
            lib_ok = True
        except ConfigError as exc:
            assert field in str(exc)
            lib_ok = False
            if "must divide dt_exchange_s" in str(exc):  # dt_physics_s: inside the range but not a divisor
                assert cli_ok == inside, (field, value)
                continue
        assert cli_ok == lib_ok == inside, (field, value)


@pytest.mark.parametrize("field", sorted(STUDY_RANGES))
def test_study_settings_and_cli_agree_at_the_bounds(field):
    arg = in_range_arg("--x", STUDY_RANGES[field])
    for value, inside in _edges(STUDY_RANGES[field]):
        try:
            arg(repr(value))
            cli_ok = True
        except argparse.ArgumentTypeError:
            cli_ok = False
        kw = {field: value}
        if field == "duration_s":
            kw["warmup_s"] = 0.0
        if field == "warmup_s":
            kw["duration_s"] = 36000.0
        try:
            StudySettings(**kw)
            lib_ok = True
        except ConfigError as exc:
            lib_ok = False
            # a duration inside the range but under 10 steps of dt is refused by that other rule, naming it
            assert field in str(exc) or "at least 10 steps" in str(exc)
        if field == "duration_s" and value < 0.1:
            assert cli_ok == inside and not lib_ok, value
        else:
            assert cli_ok == lib_ok == inside, (field, value)
