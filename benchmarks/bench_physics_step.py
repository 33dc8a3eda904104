"""Would a larger MuJoCo step keep the results? The physics step of the test rig and its reference against J.

Issue 12 asked whether a larger physics step (half the MuJoCo calls: the rig is ~1 s of a 3.4 s LC2 run) keeps
the tower's frequency and damping and the load cases' J within 0.05 percentage points. For each ``--dt`` this
prints the tuned tower (first fore-aft frequency and damping ratio, the armature the tuning adds to keep the
highest hinge mode at omega dt <= 0.9 and the second frequency it costs, the loading hardware's highest mode
times dt) and the change of J1-J3 (thrust, tower-top displacement) of LC1-LC5 x ``--compensator`` against the
default step, with the CPU of each run.

The loading hardware's guard (``rthm_mj.tower.tune.OMEGA_DT_MAX`` = 1.0, omega dt of its highest mode) refuses
1 ms by 3 % (1027 rad/s): this benchmark lifts it to ``--omega-dt-max`` (default 2.0, the symplectic Euler
limit) for its own runs only, to measure what the step would do. Measured on 2026-12-22 (2-core AMD EPYC): at
1 ms the tuning needs 4x the armature (0.00031 -> 0.00127 kg m^2; f1 3.1500 Hz and zeta1 0.0100 kept, the second
fore-aft frequency with the rig 59.3 -> 55.8 Hz, the third 146 -> 109 Hz) and J moves by 0.02-1.11 pp (LC3
adaptive 1.11, the default preview-inverse 0.02-0.16): 12 of the 15 runs beyond the 0.05 pp the issue allows,
so the 0.5 ms step stays (the rig's MuJoCo physics, ~100 us an exchange, is a floor of the run).

    python benchmarks/bench_physics_step.py [--dt 0.0005 0.001] [--lc 1 2 3 4 5] [--compensator ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

J_KEYS = ("J1_percent", "J2_percent", "J3_percent")
OBJ = ("rot_thrust", "tower_top_displacement")


def _with_step(dt: float):
    """``virtual_test.build_tower`` with every tower built at physics step ``dt`` (restored by the caller)."""
    import rthm_mj.virtual_test as vt

    original = vt.build_tower

    def build(tower, loading=None):
        return original(tower.replace(dt_physics_s=dt), loading)

    return original, build


def tower_row(dt: float) -> dict:
    from rthm_mj.tower.build import build_tower
    from rthm_mj.tower.modal import linearise, modal_analysis, undamped_modes
    from rthm_mj.tower.params import LoadingParams, TowerParams

    tm = build_tower(TowerParams(dt_physics_s=dt), LoadingParams())
    modes = modal_analysis(tm.model)
    M, K, _ = linearise(tm.model).plane("fa")
    w_max = 2.0 * 3.141592653589793 * float(undamped_modes(M, K)[0][-1])
    return {
        "f1_tower_alone_hz": tm.tuning.f1_tuned_hz,
        "zeta1_tower_alone": tm.tuning.zeta1_tuned,
        "armature_kgm2": tm.tuning.armature_kgm2,
        "f_fa_with_rig_hz": [float(f) for f in modes.f_fa_hz[:3]],
        "rig_omega_max_dt": w_max * dt,
    }


def j_rows(dt: float, lcs, compensators) -> dict:
    import rthm_mj.virtual_test as vt
    from rthm_mj.loadcases import load_case

    original, build = _with_step(dt)
    vt.build_tower = build
    out = {}
    try:
        for lc in lcs:
            for comp in compensators:
                c0 = time.process_time()
                r = vt.run_test(load_case(lc, compensator=comp))
                row = {q: {k: r.metrics[q][k] for k in J_KEYS} for q in OBJ}
                row["status"], row["cpu_s"] = r.test.status, time.process_time() - c0
                out[f"LC{lc}/{comp}"] = row
    finally:
        vt.build_tower = original
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--dt", type=float, nargs="+", default=[0.0005, 0.001], help="physics steps (s); the first is the base"
    )
    p.add_argument("--lc", type=int, nargs="*", default=[1, 2, 3, 4, 5])
    p.add_argument("--compensator", nargs="*", default=["preview-inverse", "none", "adaptive"])
    p.add_argument("--omega-dt-max", type=float, default=2.0, help="the loading hardware's guard for these runs")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    import rthm_mj.tower.build as tb

    guard = tb.OMEGA_DT_MAX
    tb.OMEGA_DT_MAX = args.omega_dt_max
    try:
        out = {f"{dt:g}": {"tower": tower_row(dt), "runs": j_rows(dt, args.lc, args.compensator)} for dt in args.dt}
    finally:
        tb.OMEGA_DT_MAX = guard
    base = out[f"{args.dt[0]:g}"]["runs"]
    for dt in args.dt[1:]:
        runs = out[f"{dt:g}"]["runs"]
        worst = {name: max(abs(runs[name][q][k] - base[name][q][k]) for q in OBJ for k in J_KEYS) for name in runs}
        out[f"{dt:g}"]["largest_J_change_pp"] = worst
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    for dt in args.dt:
        row = out[f"{dt:g}"]
        t = row["tower"]
        cpu = sum(r["cpu_s"] for r in row["runs"].values())
        print(
            f"dt {dt * 1e3:g} ms: f1 {t['f1_tower_alone_hz']:.4f} Hz, zeta1 {t['zeta1_tower_alone']:.5f}, armature "
            f"{t['armature_kgm2']:.3g} kg m^2, with the rig f = {', '.join(f'{f:.2f}' for f in t['f_fa_with_rig_hz'])}"
            f" Hz, rig omega_max dt {t['rig_omega_max_dt']:.2f}; {len(row['runs'])} runs {cpu:.1f} s CPU"
        )
        for name, pp in row.get("largest_J_change_pp", {}).items():
            print(f"  {name:<22} largest |J change| {pp:.3f} pp (target 0.05)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
