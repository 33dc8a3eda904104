"""Do two checkouts give the same load-case results? Dump the metrics of LC1-LC5 (every numeric leaf of
``HybridTestResult.metrics``: J1-J3, delays, ... of thrust and displacement) and a digest of the test and
reference channels under one interpreter, then compare two dumps.

    /work/main/.venv/bin/python benchmarks/compare_metrics.py dump main.json [--lc 1 2 3 4 5]
    .venv/bin/python benchmarks/compare_metrics.py dump this.json
    python benchmarks/compare_metrics.py compare main.json this.json [--rel 1e-12]

``dump`` runs each load case with each of ``--compensators`` (default: preview-inverse, the default, and none) for
``--duration`` full-scale seconds (default: the load case's, 380 s). ``compare`` prints the largest relative
difference of any metric, whether the channels are bit for bit the same, and exits 1 if a metric differs by more
than ``--rel``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys

import numpy as np


def _leaves(obj, prefix=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, f"{prefix}{k}.")
    elif isinstance(obj, bool) or obj is None:
        return
    elif isinstance(obj, (int, float)):
        yield prefix[:-1], float(obj)


def _digest(channels: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(channels):
        if k.startswith("StepWall") or k.endswith("wall_s"):  # compute time: not a result
            continue
        a = np.ascontiguousarray(channels[k], dtype=float)
        h.update(k.encode())
        h.update(a.tobytes())
    return h.hexdigest()


def dump(path: str, lcs, compensators, duration) -> None:
    from rthm_mj.loadcases import load_case
    from rthm_mj.virtual_test import run_test

    out = {}
    for lc in lcs:
        for comp in compensators:
            kw = {"compensator": comp}
            if duration is not None:
                kw["duration_full_s"] = duration
            res = run_test(load_case(lc, **kw))
            metrics = {k: v for k, v in res.metrics.items() if k != "compensator_model"}
            out[f"LC{lc}/{comp}"] = {
                "status": res.test.status,
                "metrics": dict(_leaves(metrics)),
                "test_channels": _digest(res.test.channels),
                "reference_channels": _digest(res.reference.channels),
            }
            print(f"LC{lc}/{comp}: {res.test.status}", file=sys.stderr)
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


def compare(a_path: str, b_path: str, rel: float) -> int:
    with open(a_path) as f:
        a = json.load(f)
    with open(b_path) as f:
        b = json.load(f)
    worst = 0.0
    bad = []
    for run in a:
        ma, mb = a[run]["metrics"], b[run]["metrics"]
        run_worst, where = 0.0, None
        for k, va in ma.items():
            vb = mb.get(k, math.nan)
            if va == vb or (math.isnan(va) and math.isnan(vb)):
                continue
            d = abs(vb - va) / max(abs(va), abs(vb), 1e-300)
            if not d <= run_worst:
                run_worst, where = d, k
        same = {c: a[run][c] == b[run][c] for c in ("test_channels", "reference_channels")}
        print(
            f"{run:<22} status {a[run]['status']!r:>12} / {b[run]['status']!r:<12} metrics max rel diff "
            f"{run_worst:.3g}{'' if where is None else ' (' + where + ')'}; channels bit for bit: "
            f"test {same['test_channels']}, reference {same['reference_channels']}"
        )
        worst = max(worst, run_worst) if not math.isnan(run_worst) else math.inf
        if not run_worst <= rel or a[run]["status"] != b[run]["status"]:
            bad.append(run)
    print(f"largest relative difference of any metric: {worst:.3g} (allowed {rel:g}); differing runs: {bad or 'none'}")
    return 1 if bad else 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out")
    d.add_argument("--lc", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    d.add_argument("--compensators", nargs="+", default=["preview-inverse", "none"])
    d.add_argument("--duration", type=float, default=None)
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--rel", type=float, default=1e-12)
    args = p.parse_args(argv)
    if args.cmd == "dump":
        dump(args.out, args.lc, args.compensators, args.duration)
        return 0
    return compare(args.a, args.b, args.rel)


if __name__ == "__main__":
    raise SystemExit(main())
