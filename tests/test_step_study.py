"""``rthm study step`` (``rthm_mj.studies.step_convergence``): the convergence arithmetic against closed forms,
the study's bookkeeping with a stand-in runner, the CLI's refusals and one short real study."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest

from rthm_mj.cli import main
from rthm_mj.errors import ConfigError
from rthm_mj.loadcases import load_case
from rthm_mj.objects import SYNC_QUANTITIES
from rthm_mj.studies.step_convergence import METRICS, convergence, step_study, steps_of


@pytest.mark.parametrize("order", [1, 2])
def test_convergence_of_a_closed_form(order):
    j0, c, h = 3.0, 0.8, 0.5
    r = convergence([j0 + c * (h / k) ** order for k in (1, 2, 4)])
    assert r["observed_order"] == pytest.approx(order, abs=1e-12)
    if order == 1:  # the first-order limit is exact for a first-order error
        assert r["limit"] == pytest.approx(j0, abs=1e-12)
        assert r["error_at_h"] == pytest.approx(c * h, abs=1e-12)
    assert r["change_h_to_h4"] == pytest.approx(c * h**order * (1 - 0.25**order), abs=1e-12)


def test_non_monotone_values_have_no_order():
    assert math.isnan(convergence([1.0, 1.1, 1.05])["observed_order"])
    assert math.isnan(convergence([1.0, 1.0, 1.0])["observed_order"])


def test_steps_are_halved_and_checked_before_any_run():
    assert steps_of(load_case(2)) == [5e-4, 2.5e-4, 1.25e-4]
    assert steps_of(load_case(2).replace(dt_physics_s=2.5e-4)) == [2.5e-4, 1.25e-4, 6.25e-5]
    with pytest.raises(ConfigError, match=r"dt_physics_s must be in \[1e-05"):
        steps_of(load_case(2), 2e-5)  # 20 us divides, its quarter (5 us) is below the range
    with pytest.raises(ConfigError, match="dt_physics_s"):
        steps_of(load_case(2), 0.0003)


def _fake_run(stop_at=None):
    calls = []

    def run(cfg):
        calls.append((cfg.compensator, cfg.dt_physics_s))
        h = cfg.dt_physics_s
        m = {q.key: {k: 1.0 + i + 100.0 * h for i, k in enumerate(METRICS)} for q in SYNC_QUANTITIES}
        status = "stopped: stroke" if (cfg.compensator, h) == stop_at else "completed"
        return SimpleNamespace(test=SimpleNamespace(status=status), metrics=m)

    return run, calls


def test_study_runs_every_step_of_every_compensator():
    run, calls = _fake_run()
    r = step_study(load_case(2), ["none", "poly2"], run=run)
    assert calls == [(c, h) for c in ("none", "poly2") for h in (5e-4, 2.5e-4, 1.25e-4)]
    j1 = r["compensators"]["none"]["metrics"]["rot_thrust"]["J1_percent"]
    assert j1["observed_order"] == pytest.approx(1.0)
    assert j1["limit"] == pytest.approx(1.0)
    assert j1["error_at_h"] == pytest.approx(100.0 * 5e-4)


def test_a_stopped_test_is_reported_without_convergence():
    run, _ = _fake_run(stop_at=("none", 2.5e-4))
    r = step_study(load_case(2), ["none"], run=run)
    assert r["compensators"]["none"]["status"][1] == "stopped: stroke"
    assert "metrics" not in r["compensators"]["none"]


def test_unknown_compensator_refused_before_any_run():
    run, calls = _fake_run()
    with pytest.raises(ConfigError, match="compensator"):
        step_study(load_case(2), ["none", "magic"], run=run)
    assert calls == []


def test_cli_refuses_a_step_that_does_not_divide(capsys):
    assert main(["study", "step", "--h-ms", "0.3", "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert "dt_physics_s" in out["error"] and out["exit_code"] == 2


def test_cli_short_study(capsys):
    assert main(["study", "step", "--lc", "2", "--compensator", "none", "--duration", "40", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["steps_ms"] == [0.5, 0.25, 0.125]
    assert r["compensators"]["none"]["status"] == ["completed"] * 3
    assert set(r["compensators"]["none"]["metrics"]) == {q.key for q in SYNC_QUANTITIES}


@pytest.mark.slow
def test_tower_top_j1_converges_at_first_order_on_lc2():
    """LC2, none, 380 s: the tower-top J1 differences halve with the step (semi-implicit Euler is first order;
    measured order 1.00, error of 0.5 ms +0.072 pp). The band [0.7, 1.4] on the order leaves room for the
    second-order remainder at these steps; 0.15 pp bounds the error at twice the measured one."""
    r = step_study(load_case(2), ["none"])
    v = r["compensators"]["none"]["metrics"]["tower_top_displacement"]["J1_percent"]
    assert 0.7 <= v["observed_order"] <= 1.4
    assert 0.0 < abs(v["error_at_h"]) < 0.15
