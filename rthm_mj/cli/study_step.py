"""``rthm study step``: how much of a test's metrics is MuJoCo's time step (``rthm_mj.studies.step_convergence``):
the test and its reference at h, h/2, h/4, the observed order and the first-order limit of J1-J3."""

from __future__ import annotations

from rthm_mj.cli._common import in_range_arg, print_json
from rthm_mj.cli.run import add_test_source
from rthm_mj.config import COMPENSATORS, RANGES


def register_step(sub) -> None:
    p = sub.add_parser(
        "step",
        help="time-step convergence: J1-J3 at MuJoCo steps h, h/2, h/4, observed order, limit, error of h",
        description="Run a test and its reference at MuJoCo steps h, h/2 and h/4 (dt_physics_s) and print J1-J3 "
        "of rotor thrust and tower-top displacement, the observed order of convergence, the first-order "
        "(Richardson) limit and the error the step h adds (rthm_mj/studies/step_convergence.py).",
    )
    add_test_source(p)
    p.add_argument(
        "--compensator",
        nargs="+",
        choices=COMPENSATORS,
        default=None,
        help="compensators (default: none and the configuration's)",
    )
    p.add_argument(
        "--h-ms",
        type=in_range_arg("--h-ms", RANGES["dt_physics_s"].scaled(1e3)),
        default=None,
        help="the coarsest step, ms model scale (default: the configuration's, else 0.5); then h/2 and h/4",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_step)


def run_step(args) -> int:
    import sys

    from rthm_mj.cli.run import build_config
    from rthm_mj.errors import computing
    from rthm_mj.exitcodes import code_for_status, worst
    from rthm_mj.studies.step_convergence import format_study, step_study, steps_of
    from rthm_mj.virtual_test import check_duration_for_metrics, check_kaimal_duration

    cfg = build_config(args, compensator=False)
    comps = args.compensator or list(dict.fromkeys(("none", cfg.compensator)))
    h = None if args.h_ms is None else args.h_ms * 1e-3
    steps_of(cfg, h)  # every step refused here, before any run
    check_duration_for_metrics(cfg)
    check_kaimal_duration(cfg)
    with computing():
        r = step_study(cfg, comps, h, progress=lambda m: print(m, file=sys.stderr))
    rc = worst(code_for_status(s) for c in r["compensators"].values() for s in c["status"])
    r["exit_code"] = rc
    if args.json:
        print_json(r)
    else:
        print(format_study(r))
    return rc
