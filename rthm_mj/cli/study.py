"""``rthm study <name>``: the numerical studies of the paper. ``compensators``: Section 3 (Table 1,
Figs. 3-5). Further studies add an entry to STUDIES with their own register function."""

from __future__ import annotations

import argparse

from rthm_mj.cli._common import in_range_arg, int_in, print_json
from rthm_mj.cli.study_interlock import register_interlock
from rthm_mj.cli.study_step import register_step


def _register_compensators(sub) -> None:
    from rthm_mj.studies.compensator_settings import (  # the settings only: not the rotor nor scipy
        ALGORITHMS,
        DEFAULT_NOISE_DESIRED_N,
        DEFAULT_NOISE_MEASURED_N,
        SOURCES,
        STUDY_RANGES,
    )

    p = sub.add_parser(
        "compensators",
        help="Section 3: desired thrust -> compensator -> delayed loading system; Ec = F_a / F_e per algorithm",
        description="The paper's numerical verification study (Section 3, Table 1, Figs. 3-5), full scale: "
        "the rotor thrust of a load case through each compensator and a loading-system model; the maximum "
        "and RMS of |Ec - 1| (eq. 18) per algorithm.",
    )
    p.add_argument(
        "--lc",
        type=int,
        choices=(1, 2, 3),
        required=True,
        help="load case of Table 1: 1 = 8 m/s, 2 = 11.4 m/s, 3 = 18 m/s (no pitch control); TI 17 %%",
    )
    p.add_argument(
        "--duration",
        type=in_range_arg("--duration", STUDY_RANGES["duration_s"]),
        default=380.0,
        help="simulated time, s full scale (default 380, as the paper)",
    )
    p.add_argument(
        "--seed", type=int_in("--seed", 0), default=None, help="wind and noise seed (default: the load case number)"
    )
    p.add_argument(
        "--noise-measured",
        type=in_range_arg("--noise-measured", STUDY_RANGES["noise_measured_N"]),
        default=DEFAULT_NOISE_MEASURED_N,
        metavar="N",
        help=f"load-cell noise std, N full scale (default {DEFAULT_NOISE_MEASURED_N:g}: 1 mN at 1:90)",
    )
    p.add_argument(
        "--noise-desired",
        type=in_range_arg("--noise-desired", STUDY_RANGES["noise_desired_N"]),
        default=DEFAULT_NOISE_DESIRED_N,
        metavar="N",
        help=f"desired-force noise std, N full scale (default {DEFAULT_NOISE_DESIRED_N:g})",
    )
    p.add_argument("--no-noise", action="store_true", help="set both noise levels to 0")
    p.add_argument(
        "--loop-delay-ms",
        type=in_range_arg("--loop-delay-ms", STUDY_RANGES["loop_delay_s"].scaled(1e3)),
        default=None,
        help="loading-system delay, ms (default: the paper's 22 ms)",
    )
    p.add_argument(
        "--lag-ms",
        type=in_range_arg("--lag-ms", STUDY_RANGES["lag_s"].scaled(1e3)),
        default=0.0,
        help="optional first-order force-loop lag of the loading model, ms (default 0)",
    )
    p.add_argument(
        "--warmup",
        type=in_range_arg("--warmup", STUDY_RANGES["warmup_s"]),
        default=10.0,
        help="seconds left out of the metrics at the start (default 10)",
    )
    p.add_argument(
        "--wind-dt",
        type=in_range_arg("--wind-dt", STUDY_RANGES["wind_dt_s"]),
        default=0.05,
        help="time step of the Kaimal wind field, s (default 0.05, TurbSim-like)",
    )
    p.add_argument(
        "--source",
        choices=SOURCES,
        default="aero",
        help="desired thrust: the aero substructure (default) or a SYNTHETIC stand-in (fast tests)",
    )
    p.add_argument(
        "--algorithms",
        default=",".join(ALGORITHMS),
        help=f"comma-separated subset of {','.join(ALGORITHMS)} (default: all)",
    )
    p.add_argument(
        "--adaptive-predictor-order",
        type=int_in("--adaptive-predictor-order", 0, 3),
        default=None,
        help="degree of the desired-force extrapolation inside 'adaptive' (default: its own, 1)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="write time histories (.npz), the JSON summary and the figures (PNG) here",
    )
    from rthm_mj.viz.cli_args import add_rerun_argument

    add_rerun_argument(p)
    p.set_defaults(func=run_compensators)


def _streamer(sink, chunk: int = 2000):
    """Stream each algorithm's series to rerun as it finishes, in chunks (``send_columns``). The study is full
    scale: both timelines carry full-scale time and the forces are full-scale N."""
    from rthm_mj.result import RunRecord

    def on_algorithm(name, t, desired, run):
        applied = run["applied"]
        n = min(t.size, applied.size)
        rec = RunRecord(
            {
                "Time_[s]": t[:n],
                "TimeFull_[s]": t[:n],
                "FDes_[N]": desired[:n],
                "FCmd_[N]": run["command"][:n],
                "FMeas_[N]": applied[:n],
                "Ec_[-]": applied[:n] / desired[:n],
            },
            {"run": name, "scale": "full"},
        )
        for a in range(0, n, chunk):
            sink.chunk(name, rec, a, min(n, a + chunk))

    return on_algorithm


STUDIES = {"compensators": _register_compensators, "interlock": register_interlock, "step": register_step}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "study",
        help="numerical studies of the paper (e.g. compensators: Section 3)",
        description="Numerical studies of the paper.",
    )
    sub = p.add_subparsers(dest="study", required=True, metavar="STUDY")
    for reg in STUDIES.values():
        reg(sub)


def run_compensators(args: argparse.Namespace) -> int:
    from rthm_mj.studies.compensators import StudySettings, channels, run_study, summary, write_outputs

    algorithms = tuple(a.strip() for a in args.algorithms.split(",") if a.strip())
    settings = StudySettings(
        lc=args.lc,
        duration_s=args.duration,
        **({} if args.loop_delay_ms is None else {"loop_delay_s": args.loop_delay_ms / 1e3}),
        seed=args.seed,
        noise_measured_N=0.0 if args.no_noise else args.noise_measured,
        noise_desired_N=0.0 if args.no_noise else args.noise_desired,
        lag_s=args.lag_ms / 1e3,
        warmup_s=args.warmup,
        source=args.source,
        wind_dt_s=args.wind_dt,
        algorithms=algorithms,
        adaptive_predictor_order=args.adaptive_predictor_order,
    )
    from rthm_mj.atomic import check_output_dir

    check_output_dir(args.out)
    sink = None
    if args.rerun:
        from rthm_mj.viz.rerun_sink import sink_from_args

        sink = sink_from_args(args.rerun, bind=args.rerun_bind)
    try:
        result = run_study(settings, on_algorithm=None if sink is None else _streamer(sink))
    finally:
        if sink is not None:
            sink.close()
    report = summary(result)
    if args.out:
        from rthm_mj.viz.study_figures import plot_compensator_study

        files = write_outputs(result, args.out)
        files += plot_compensator_study(
            channels(result), lc=args.lc, out_dir=args.out, warmup_s=result.settings.warmup_s
        )
        report["files"] = [str(p) for p in files]
    if args.json:
        print_json(report)
        _serve(sink)
        return 0
    s = report["settings"]
    src = report["thrust"]["source"]
    print(
        f"Compensator study, LC{args.lc}: {s['duration_s']:g} s, dt {s['dt_s']:g} s, {s['loading_model']}, "
        f"thrust from {src.upper() if src == 'synthetic' else src}"
    )
    print(
        f"noise: load cell {s['noise_measured_N']:g} N, desired force {s['noise_desired_N']:g} N (std, full scale); "
        f"metrics after {s['warmup_s']:g} s; seed {s['seed']}"
    )
    paper = report["paper_max_abs_ec_error_percent"]
    print(f"{'algorithm':<16}{'max |Ec-1| %':>14}{'RMS %':>10}{'99.9% %':>10}{'paper max %':>13}{'noise gain':>12}")
    for name, m in report["algorithms"].items():
        pv = paper.get(name, paper.get("all"))
        pv = "" if pv is None or name in ("none", "atsc", "adaptive-paper") else f"~{pv:g}"
        if m["diverged"]:
            mx = f"diverged at {m['diverged_at_s']:.2f} s"
            print(f"{name:<16}{mx:>34}{pv:>13}")
            continue
        ng = m.get("noise_gain")
        ng = "" if ng is None else f"{ng:.3g}"
        print(
            f"{name:<16}{m['max_abs_ec_error_percent']:>14.3f}{m['rms_ec_error_percent']:>10.3f}"
            f"{m['p99_9_abs_ec_error_percent']:>10.3f}{pv:>13}{ng:>12}"
        )
    for f in report.get("files", []):
        print(f"wrote {f}")
    _serve(sink)
    return 0


def _serve(sink) -> None:
    """``--rerun serve``: keep serving the recording until SIGINT/SIGTERM."""
    if sink is not None and sink.mode == "serve":
        sink.serve_until_interrupted()
