"""``rthm benchmark rths``: the RTHS benchmark control problem (Silva et al., MSSP 135, 2020) with the sample
controller or rthm-mj compensators, nominal and on perturbed plants."""

from __future__ import annotations

import argparse

from rthm_mj.cli._common import float_in, int_in, print_json
from rthm_mj.exitcodes import OK, SAFETY_STOP, worst


def _controllers(text: str) -> list[str]:
    from rthm_mj.scenarios.rths.controllers import CONTROLLERS

    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in CONTROLLERS]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"--controller must be a comma-separated list of {', '.join(CONTROLLERS)}; got {text!r}"
        )
    return names


def register(sub) -> None:
    p = sub.add_parser(
        "benchmark",
        help="community test beds: the RTHS benchmark control problem",
        description="Run a built-in benchmark. 'rths' is the RTHS benchmark control problem (Silva, Gomez, "
        "Maghareh, Dyke, Spencer, MSSP 135, 2020): a 3-storey frame under 0.4 El Centro with its first-storey "
        "specimen on a servo-hydraulic actuator at 4096 Hz; prints the nine criteria J1..J9.",
    )
    bsub = p.add_subparsers(dest="benchmark", required=True, metavar="BENCHMARK")
    r = bsub.add_parser("rths", help="the RTHS benchmark control problem", description=__doc__)
    r.add_argument("--case", type=int_in("--case", 1, 4), default=1, help="building case 1..4 (default 1)")
    r.add_argument(
        "--controller",
        type=_controllers,
        default=["sample"],
        help="'sample' (the benchmark's phase lead + PI) or an rthm-mj compensator in place of the lead "
        "(none, poly2, poly3, adaptive, adaptive-paper, atsc); a comma-separated list ranks them",
    )
    r.add_argument(
        "--noise",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="sensor noise and 18-bit A/D, D/A quantisation (default on, as in the paper's Table 3)",
    )
    r.add_argument("--seed", type=int_in("--seed", 0), default=0, help="noise and identification seed")
    r.add_argument(
        "--duration",
        type=float_in("--duration", 0.5, 41.18),
        default=None,
        help="seconds of the record to run (default: all 41.18 s)",
    )
    r.add_argument(
        "--perturbed",
        type=int_in("--perturbed", 0, 200),
        default=0,
        metavar="N",
        help="also run N perturbed plants (the benchmark's parameter uncertainties; 20 in the paper)",
    )
    r.add_argument("--plant-seed", type=int_in("--plant-seed", 0), default=2020, help="seed of the perturbed plants")
    r.add_argument("--out", metavar="DIR", help="write criteria.json and the figures (first controller) here")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.set_defaults(func=run)


def _line(row: dict) -> str:
    from rthm_mj.scenarios.rths.criteria import NAMES

    if not row["completed"]:
        return f"{row['controller']:<16} stopped: {row['stopped']}"
    return f"{row['controller']:<16}" + "".join(f"{row[k]:8.2f}" for k in NAMES) + f"{row['score']:9.2f}"


def run(args) -> int:
    """Output folder checked first (exit 2); a controller whose run diverged is a safety stop (exit 3), by the
    one convention (rthm_mj.exitcodes)."""
    from pathlib import Path

    from rthm_mj.atomic import check_output_dir
    from rthm_mj.errors import computing
    from rthm_mj.scenarios.rths.criteria import NAMES

    check_output_dir(args.out)
    with computing():
        out, rows, first = _compute(args)
    if args.out:
        from rthm_mj.atomic import write_text_atomic
        from rthm_mj.jsonio import dumps
        from rthm_mj.viz.rths_figures import write_benchmark_figures

        with computing():
            Path(args.out).mkdir(parents=True, exist_ok=True)
            write_text_atomic(Path(args.out) / "criteria.json", dumps(out) + "\n")
            write_benchmark_figures(first, args.out)
    _print(args, out, rows, NAMES)
    return worst(OK if r["completed"] else SAFETY_STOP for r in rows)


def _compute(args):
    from rthm_mj.scenarios.rths.controllers import identify_loop
    from rthm_mj.scenarios.rths.study import compare_published, rank, robustness, run_one

    ident = identify_loop(seed=args.seed) if any(c != "sample" for c in args.controller) else None
    rows, first = [], None
    for name in args.controller:
        res, row = run_one(
            args.case, name, noise=args.noise, seed=args.seed, duration_s=args.duration, identification=ident
        )
        if name == "sample" and row["completed"] and args.duration is None:
            row["paper_table3"] = compare_published(row, args.case)
        if args.perturbed:
            row["perturbed"] = robustness(
                args.case,
                name,
                n_plants=args.perturbed,
                plant_seed=args.plant_seed,
                noise=args.noise,
                seed=args.seed,
                duration_s=args.duration,
                identification=ident,
            )
        rows.append(row)
        first = first or res
    out = {"benchmark": "rths", "case": args.case, "noise": args.noise, "seed": args.seed}
    if len(rows) == 1:
        out.update(rows[0])
    else:
        out["results"] = rows
        out["ranking_nominal"] = rank(rows)
        if args.perturbed:
            out["ranking_perturbed"] = [
                r["controller"] for r in sorted(rows, key=lambda r: r["perturbed"]["score_mean"])
            ]
    return out, rows, first


def _print(args, out: dict, rows: list[dict], NAMES) -> None:
    if args.json:
        print_json(out)
    else:
        print(f"RTHS benchmark case {args.case}, noise {'on' if args.noise else 'off'}, seed {args.seed}")
        print(f"{'controller':<16}" + "".join(f"{k:>8}" for k in NAMES) + f"{'score':>9}")
        for row in rows:
            print(_line(row))
            if "perturbed" in row:
                pr = row["perturbed"]
                if pr["mean"] is not None:
                    m = pr["mean"]
                    print(f"{'  perturbed mean':<16}" + "".join(f"{m[k]:8.2f}" for k in NAMES))
                print(f"  {pr['n_plants']} perturbed plants, {pr['n_diverged']} diverged")
        if "paper_table3" in rows[0]:
            pub = rows[0]["paper_table3"]["published"]
            print(f"{'paper Table 3':<16}" + "".join(f"{pub[k]:8.2f}" for k in NAMES))
        print("J1 in ms, J2..J9 in %, score = mean of J2..J9; JSON with --json")
        if args.out:
            print(f"wrote {args.out}: criteria.json, tracking.png, floors.png")
