"""Issue 9's acceptance numbers: preview-inverse and none on LC1-5 beside the oracle bound of the same runs, a
+-20 % delay error, the as-built tower, and the cost per exchange against the adaptive compensator (one process).

    python benchmarks/bench_compensation.py [--duration 380] [--lc 1 2 3 4 5] [--json] [--skip-robustness]
"""

from __future__ import annotations

import argparse
import sys


def _fmt(name: str, row: dict) -> str:
    th, dp = row["rot_thrust"], row["tower_top_displacement"]
    return f"  {name:<18}{th['J1']:8.2f}{th['J3']:8.3f}{dp['J1']:9.2f}{dp['J3']:8.3f}   {row.get('status', '')[:40]}"


def _cost_line(c: dict) -> str:
    us = ", ".join(f"{k} {v:.0f}" for k, v in c.items())
    pv = c["preview-inverse"]
    return (
        f"cost per exchange (lower quartile, least of 3 interleaved runs, us, one process): {us}; "
        f"preview-inverse / adaptive (the default before issue 9 as it was: least squares, numpy) "
        f"{pv / c['adaptive']:.2f}, / adaptive-ls (compiled) {pv / c['adaptive-ls']:.2f}, / adaptive-iv "
        f"{pv / c['adaptive-iv']:.2f}"
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=380.0)
    p.add_argument("--lc", type=int, nargs="*", default=[1, 2, 3, 4, 5])
    p.add_argument("--json", action="store_true")
    p.add_argument("--skip-robustness", action="store_true")
    p.add_argument("--cost-only", action="store_true", help="only the cost per exchange (adaptive vs preview-inverse)")
    args = p.parse_args(argv)
    from rthm_mj.studies import compensation_acceptance as ca

    if args.cost_only:
        print(_cost_line(ca.cost_rows()))
        return 0
    out: dict = {"duration_full_s": args.duration, "load_cases": {}}
    head = f"  {'':<18}{'thr J1':>8}{'thr J3':>8}{'disp J1':>9}{'disp J3':>8}"
    for lc in args.lc:
        rows = ca.load_case_rows(lc, duration_full_s=args.duration)
        out["load_cases"][f"LC{lc}"] = rows
        if not args.json:
            print(f"LC{lc} ({args.duration:g} s)\n{head}")
            first = next(iter(rows))
            for name, row in rows.items():
                print(_fmt(name, row))
            print(_fmt("oracle", rows[first]["oracle"]))
            print(f"  tracking {rows[first]['tracking']}\n  split {rows[first].get('error_split')}")
            sys.stdout.flush()
    if not args.skip_robustness:
        out["delay_error"] = ca.delay_error_rows(duration_full_s=args.duration)
        out["identified_delay_error"] = ca.identified_delay_error_rows(duration_full_s=args.duration)
        out["as_built"] = ca.as_built_rows(duration_full_s=args.duration)
        out["cost_us"] = ca.cost_rows()
        if not args.json:
            for label, rows in out["delay_error"].items():
                print(f"LC2, the rig's transport delay off by {label} of the loop delay after identification\n{head}")
                for name, row in rows.items():
                    print(_fmt(name, row))
            for label, rows in out["identified_delay_error"].items():
                print(f"LC2, the identification's delay off by {label} (nominal rig)\n{head}")
                for name, row in rows.items():
                    print(_fmt(name, row))
            print(f"LC2, as-built tower vs design reference\n{head}")
            for name, row in out["as_built"].items():
                print(_fmt(name, row))
            print(_fmt("oracle", out["as_built"]["preview-inverse"]["oracle"]))
            print(_cost_line(out["cost_us"]))
    if args.json:
        from rthm_mj.jsonio import dumps

        print(dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
