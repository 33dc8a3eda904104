"""Where should the oracle's passes start? Its J after 1 and 2 passes from each first guess, against the converged J.

The oracle (``rthm_mj.oracle``) iterates closed-loop passes, each taking the D future increments of the desired
force from the pass before. The first pass needs a guess: the reference run's desired force (perfect tracking's
trajectory, the default) or a test's own (a ``none`` test's, a preview-inverse test's). For each load case this
prints J1 / J3 of thrust and tower-top displacement after 1 and ``--passes`` passes from each guess, the last
pass's change (N rms) and the largest |J - J_converged| (percentage points), J_converged being ``--converged``
passes from the reference. A bound that depends on the guess depends on the test's compensator.

``--tower as-built``: the as-built tower in the test against the design tower's reference (the reference's
trajectory is then not the rig's perfect tracking); J_converged is then ``--converged`` passes from the
preview-inverse test.

    python benchmarks/bench_oracle_start.py [--lc 1 2 3 4 5] [--duration 380] [--passes 2] [--converged 4]
        [--tower design] [--json]
"""

from __future__ import annotations

import argparse
import json

KEYS = (("rot_thrust", "J1_percent"), ("rot_thrust", "J3_percent"))
KEYS += (("tower_top_displacement", "J1_percent"), ("tower_top_displacement", "J3_percent"))


def _bound(cfg, wind, reference, guess, passes: int) -> dict:
    from rthm_mj.oracle import run_oracle
    from rthm_mj.virtual_test import compute_metrics

    rec, change = run_oracle(cfg, wind, guess, passes=passes)
    om = compute_metrics(rec, reference, cfg)
    return {"change_N": change, "J": [om[a][b] for a, b in KEYS]}


def measure(lc: int, duration, passes: int, converged: int, tower: str = "design") -> dict:
    from rthm_mj.loadcases import load_case
    from rthm_mj.virtual_test import make_wind, run_reference, run_test

    base = load_case(lc) if duration is None else load_case(lc, duration_full_s=duration)
    base = base.replace(tower=tower, reference_tower="design")
    cfg = base.replace(compensator="preview-inverse")
    wind = make_wind(cfg)
    reference = run_reference(cfg, wind)
    guesses = {"reference": reference["FDes_[N]"]}
    for comp in ("none", "preview-inverse"):
        test = run_test(base.replace(compensator=comp), wind=wind, reference=reference).test
        guesses[f"test {comp}"] = test["FDes_[N]"]
    first = "reference" if tower == "design" else "test preview-inverse"
    ref_j = _bound(cfg, wind, reference, guesses[first], converged)["J"]
    rows = {}
    for name, guess in guesses.items():
        for p in sorted({1, passes}):
            b = _bound(cfg, wind, reference, guess, p)
            b["max_dJ_pp"] = max(abs(x - y) for x, y in zip(b["J"], ref_j, strict=True))
            rows[f"{name}, {p} pass{'es' if p > 1 else ''}"] = b
    return {"converged_from": first, "converged_J": ref_j, "rows": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lc", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    p.add_argument("--duration", type=float, default=None, help="full-scale s (default: the load case's)")
    p.add_argument("--passes", type=int, default=2)
    p.add_argument("--converged", type=int, default=4)
    p.add_argument("--tower", default="design", help="the test's tower (the reference's is the design tower)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    out = {f"LC{lc}": measure(lc, args.duration, args.passes, args.converged, args.tower) for lc in args.lc}
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    head = "thrust J1 / J3, displacement J1 / J3 (%)"
    for lc, m in out.items():
        conv = " / ".join(f"{x:.4f}" for x in m["converged_J"])
        print(f"{lc}: converged ({args.converged} passes from the {m['converged_from']}) {head}: {conv}")
        for name, b in m["rows"].items():
            js = " / ".join(f"{x:.4f}" for x in b["J"])
            print(f"  {name:<32} {js}   change {b['change_N']:.2e} N   max |dJ| {b['max_dJ_pp']:.4f} pp")
    worst = {}
    for m in out.values():
        for name, b in m["rows"].items():
            worst[name] = max(worst.get(name, 0.0), b["max_dJ_pp"])
    print("largest |J - J_converged| over the load cases (pp):")
    for name, w in worst.items():
        print(f"  {name:<32} {w:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
