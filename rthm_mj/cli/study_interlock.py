"""``rthm study interlock``: calibration of the safety monitor's force-tracking interlocks
(``rthm_mj.studies.interlock``): false trips on tracking runs, detection time of failing ones, margins of the
configured thresholds."""

from __future__ import annotations

import argparse

from rthm_mj.cli._common import in_range_arg, int_in, print_json
from rthm_mj.config import RANGES


def _list_of(kind, name: str, lo, hi):
    """argparse type: comma-separated ``kind`` values (int or float), each in [lo, hi]."""
    what = "integers" if kind is int else "numbers"
    show = str if kind is int else (lambda v: f"{v:g}")

    def parse(text: str) -> tuple:
        try:
            vals = tuple(kind(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be comma-separated {what}, got {text!r}") from None
        if not vals or any(not lo <= v <= hi for v in vals):
            raise argparse.ArgumentTypeError(f"{name} must be {what} in [{show(lo)}, {show(hi)}], got {text!r}")
        return vals

    return parse


def register_interlock(sub) -> None:
    p = sub.add_parser(
        "interlock",
        help="calibrate the safety interlocks: false trips on valid runs, detection time on divergent ones",
        description="Free runs (force-tracking interlocks off, hard limits kept) of LC x compensator x seed x "
        "noise and of tests built to diverge; the configured safety monitor replayed over each; false-trip rate, "
        "detection times and the margin of each threshold (rthm_mj/studies/interlock.py).",
    )
    p.add_argument(
        "--lc", type=_list_of(int, "--lc", 1, 5), default=(1, 2, 3, 4, 5), help="load cases (default 1,2,3,4,5)"
    )
    p.add_argument(
        "--compensator",
        type=lambda t: tuple(c.strip() for c in t.split(",") if c.strip()),
        default=None,
        help="comma-separated compensators (default: every one but poly, which repeats poly2 / poly3)",
    )
    p.add_argument("--seeds", type=_list_of(int, "--seeds", 0, 2**31 - 1), default=(1, 2), help="seeds (default 1,2)")
    p.add_argument(
        "--noise",
        type=_list_of(float, "--noise", 0.0, 100.0),
        default=(1.0, 3.0),
        help="sensor-noise factors (default 1,3)",
    )
    p.add_argument(
        "--duration",
        type=in_range_arg("--duration", RANGES["duration_full_s"]),
        default=60.0,
        help="full-scale seconds per run (default 60)",
    )
    p.add_argument(
        "--rig",
        type=lambda t: tuple(r.strip() for r in t.split(",") if r.strip()),
        default=None,
        help="comma-separated loading systems: rig (the tower model's), 'slow rig' (30 ms delay, 15 ms lag); "
        "default both",
    )
    p.add_argument("--no-divergent", action="store_true", help="leave out the cases built to diverge")
    for flag, fld in (
        ("--tracking-limit", "tracking_limit_N"),
        ("--error-rms-limit", "error_rms_limit_N"),
        ("--oscillation-limit", "oscillation_limit_N"),
    ):
        p.add_argument(
            flag,
            type=in_range_arg(flag, RANGES[fld]),
            dest=fld,
            metavar="N",
            help=f"try this {fld} instead of the default",
        )
    p.add_argument("--workers", type=int_in("--workers", 1, 64), default=1, help="processes (default 1)")
    p.add_argument("--out", metavar="FILE.json", help="write the rows and the summary here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_interlock)


def run_interlock(args) -> int:
    import sys

    from rthm_mj.atomic import check_output_file, write_json_atomic
    from rthm_mj.config import COMPENSATORS as KNOWN
    from rthm_mj.config import TestConfig
    from rthm_mj.errors import ConfigError, computing
    from rthm_mj.studies.interlock import (
        COMPENSATORS,
        RIGS,
        divergent_cases,
        format_summary,
        grid_cases,
        run_study,
        summarise,
    )
    from rthm_mj.virtual_test import _limits, check_duration_for_metrics

    args.compensator = args.compensator or COMPENSATORS
    args.rig = args.rig or tuple(RIGS)
    if any(r not in RIGS for r in args.rig):
        raise ConfigError(f"--rig: choose from {', '.join(RIGS)}, got {', '.join(args.rig)}")
    limits = {f: getattr(args, f) for f in ("tracking_limit_N", "error_rms_limit_N", "oscillation_limit_N")}
    limits = {k: v for k, v in limits.items() if v is not None}
    bad = [c for c in args.compensator if c not in KNOWN or c == "poly"]
    if bad or not args.compensator:
        raise ConfigError(f"--compensator: {', '.join(bad) or 'none given'}; choose from {', '.join(KNOWN)}")
    check_output_file(args.out)
    cases = grid_cases(args.lc, args.compensator, args.seeds, args.noise, args.duration, args.rig, limits)
    if not args.no_divergent:
        cases += divergent_cases(args.duration, limits=limits)
    for c in cases:
        check_duration_for_metrics(c.cfg)
    with computing():
        rows = run_study(cases, workers=args.workers, progress=lambda m: print(m, file=sys.stderr))
        summary = summarise(rows, _limits(TestConfig(**limits)))
        if args.out:
            write_json_atomic(args.out, {"summary": summary, "rows": rows})
    if args.json:
        print_json(summary)
    else:
        print(format_summary(summary))
        if args.out:
            print(f"wrote {args.out}")
    return 0
