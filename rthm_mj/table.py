"""The paper's Tables 6-7: LC1-LC5 x {no compensation, adaptive}, J1-J3 of thrust and tower-top displacement, with
the rows of ``preview-inverse`` (the default compensator) and the oracle bound of the same runs (``rthm_mj.oracle``;
``oracle=False`` leaves it out).

Each load case is a few tasks (``rthm_mj.task_graph``): one ``prepare`` (its wind, its reference and the test
rig's identification with the PRBS record, computed once and shared by its compensators, as
``shared_reference.ReferenceStore`` shares them), one test per compensator, the oracle after the preview-inverse
test (whose row it joins; it starts from the reference's desired force) and, with ``write``, the writing of its
runs. With
``workers > 1`` the tasks of all load cases run on that many processes (this one included), longest remaining
chain first, so every worker is busy to the end; the wind field reaches the tests through a memory-mapped file
(``task_graph.Stash``). Every number is the same as when the tasks run one after another in one process.
"""

from __future__ import annotations

from pathlib import Path

from rthm_mj.compensation.registry import NEEDS_BROADBAND
from rthm_mj.errors import ConfigError
from rthm_mj.loadcases import TABLE5, load_case
from rthm_mj.objects import SYNC_QUANTITIES
from rthm_mj.oracle import attach_oracle, tracking_diagnostics
from rthm_mj.paper_values import PAPER_TABLES_6_7
from rthm_mj.shared_reference import narrowband
from rthm_mj.table_rows import ORACLE, ORACLE_OF, STRATEGIES
from rthm_mj.task_graph import Stash, Task, run_graph
from rthm_mj.virtual_test import identify_test_rig, make_wind, run_reference, run_test

OBJECTS = tuple((q.key, q.label) for q in SYNC_QUANTITIES)

#: Estimated CPU seconds of each task (LC2, 380 s; the order of the tasks on the workers only reads their ratios).
COST_S = {"prepare": 2.3, "none": 1.25, "adaptive": 1.9, "preview-inverse": 2.2, "oracle": 3.0, "write": 1.5}


def _config(lc: int, duration, compensator: str):
    base = load_case(lc) if duration is None else load_case(lc, duration_full_s=duration)
    return base.replace(compensator=compensator)


def _prepare(lc: int, duration, stash: Stash) -> tuple:
    """The load case's wind (into ``stash``), reference record and identification (with the PRBS record)."""
    cfg = _config(lc, duration, STRATEGIES[0][0])
    wind = make_wind(cfg)
    reference = run_reference(cfg, wind)
    ident = identify_test_rig(cfg, wind, broadband=True)
    stash.put(f"wind-LC{lc}", wind)
    return reference, ident


def _test(lc: int, duration, comp: str, stash: Stash, prepared: tuple):
    """One compensator's test on the shared wind, reference and identification (the PRBS record only for a
    compensator that takes it, as ``ReferenceStore.identification``); the result without its wind."""
    reference, ident = prepared
    cfg = _config(lc, duration, comp)
    res = run_test(
        cfg,
        reference=reference,
        wind=stash.get(f"wind-LC{lc}"),
        identification=ident if comp in NEEDS_BROADBAND else narrowband(ident),
    )
    if comp == ORACLE_OF:  # the diagnostics that read the compensator, where it is
        res.metrics.update(tracking_diagnostics(res, cfg))
    res.parts.pop("wind", None)
    return res


def _oracle(lc: int, duration, stash: Stash, result):
    """``result`` (the preview-inverse test) with its oracle bound attached."""
    attach_oracle(result, _config(lc, duration, ORACLE_OF), wind=stash.get(f"wind-LC{lc}"))
    return result


def _write(lc: int, out: str, write, *results) -> None:
    write(lc, dict(zip((c for c, _ in STRATEGIES), results, strict=True)), Path(out))


def load_case_tasks(lc: int, duration, stash: Stash, out, write, oracle: bool = True) -> list[Task]:
    """The tasks of one load case in a topological order (prepare, the tests, the oracle unless ``oracle`` is
    false, the writing)."""
    tasks = [Task(("prepare", lc), _prepare, (lc, duration, stash), cost=COST_S["prepare"])]
    for comp, _ in STRATEGIES:
        cost = COST_S.get(comp, COST_S["none"])
        tasks.append(Task(("test", lc, comp), _test, (lc, duration, comp, stash), (("prepare", lc),), cost))
    if oracle:
        after = (("test", lc, ORACLE_OF),)
        tasks.append(Task(("oracle", lc), _oracle, (lc, duration, stash), after, COST_S["oracle"]))
    if write is not None and out is not None:
        deps = tuple(("oracle", lc) if c == ORACLE_OF and oracle else ("test", lc, c) for c, _ in STRATEGIES)
        tasks.append(Task(("write", lc), _write, (lc, str(out), write), deps, COST_S["write"]))
    return tasks


class _Rows:
    """The table's rows and progress messages, from the tasks' results as they come."""

    def __init__(self, progress=None, oracle: bool = True):
        self.oracle = oracle  # whether the preview-inverse row waits for its oracle
        self.rows: dict = {}
        self.msgs: list[str] = []
        self.progress = progress
        self.references = 0

    def __call__(self, key, value) -> None:
        kind, lc = key[:2]
        if kind == "prepare":
            self.references += 1
        if kind not in ("test", "oracle") or (self.oracle and key[2:] == (ORACLE_OF,)):  # it waits for its oracle
            return
        by_comp = self.rows.setdefault(lc, {})
        comp = ORACLE_OF if kind == "oracle" else key[2]
        if kind == "oracle":
            by_comp["oracle"] = {**value.metrics["oracle"], "status": value.metrics["oracle"]["status"]}
        by_comp[comp] = value.summary()
        msg = f"LC{lc} {comp}: done in {value.wall_s:.1f} s"
        self.msgs.append(msg)
        if self.progress:
            self.progress(msg)

    def of(self, lc: int) -> dict:
        """One load case's rows in the table's order (the oracle's, where it ran, before the preview-inverse row)."""
        by_comp = self.rows[lc]
        keys = [c for c, _ in STRATEGIES]
        if self.oracle:
            keys.insert(keys.index(ORACLE_OF), "oracle")
        return {k: by_comp[k] for k in keys}


def table_load_case(task: dict) -> tuple[int, dict, list[str], int]:
    """One load case in this process: (lc, {compensator: summary}, progress messages, references simulated).
    With ``task['write']`` (a top-level callable ``write(lc, {compensator: result}, out_dir)``, e.g. the CLI's
    files and figures) the load case's runs are written under ``task['out']``."""
    lc = task["lc"]
    oracle = task.get("oracle", True)
    rows = _Rows(task.get("progress"), oracle)
    stash = Stash(shared=False)
    try:
        tasks = load_case_tasks(lc, task["duration"], stash, task.get("out"), task.get("write"), oracle)
        run_graph(tasks, 1, rows)
    finally:
        stash.close()
    return lc, rows.of(lc), rows.msgs, rows.references


def compute_table(
    duration=None, lcs=None, out=None, progress=None, workers: int = 1, write=None, oracle: bool = True, pool=None
) -> dict:
    """{lc: {compensator: summary}} for the requested load cases (one shared reference per load case).

    ``workers``: the tasks of all load cases run on that many processes, this one included (1: each load case in
    turn, here); ``pool``: the spawned ones, started earlier (``task_graph.start_pool(workers, ("rthm_mj.table",))``:
    the CLI starts them before it imports this module), shut down when the table is done;
    ``write(lc, results, out)``: see ``table_load_case``;
    ``oracle=False``: without the oracle bound (~30 % of the table's CPU; every other number the same)."""
    try:
        return _compute_table(duration, lcs, out, progress, workers, write, oracle, pool)
    finally:  # run_graph shuts a pool down when it ends; this covers a refusal before it (a no-op after it)
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


def _compute_table(duration, lcs, out, progress, workers, write, oracle, pool) -> dict:
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 64:
        raise ConfigError(f"workers must be an integer in [1, 64], got {workers!r}")
    if not isinstance(oracle, bool):
        raise ConfigError(f"oracle must be true or false, got {oracle!r}")
    out = None if out is None else str(out)
    lcs = list(lcs or sorted(TABLE5))
    if workers == 1:
        done = {}
        for lc in lcs:
            task = {"lc": lc, "duration": duration, "out": out, "write": write, "progress": progress, "oracle": oracle}
            done[lc] = table_load_case(task)[1]
        return done
    rows = _Rows(progress, oracle)
    stash = Stash(shared=True)
    try:
        tasks = [t for lc in lcs for t in load_case_tasks(lc, duration, stash, out, write, oracle)]
        run_graph(tasks, workers, rows, pool=pool)
    finally:
        stash.close()
    return {lc: rows.of(lc) for lc in lcs}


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
