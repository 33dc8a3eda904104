"""The paper's Tables 6-7: LC1-LC5 x {no compensation, adaptive}, J1-J3 of thrust and tower-top displacement, with
the rows of ``preview-inverse`` (the default compensator) and the oracle bound of the same runs (``rthm_mj.oracle``).

One task per load case: its wind and reference are computed once and shared by its compensators
(``shared_reference``); with ``workers > 1`` the load cases run in parallel processes (spawn, as the sweep).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from rthm_mj.compensation.registry import NEEDS_BROADBAND
from rthm_mj.errors import ConfigError
from rthm_mj.loadcases import TABLE5, load_case
from rthm_mj.objects import SYNC_QUANTITIES
from rthm_mj.oracle import attach_diagnostics
from rthm_mj.paper_values import PAPER_TABLES_6_7
from rthm_mj.shared_reference import ReferenceStore

OBJECTS = tuple((q.key, q.label) for q in SYNC_QUANTITIES)
STRATEGIES = (("none", "Test"), ("adaptive", "Test-Adaptive"), ("preview-inverse", "Test-PrevInv"))
ORACLE = ("oracle", "Oracle bound")


def table_load_case(task: dict) -> tuple[int, dict, list[str], int]:
    """One load case: (lc, {compensator: summary}, progress messages, references simulated). With
    ``task['write']`` (a top-level callable ``write(lc, {compensator: result}, out_dir)``, e.g. the CLI's files
    and figures) the load case's runs are written under ``task['out']``."""
    lc, duration = task["lc"], task["duration"]
    base = load_case(lc) if duration is None else load_case(lc, duration_full_s=duration)
    # one wind, reference and identification (with the PRBS record preview-inverse takes) for all compensators
    store = ReferenceStore(max_items=1, broadband=any(c in NEEDS_BROADBAND for c, _ in STRATEGIES))
    rows, msgs, results = {}, [], {}
    for comp, _ in STRATEGIES:
        cfg = base.replace(compensator=comp)
        res = results[comp] = store.run_test(cfg)
        if comp == "preview-inverse":  # the oracle bound of the same rig, wind, seed and noise
            attach_diagnostics(res, cfg)
            rows["oracle"] = {**res.metrics["oracle"], "status": res.metrics["oracle"]["status"]}
        rows[comp] = res.summary()
        msgs.append(f"LC{lc} {comp}: done in {res.wall_s:.1f} s")
    if task.get("write") is not None:
        task["write"](lc, results, Path(task["out"]))
    return lc, rows, msgs, store.computed


def compute_table(duration=None, lcs=None, out=None, progress=None, workers: int = 1, write=None) -> dict:
    """{lc: {compensator: summary}} for the requested load cases (one shared reference per load case).

    ``workers``: load cases run in that many processes; ``write(lc, results, out)``: see ``table_load_case``."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 64:
        raise ConfigError(f"workers must be an integer in [1, 64], got {workers!r}")
    out = None if out is None else str(out)
    tasks = [
        {"lc": lc, "duration": duration, "out": out, "write": write if out else None} for lc in lcs or sorted(TABLE5)
    ]
    rows = {}
    if workers == 1 or len(tasks) == 1:
        results = map(table_load_case, tasks)
    else:
        ex = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=get_context("spawn"))
        results = ex.map(table_load_case, tasks)
    try:
        for lc, by_comp, msgs, _ in results:
            rows[lc] = by_comp
            for m in msgs:
                if progress:
                    progress(m)
    finally:
        if workers > 1 and len(tasks) > 1:
            ex.shutdown(cancel_futures=True)
    return {lc: rows[lc] for lc in (t["lc"] for t in tasks)}


def format_table(rows: dict) -> str:
    head = f"{'Object':<24}{'LC':>3}  {'Strategy':<14}" + "".join(
        f"{j + ' ours':>10}{j + ' paper':>11}" for j in ("J1", "J2", "J3")
    )
    lines = [
        "Performance indicators (%) of the virtual RTHM test vs its reference (paper Tables 6-7)",
        head,
        "-" * len(head),
    ]
    for key, label in OBJECTS:
        for lc, by_comp in rows.items():
            for comp, strat in (*STRATEGIES, ORACLE):
                s = by_comp.get(comp)
                if s is None:
                    continue
                m = s.get(key, {})
                paper = PAPER_TABLES_6_7.get((lc, key, comp), (float("nan"),) * 3)  # none for the new rows
                vals = "".join(
                    f"{m.get(j + '_percent', float('nan')):10.2f}{p:11.2f}"
                    for j, p in zip(("J1", "J2", "J3"), paper, strict=True)
                )
                status = "" if s["status"] == "completed" else f"  [{s['status']}]"
                lines.append(f"{label:<24}{lc:>3}  {strat:<14}{vals}{status}")
    return "\n".join(lines + [""] + format_fatigue_table(rows))


def format_fatigue_table(rows: dict) -> list[str]:
    """Damage-equivalent loads (1 Hz equivalent, full scale) test vs reference and the energy error."""
    head = f"{'LC':>3}  {'Strategy':<14}{'thrust DEL test/ref (kN)':>26}{'err %':>8}"
    head += f"{'base DEL test/ref (MN m)':>27}{'err %':>8}{'energy err %':>14}"
    lines = ["Damage-equivalent loads (rainflow, 1 Hz equivalent) and energy error, test vs reference", head]
    lines.append("-" * len(head))
    for lc, by_comp in rows.items():
        for comp, strat in STRATEGIES:
            s = by_comp[comp]
            f, e = s.get("fatigue") or {}, s.get("energy") or {}
            th, bm = f.get("rot_thrust") or {}, f.get("tower_base_moment") or {}
            nan = float("nan")
            lines.append(
                f"{lc:>3}  {strat:<14}{th.get('DEL_test', nan):15.1f} /{th.get('DEL_reference', nan):9.1f}"
                f"{th.get('DEL_error_percent', nan):8.2f}"
                f"{bm.get('DEL_test', nan) / 1e3:16.2f} /{bm.get('DEL_reference', nan) / 1e3:9.2f}"
                f"{bm.get('DEL_error_percent', nan):8.2f}{e.get('final_error_percent', nan):14.2f}"
            )
    if rows:
        m = next(iter(next(iter(rows.values())).values())).get("fatigue", {}).get("wohler_exponent")
        lines.append(f"Woehler exponent m = {m}; energy error: final, in % of the reference's gross work")
    return lines
