"""Would a larger physics step for the reference tower (no loading hardware) pay? Its modes and the J it gives.

For each physics step of the reference tower (the test rig keeps 0.5 ms: its link mode needs it) this prints the
tuning's armature, f1 and zeta1 of the compiled model (linearised, and by a 40-period free decay at that step),
f2, the reference's CPU time, and how far the J1-J3 and delays of LC1-LC5 x {none, adaptive, preview-inverse}
move from those against the 0.5 ms reference (the same tests, only the reference changes).

    python benchmarks/bench_reference_step.py [--steps-ms 0.5 1 2] [--lc 1 2 3 4 5] [--duration 380] [--json]

Measured (README Performance): f1 and zeta1 stay (free decay within 1e-4 and 1e-3 relative), but the J move by
up to 0.16 percentage points at 1 ms and 0.54 at 2 ms (the issue allows 0.05), and the displacement's sync delay
by ~(dt - 0.5 ms) / 2: symplectic Euler's response to a force leads by half a step, which test and reference share
only when their steps are equal.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps-ms", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    p.add_argument("--lc", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    p.add_argument("--compensators", nargs="+", default=["none", "adaptive", "preview-inverse"])
    p.add_argument("--duration", type=float, default=None, help="full-scale seconds (default: the load case's)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)

    from rthm_mj import virtual_test as vt
    from rthm_mj.loadcases import load_case
    from rthm_mj.tower.build import build_tower
    from rthm_mj.tower.modal import free_decay, linearise, modal_analysis
    from rthm_mj.tower.params import TowerParams

    steps = [s * 1e-3 for s in args.steps_ms]
    base_step = steps[0]
    out: dict = {"steps_s": steps, "modes": {}, "reference_cpu_s": {}, "max_abs_change": {}}
    for dt in steps:
        tm = build_tower(TowerParams.design(dt_physics_s=dt))
        lin = linearise(tm.model)
        mo = modal_analysis(tm.model, lin)
        fd = free_decay(tm.model, lin=lin, periods=40)
        out["modes"][dt] = {
            "armature_kgm2": tm.tuning.armature_kgm2,
            "f1_hz": float(mo.f_fa_hz[0]),
            "zeta1": float(mo.zeta_fa[0]),
            "f2_hz": float(mo.f_fa_hz[1]),
            "free_decay_f1_hz": fd.f1_hz,
            "free_decay_zeta1": fd.zeta1,
        }

    make_tower = vt.make_tower

    def reference_tower_at(dt):
        def make(cfg, variant, with_loading):
            if with_loading:
                return make_tower(cfg, variant, with_loading)
            preset = TowerParams.design if variant == "design" else TowerParams.as_built
            return build_tower(preset(segments=cfg.segments, dt_physics_s=dt), None)

        return make

    worst = {dt: {"J_pp": 0.0, "delay_ms": 0.0, "where": None} for dt in steps[1:]}
    cpu = {dt: [] for dt in steps}
    try:
        for lc in args.lc:
            cfg0 = load_case(lc) if args.duration is None else load_case(lc, duration_full_s=args.duration)
            wind = vt.make_wind(cfg0)
            refs = {}
            for dt in steps:
                vt.make_tower = reference_tower_at(dt)
                c0 = time.process_time()
                refs[dt] = vt.run_reference(cfg0, wind)
                cpu[dt].append(time.process_time() - c0)
            vt.make_tower = make_tower
            for comp in args.compensators:
                cfg = cfg0.replace(compensator=comp)
                res = vt.run_test(cfg, wind=wind, reference=refs[base_step])
                m0 = vt.compute_metrics(res.test, refs[base_step], cfg)
                for dt in steps[1:]:
                    m = vt.compute_metrics(res.test, refs[dt], cfg)
                    for obj in ("rot_thrust", "tower_top_displacement"):
                        for k, v in m0[obj].items():
                            d = abs(m[obj][k] - v)
                            key = "delay_ms" if k.endswith("delay_ms") else "J_pp"
                            if d > worst[dt][key]:
                                worst[dt][key] = d
                                if key == "J_pp":
                                    worst[dt]["where"] = f"LC{lc} {comp} {obj} {k}"
    finally:
        vt.make_tower = make_tower
    out["reference_cpu_s"] = {dt: sum(v) / len(v) for dt, v in cpu.items()}
    out["max_abs_change"] = worst
    if args.json:
        json.dump(out, sys.stdout, indent=2, default=str)
        print()
        return 0
    print(
        f"{'step':>7} {'armature':>10} {'f1 (Hz)':>10} {'zeta1':>9} {'f1 decay':>10} {'zeta1 decay':>12} {'f2 (Hz)':>8}"
    )
    for dt, mo in out["modes"].items():
        print(
            f"{dt * 1e3:5.2f}ms {mo['armature_kgm2']:10.3e} {mo['f1_hz']:10.6f} {mo['zeta1']:9.6f} "
            f"{mo['free_decay_f1_hz']:10.6f} {mo['free_decay_zeta1']:12.6f} {mo['f2_hz']:8.2f}"
        )
    for dt in steps:
        print(f"reference CPU at {dt * 1e3:.2f} ms: {out['reference_cpu_s'][dt]:.2f} s (mean of {len(args.lc)} LCs)")
    for dt, w in worst.items():
        print(
            f"{dt * 1e3:.2f} ms vs {base_step * 1e3:.2f} ms: largest J change {w['J_pp']:.3f} percentage points "
            f"({w['where']}), largest sync-delay change {w['delay_ms']:.3f} ms (the issue allows 0.05 pp)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
