"""Stress test of the run command (issue #10): random valid configurations and random invalid ones through
``rthm run --config FILE --out DIR --json``, each in its own process, sorted by outcome.

Valid configurations: wind 3-25 m/s, TI 1-40 %, any seed, 40-120 s full scale, a random compensator with random
parameters in their ranges, random loading-system parameters (delay, lag, noise) and tower variants. Invalid ones:
a valid configuration with one field made bad (out of range, wrong type, unknown name, missing file...).

Outcomes:
- completed: exit 0, status "completed", the folder complete (its marker), no NaN in any output;
- stopped safely, record kept: exit 3, status "stopped ...", the folder complete with a non-empty test record;
- clean refusal (invalid configurations): exit 2, one error line naming the problem, no traceback, nothing
  computed (no output folder written);
- anything else (the target is 0): any other exit code, a traceback, a valid configuration refused, an invalid
  one accepted, a record lost (exit 3/4 without a complete folder), a NaN in an output.

    python benchmarks/stress_robustness.py --valid 200 --invalid 20 --workers 2 --out /tmp/stress

Prints one JSON summary (and writes it to OUT/summary.json); the per-case details go to OUT/cases.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from rthm_mj.config import COMPENSATORS  # the registry's names


def valid_config(rng: np.random.Generator) -> dict:
    comp = str(rng.choice(COMPENSATORS))
    params = {}
    if comp in ("adaptive", "adaptive-paper"):
        params["forgetting"] = float(rng.uniform(0.99, 1.0))
        if comp == "adaptive" and rng.random() < 0.5:
            params["p"], params["q"] = int(rng.integers(1, 4)), int(rng.integers(1, 5))
    elif comp == "poly":
        params["order"] = int(rng.integers(0, 4))
    elif comp == "atsc":
        params["window"] = int(rng.integers(100, 800))
    cfg = {
        "wind_mps": round(float(rng.uniform(3.0, 25.0)), 3),
        "ti_percent": round(float(rng.uniform(1.0, 40.0)), 3),
        "seed": int(rng.integers(0, 2**31)),
        "duration_full_s": round(float(rng.uniform(40.0, 120.0)), 2),
        "pitch_control": bool(rng.random() < 0.85),
        "transport_delay_s": round(int(rng.integers(0, 81)) * 0.0005, 4),  # whole physics steps (0.5 ms)
        "force_lag_s": round(float(rng.uniform(0.0, 0.02)), 4),
        "force_noise_N": round(float(rng.uniform(0.0, 0.01)), 5),
        "disp_noise_m": float(rng.uniform(0.0, 1e-5)),
        "tower": str(rng.choice(("design", "as-built"))),
        "compensator": comp,
    }
    return {"config": cfg, "params": params}


#: One bad field each: (description, changes to the config, changes to the compensator table)
INVALID = (
    ("wind out of range", {"wind_mps": 45.0}, None),
    ("negative TI", {"ti_percent": -5.0}, None),
    ("quoted number", {"duration_full_s": "60"}, None),
    ("negative seed", {"seed": -3}, None),
    ("fractional seed", {"seed": 1.5}, None),
    ("unknown compensator", {"compensator": "poly9"}, None),
    ("unknown compensator parameter", {}, {"gain": 2.0}),
    ("too short", {"duration_full_s": 2.0}, None),
    ("too long for the wind generator", {"duration_full_s": 20000.0}, None),
    ("missing bts file", {"bts_file": "/nonexistent/wind.bts"}, None),
    ("delay out of range", {"transport_delay_s": 0.5}, None),
    ("negative noise", {"force_noise_N": -0.1}, None),
    ("bad tower", {"tower": "steel"}, None),
    ("one segment", {"segments": 1}, None),
    ("boolean wind", {"wind_mps": True}, None),
    ("unknown field", {"wind_speed": 8.0}, None),
    ("forgetting factor > 1", {"compensator": "adaptive"}, {"forgetting": 1.5}),
    ("empty bts path", {"bts_file": ""}, None),
    ("infinite wind", {"wind_mps": "inf"}, None),
    ("zero force limit", {"force_limit_N": 0.0}, None),
)


def invalid_config(rng: np.random.Generator, k: int) -> dict:
    case = valid_config(rng)
    what, changes, params = INVALID[k % len(INVALID)]
    case["config"].update(changes)
    if what == "infinite wind":
        case["config"]["wind_mps"] = math.inf
    if params is not None:
        case["params"] = dict(params)
    case["invalid"] = what
    return case


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def to_toml(case: dict) -> str:
    lines = [f"{k} = {_toml_value(v)}" for k, v in case["config"].items() if k != "compensator"]
    lines.append("[compensator]")
    lines.append(f"name = {_toml_value(case['config']['compensator'])}")
    lines += [f"{k} = {_toml_value(v)}" for k, v in case["params"].items()]
    return "\n".join(lines) + "\n"


def _tsv_has_nan(path: Path) -> bool:
    data = np.loadtxt(path, delimiter="\t", skiprows=1, ndmin=2)
    return bool(data.size and not np.all(np.isfinite(data)))


def _nulls(obj, prefix="") -> list[str]:
    """Paths of null (NaN in JSON) values among the metrics of a summary."""
    out = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _nulls(v, f"{prefix}{k}.")
    elif obj is None:
        out.append(prefix.rstrip("."))
    return out


def run_case(k: int, case: dict, root: Path, timeout_s: float) -> dict:
    d = root / f"case{k:04d}"
    d.mkdir(parents=True, exist_ok=True)
    cfg = d / "case.toml"
    cfg.write_text(to_toml(case))
    out = d / "out"
    cmd = [sys.executable, "-c", "import sys; from rthm_mj.cli import main; sys.exit(main())"]
    cmd += ["run", "--config", str(cfg), "--out", str(out), "--json"]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, stdin=subprocess.DEVNULL)
        rc, stdout, stderr = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired:
        rc, stdout, stderr = None, "", "timeout"
    row = {"case": k, "invalid": case.get("invalid"), "rc": rc, "wall_s": time.perf_counter() - t0, **case}
    row["outcome"], row["why"] = classify(case, rc, stdout, stderr, out)
    row["stderr_tail"] = stderr[-400:]
    return row


def classify(case: dict, rc, stdout: str, stderr: str, out: Path) -> tuple[str, str]:
    if "Traceback" in stderr:
        return "anything else", "traceback"
    try:
        summary = json.loads(stdout) if stdout.strip() else {}
    except json.JSONDecodeError:
        return "anything else", "stdout is not one JSON object"
    if case.get("invalid"):
        if rc == 2 and summary.get("exit_code") == 2 and "error" in summary and not (out / "test.tsv").exists():
            return "clean refusal", summary["error"][:200]
        return "anything else", f"invalid configuration ({case['invalid']}) not refused cleanly: rc {rc}"
    if rc == 2:
        return "anything else", f"valid configuration refused: {summary.get('error', stderr[-200:])}"
    marker = out / "complete.json"
    if rc in (0, 3, 4) and not marker.is_file():
        return "anything else", f"record lost: exit {rc} without a complete output folder"
    if rc in (0, 3):
        for name in ("test.tsv", "reference.tsv"):
            if _tsv_has_nan(out / name):
                return "anything else", f"NaN in {name}"
        metrics = json.loads((out / "metrics.json").read_text())
        if metrics.get("estimates_left_out"):  # a non-finite estimate kept out of the record (rthm_mj.hybrid)
            return "anything else", f"NaN estimate channels left out: {sorted(metrics['estimates_left_out'])}"
    if rc == 0:
        nulls = [p for key in ("rot_thrust", "tower_top_displacement") for p in _nulls(metrics.get(key))]
        if summary.get("status") != "completed" or nulls or "error" in metrics:
            return "anything else", f"exit 0 but status {summary.get('status')!r}, null metrics {nulls}"
        return "completed", ""
    if rc == 3:
        n = len((out / "test.tsv").read_text().splitlines()) - 1
        if not str(summary.get("status", "")).startswith("stopped") or n <= 0:
            return "anything else", f"exit 3 but status {summary.get('status')!r}, {n} rows kept"
        return "stopped safely, record kept", summary["status"][:200]
    if rc == 4:  # a runtime failure of a valid configuration, its record and reason kept
        return "anything else", f"runtime failure, record kept: {str(summary.get('status', stderr[-300:]))[:300]}"
    return "anything else", f"exit {rc}: {stderr[-300:]}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--valid", type=int, default=200, help="random valid configurations (default 200)")
    ap.add_argument("--invalid", type=int, default=20, help="random invalid configurations (default 20)")
    ap.add_argument("--seed", type=int, default=2026, help="seed of the random configurations")
    ap.add_argument("--workers", type=int, default=1, help="runs at once (each its own process)")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per run before it counts as hung")
    ap.add_argument("--out", help="folder for the runs and summary.json (default: a temporary folder)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    cases = [valid_config(rng) for _ in range(args.valid)] + [invalid_config(rng, k) for k in range(args.invalid)]
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="rthm-stress-"))
    root.mkdir(parents=True, exist_ok=True)
    env_note = {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS")}
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=max(1, args.workers)) as ex:
        rows = list(ex.map(lambda kc: run_case(kc[0], kc[1], root, args.timeout), enumerate(cases)))
    outcomes = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    summary = {
        "valid": args.valid,
        "invalid": args.invalid,
        "seed": args.seed,
        "workers": args.workers,
        "wall_s": round(time.perf_counter() - t0, 1),
        "completed": outcomes.get("completed", 0),
        "stopped safely, record kept": outcomes.get("stopped safely, record kept", 0),
        "clean refusals": outcomes.get("clean refusal", 0),
        "anything else": outcomes.get("anything else", 0),
        "records lost": sum("record lost" in r["why"] for r in rows),
        "NaN in outputs": sum("NaN" in r["why"] or "null metrics ['" in r["why"] for r in rows),
        "runtime failures, record kept": sum("runtime failure, record kept" in r["why"] for r in rows),
        "anything else, why": [f"case {r['case']}: {r['why']}" for r in rows if r["outcome"] == "anything else"],
        "stop reasons": sorted({r["why"].split(": ", 1)[-1][:60] for r in rows if r["outcome"].startswith("stopped")}),
        "median wall per run s": float(np.median([r["wall_s"] for r in rows])) if rows else None,
        "env": env_note,
        "out": str(root),
    }
    (root / "cases.json").write_text(json.dumps(rows, indent=1, default=str))
    (root / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    return 0 if summary["anything else"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
