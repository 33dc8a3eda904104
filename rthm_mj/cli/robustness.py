"""``rthm robustness``: Monte Carlo over the loading system and the set-up (rthm_mj.robustness), on the sweep engine."""

from __future__ import annotations

import argparse

from rthm_mj.cli._common import float_in, int_in, print_json
from rthm_mj.config import COMPENSATORS

EPILOG = """\
examples:
  rthm robustness --out rob/lc2 --lc 2 --samples 20 --compensator none poly2 preview-inverse --workers 2
  rthm robustness --out rob/b --config robustness.toml --scheduler tcp://10.0.0.5:8786

Each sample perturbs transport delay, force lag, link stiffness, rod mass, the test tower's frequency and the
sensor noise (default +-20 % uniform around the nominal; a TOML [distributions] table changes that, see
rthm_mj/robustness.py). Re-running the same command skips finished runs; OUT/robustness.json and
OUT/robustness.png hold the summary and the figure.
"""


def register(sub) -> None:
    p = sub.add_parser(
        "robustness",
        help="Monte Carlo over the rig's uncertainty: J1/J3, DEL error, stopped/unstable fractions per compensator",
        description="Run every compensator on N perturbed rigs (each identified on its own rig) against the shared "
        "reference and report per compensator the median, 95th percentile and worst metrics.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, metavar="DIR", help="study folder (created; reused to resume)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--lc", type=int_in("--lc", 1, 5), default=None, help="built-in load case 1-5 (default 2)")
    src.add_argument(
        "--config", metavar="FILE.toml", help="robustness definition (samples, seed, distributions, [test])"
    )
    p.add_argument("--samples", type=int_in("--samples", 1, 100000), default=None, help="number of rigs (default 20)")
    p.add_argument("--seed", type=int_in("--seed", 0), default=None, help="seed of the draws (default 1)")
    p.add_argument(
        "--compensator",
        nargs="+",
        choices=COMPENSATORS,
        metavar="NAME",
        default=None,
        help="compensators (default none poly2 preview-inverse)",
    )
    p.add_argument(
        "--duration",
        type=float_in("--duration", 1.0, 36000.0),
        default=None,
        help="full-scale seconds per run (default 380)",
    )
    p.add_argument("--workers", type=int_in("--workers", 1, 512), default=1, help="local worker processes")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address instead of local workers")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    import sys
    from pathlib import Path

    from rthm_mj.jsonio import dumps
    from rthm_mj.loadcases import DEFAULT_LC, load_case
    from rthm_mj.robustness import RobustnessSpec, format_summary, run_robustness, spec_from_toml
    from rthm_mj.viz.robustness_figures import write_robustness_figure

    over = {"samples": args.samples, "seed": args.seed}
    if args.compensator:
        over["compensators"] = tuple(args.compensator)
    if args.config:
        spec = spec_from_toml(args.config, **over)
    else:
        base = load_case(args.lc or DEFAULT_LC)
        spec = RobustnessSpec(base=base, **{k: v for k, v in over.items() if v is not None})
    if args.duration is not None:
        spec = RobustnessSpec(
            base=spec.base.replace(duration_full_s=args.duration),
            compensators=spec.compensators,
            samples=spec.samples,
            seed=spec.seed,
            distributions=spec.distributions,
        )
    report, summary = run_robustness(
        spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=False if args.json else None
    )
    out = Path(args.out)
    (out / "robustness.json").write_text(dumps(summary) + "\n")
    fig = write_robustness_figure(summary, out / "robustness.png")
    if args.json:
        print_json(summary)
    else:
        print(format_summary(summary))
        print(f"wrote {out / 'robustness.json'}, {fig}", file=sys.stderr)
    return report.exit_code  # as rthm sweep: 3 if some rig's test was stopped by a safety limit, 4 if one failed
