"""The `adaptive` compensator's online delay estimate (`Comp.delay_s`) over a closed-loop test, for the least-squares
estimator (``estimator="ls"``, before issue 9), the instrumental-variable one (``"iv"``, the default) and the IV with
the optional 1 Hz regression prefilter (``prefilter_hz=1``), at load-cell noise 0, the default and twice the default
(issue 9: "drifts 7.9 -> 15.8 ms against a true 11.9 ms").

    python benchmarks/bench_rls_drift.py [--lc 2] [--duration 380] [--json] [--cost] [--study] [--seeds K ...]

Prints, per estimator and noise level: the estimate (model-scale ms) at the first exchange, a quarter, half and the end
of the test, the drift end - start, the mean over the last quarter; thrust and displacement J1 / J3 (%); the RLS
guards' counters. Beside it the true delay two ways: the loop delay the identification measures (2 Hz sine,
cross-correlation) less one exchange (the compensator's tau, ``compensation/`` pairing), and the phase delay of the
rig's noise-free pulse response (``rthm_mj.oracle.true_pulse_response``) at 0.2, 1 and 2 Hz, model scale.
``--study``: the open-loop study of ``rthm study compensators`` (LC1-3, 380 s full scale, the paper's pure 22 ms
delay, default noise: a loading model that p = 2, q = 3 represents, so there the delay estimate has a true value)
with each estimator: the delay estimate at the end and max / RMS / 99.9th percentile of |Ec - 1|.
``--seeds K ...``: J1 / J3 of thrust and displacement of ``--lc`` at default noise with the least-squares and the
IV estimator, for each of these wind-and-noise seeds (is a difference between the two larger than a seed's?).
``--cost``: the median compute time per exchange of the whole test loop (us) with each estimator and with
``preview-inverse``, in this one process, three repetitions each (ratios only mean something within one call).
"""

from __future__ import annotations

import argparse

import numpy as np

from rthm_mj.loadcases import load_case
from rthm_mj.oracle import true_pulse_response
from rthm_mj.virtual_test import SCALE, make_rotor, make_wind, run_reference, run_test

QUANTITIES = ("rot_thrust", "tower_top_displacement")
#: label -> compensator_params of `adaptive`
ESTIMATORS = {
    "ls": {"estimator": "ls"},
    "iv": {"estimator": "iv"},
    "iv+lp1Hz": {"estimator": "iv", "prefilter_hz": 1.0},
}


def phase_delay_ms(h: np.ndarray, dt: float, f_hz: float) -> float:
    """Phase delay -arg H(f) / (2 pi f) of the pulse response h (exchange clock dt), ms."""
    w = 2 * np.pi * f_hz * dt
    H = np.sum(h * np.exp(-1j * w * np.arange(h.size)))
    return float(-np.angle(H) / w * dt * 1e3)


def drift_row(result) -> dict:
    d = np.asarray(result.test["Comp.delay_s"]) * 1e3
    n = d.size
    row = {
        "start_ms": float(d[0]),
        "quarter_ms": float(d[n // 4]),
        "mid_ms": float(d[n // 2]),
        "end_ms": float(d[-1]),
        "drift_ms": float(d[-1] - d[0]),
        "last_quarter_mean_ms": float(np.mean(d[3 * n // 4 :])),
        "status": result.status,
    }
    for key in QUANTITIES:
        m = result.metrics.get(key, {})
        row[key] = {j: m.get(f"{j}_percent", float("nan")) for j in ("J1", "J3")}
    for k in ("n_covariance_resets", "n_trace_clips", "n_unstable"):
        row[k] = float(result.test[f"Comp.{k}"][-1])
    return row


def study(duration: float) -> int:
    """``rthm study compensators --algorithms adaptive`` (its run_study, one algorithm) with each estimator."""
    from rthm_mj.studies import compensators as st

    for lc in (1, 2, 3):
        s = st.StudySettings(lc=lc, duration_s=duration, algorithms=("adaptive",))
        seeds = st._streams(s.effective_seed)
        clean, _ = st.desired_thrust(s.lc, s.duration_s, s.dt_s, s.effective_seed, s.source, s.wind_dt_s)
        fed = clean + np.random.default_rng(seeds["desired"]).standard_normal(clean.size) * s.noise_desired_N
        ident = st.identification_record(s, float(clean.mean()), float(clean.std()), seeds)
        for est, params in ESTIMATORS.items():
            r = st.run_one("adaptive", s, fed, clean, ident, seeds, **params)
            m = st.ec_metrics(r["applied"], clean, int(round(s.warmup_s / s.dt_s)))
            print(
                f"study LC{lc} {est:>8}: delay estimate at the end {r['estimates']['delay_s'] * 1e3:6.2f} ms "
                f"(true {s.loop_delay_s * 1e3:.1f}) | |Ec - 1| max / RMS / p99.9 {m['max_abs_ec_error_percent']:.2f} / "
                f"{m['rms_ec_error_percent']:.3f} / {m['p99_9_abs_ec_error_percent']:.2f} %",
                flush=True,
            )
    return 0


def seeds(lc: int, duration: float, seed_list) -> int:
    for seed in seed_list:
        base = load_case(lc, duration_full_s=duration, compensator="adaptive", seed=seed)
        wind = make_wind(base)
        reference = run_reference(base, wind)
        parts = []
        for est in ("ls", "iv"):
            m = run_test(base.replace(compensator_params=ESTIMATORS[est]), reference=reference, wind=wind).metrics
            js = "/".join(f"{m[k][j]:.3f}" for k in QUANTITIES for j in ("J1_percent", "J3_percent"))
            parts.append(f"{est} {js}")
        print(f"{base.name} seed {seed}, thrust J1/J3/disp J1/J3 (%): " + " | ".join(parts), flush=True)
    return 0


def cost(lc: int, duration: float) -> int:
    base = load_case(lc, duration_full_s=duration, compensator="adaptive")
    wind = make_wind(base)
    reference = run_reference(base, wind)
    runs = {k: base.replace(compensator_params=v) for k, v in ESTIMATORS.items()}
    runs["preview-inverse"] = base.replace(compensator="preview-inverse")
    us: dict = {k: [] for k in runs}
    for _ in range(3):  # interleaved: a load change on the shared machine hits every variant alike
        for k, cfg in runs.items():
            r = run_test(cfg, reference=reference, wind=wind)
            us[k].append(float(np.median(r.test["StepWall_[s]"]) * 1e6))
    med = {k: float(np.median(v)) for k, v in us.items()}
    print(
        f"median us per exchange ({base.name}, {duration:g} s, 3 runs each): "
        + ", ".join(f"{k} {v:.0f}" for k, v in med.items())
        + f"; iv / ls {med['iv'] / med['ls']:.2f}, preview-inverse / iv {med['preview-inverse'] / med['iv']:.2f},"
        f" preview-inverse / ls {med['preview-inverse'] / med['ls']:.2f}"
    )
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lc", type=int, default=2)
    ap.add_argument("--duration", type=float, default=380.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cost", action="store_true", help="only the cost per exchange of each estimator")
    ap.add_argument("--study", action="store_true", help="only the open-loop study (LC1-3) with each estimator")
    ap.add_argument("--seeds", type=int, nargs="+", help="only J1 / J3 with ls and iv for these seeds")
    args = ap.parse_args(argv)
    if args.seeds:
        return seeds(args.lc, args.duration, args.seeds)
    if args.study:
        return study(args.duration)
    if args.cost:
        return cost(args.lc, args.duration)
    base = load_case(args.lc, duration_full_s=args.duration, compensator="adaptive")
    wind = make_wind(base)
    reference = run_reference(base, wind)
    f0 = make_rotor(base, wind).initial_thrust_N / SCALE.factor("force")
    h = true_pulse_response(base, f0)
    out: dict = {
        "load_case": base.name,
        "duration_full_s": args.duration,
        "rig_phase_delay_ms": {f"{f:g}Hz": phase_delay_ms(h, base.dt_exchange_s, f) for f in (0.2, 1.0, 2.0)},
        "runs": {},
    }
    noise0 = base.force_noise_N
    for label, noise in (("0", 0.0), ("default", noise0), ("2x", 2 * noise0)):
        for est, params in ESTIMATORS.items():
            cfg = base.replace(force_noise_N=noise, compensator_params=params)
            r = run_test(cfg, reference=reference, wind=wind)
            out["identified_tau_ms"] = r.identification["compensator_tau_ms"]
            out["loop_delay_ms"] = r.identification["loop_delay_ms"]
            row = drift_row(r) | {"force_noise_N": noise, "estimator": est}
            out["runs"][f"{est}/noise={label}"] = row
            if not args.json:
                th, dp = row["rot_thrust"], row["tower_top_displacement"]
                print(
                    f"{est:>8} noise {label:>7} ({noise * 1e3:.0f} mN): delay start {row['start_ms']:6.2f} "
                    f"1/4 {row['quarter_ms']:6.2f} mid {row['mid_ms']:6.2f} end {row['end_ms']:6.2f} "
                    f"drift {row['drift_ms']:+6.2f} last-1/4 mean {row['last_quarter_mean_ms']:6.2f} ms | "
                    f"thrust J1/J3 {th['J1']:.2f}/{th['J3']:.3f} disp J1/J3 {dp['J1']:.2f}/{dp['J3']:.3f} | "
                    f"resets {row['n_covariance_resets']:.0f} clips {row['n_trace_clips']:.0f} "
                    f"NPZ {row['n_unstable']:.0f} | {row['status'][:30]}",
                    flush=True,
                )
    if args.json:
        from rthm_mj.jsonio import dumps

        print(dumps(out))
    else:
        pd = out["rig_phase_delay_ms"]
        print(
            f"true delay: loop delay {out['loop_delay_ms']:.2f} ms - one exchange = tau {out['identified_tau_ms']:.2f}"
            f" ms (identification); rig's noise-free pulse response, phase delay "
            + ", ".join(f"{v:.2f} ms at {k}" for k, v in pd.items())
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
