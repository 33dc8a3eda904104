"""``rthm run``: one virtual RTHM test (test + reference) of a built-in load case or a TOML configuration."""

from __future__ import annotations

from rthm_mj.cli._common import in_range_arg, int_in, print_json
from rthm_mj.cli.oracle_beside import oracle_beside
from rthm_mj.config import COMPENSATORS, RANGES
from rthm_mj.objects import FATIGUE_QUANTITIES, SYNC_QUANTITIES


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="run a virtual RTHM test and its reference simulation",
        description="Run a virtual RTHM test of a load case (paper Table 5) against its reference simulation "
        "and print the metrics J1, J2, J3 (percent) of rotor thrust and tower-top displacement.",
    )
    add_test_source(p)
    p.add_argument(
        "--compensator", choices=COMPENSATORS, default=None, help="delay compensator (default preview-inverse)"
    )
    p.add_argument("--out", metavar="DIR", help="write time series, metrics.json and figures here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--no-oracle",
        action="store_true",
        help="skip the oracle bound (true future + exact inverse of the loading system: two more runs)",
    )
    p.add_argument(
        "--workers",
        type=int_in("--workers", 1, 64),
        default=None,
        help="processes: 2 runs the oracle bound in a second process beside the test (the same numbers); default "
        "2 where this process may use two CPUs or more and the run lasts 200 s (full scale) or more, else 1",
    )
    from rthm_mj.viz.cli_args import add_rerun_argument

    add_rerun_argument(p)
    p.set_defaults(func=run)


def add_test_source(p) -> None:
    """--lc or --config, then --duration and --seed: the test that ``build_config`` reads."""
    src = p.add_mutually_exclusive_group()
    src.add_argument("--lc", type=int_in("--lc", 1, 5), default=None, help="built-in load case 1-5 (default 2)")
    src.add_argument("--config", metavar="FILE.toml", help="load case from a TOML file")
    p.add_argument(
        "--duration",
        type=in_range_arg("--duration", RANGES["duration_full_s"]),
        default=None,
        help="full-scale seconds (default 380)",
    )
    p.add_argument("--seed", type=int_in("--seed", 0), default=None, help="wind and noise seed")


def build_config(args, compensator: bool = True):
    """The test of ``add_test_source``'s flags (and ``args.compensator`` unless ``compensator`` is false)."""
    from rthm_mj.config_load import load_config
    from rthm_mj.loadcases import DEFAULT_LC, load_case

    cfg = load_config(args.config) if args.config else load_case(args.lc or DEFAULT_LC)
    changes = {}
    if compensator and args.compensator is not None:
        changes["compensator"] = args.compensator
    if args.duration is not None:
        changes["duration_full_s"] = args.duration
    if args.seed is not None:
        changes["seed"] = args.seed
    return cfg.replace(**changes) if changes else cfg


def format_metrics(summary: dict) -> str:
    lines = [
        f"{summary['load_case']}  compensator {summary['compensator']}  status: {summary['status']}",
        f"identified loop delay {summary['loop_delay_ms']:.1f} ms (model scale)"
        if summary.get("loop_delay_ms") is not None
        else "identified loop delay: none",
        f"{'object':<24}{'J1 (%)':>9}{'J2 (%)':>9}{'J3 (%)':>9}{'delay (ms)':>12}",
    ]
    for key, label in ((q.key, q.label) for q in SYNC_QUANTITIES):
        m = summary.get(key)
        if m and "J1_percent" in m:
            lines.append(
                f"{label:<24}{m['J1_percent']:9.2f}{m['J2_percent']:9.2f}{m['J3_percent']:9.2f}{m['sync_delay_ms']:12.2f}"
            )
        elif m:
            lines.append(f"{label:<24}no metrics: {m.get('error')}")
    if summary.get("error") and not summary.get("rot_thrust"):
        lines.append(f"no metrics: {summary['error']}")
    orc = summary.get("oracle")
    if orc:
        for key, label in (("rot_thrust", "  oracle thrust"), ("tower_top_displacement", "  oracle displacement")):
            m = orc.get(key)
            if m:
                lines.append(
                    f"{label:<24}{m['J1_percent']:9.2f}{m['J2_percent']:9.2f}{m['J3_percent']:9.2f}"
                    f"{m['sync_delay_ms']:12.2f}"
                )
    tr = summary.get("tracking")
    if tr:
        lines.append(
            f"force tracking (desired -> measured, model scale): delay {tr['delay_ms']:.2f} ms, "
            f"NRMSE {tr['nrmse_percent']:.2f} %, peak error {tr['peak_error_percent']:.2f} %, "
            f"{tr['rms_error_N'] * 1e3:.2f} mN rms"
        )
    sp = summary.get("error_split")
    if sp:
        lines.append(
            "error split (share of variance): "
            + ", ".join(
                f"{k} {sp[k + '_share'] * 100:.0f} % ({sp[k + '_rms_N'] * 1e3:.2f} mN rms)"
                for k in ("prediction", "inversion", "noise")
            )
        )
    tf = summary.get("transfer", {}).get("at")
    if tf:
        lines.append(
            "tracking gain / delay at "
            + ", ".join(f"{k} {v['f_hz']:.2f} Hz: {v['gain']:.3f} / {v['delay_ms']:.1f} ms" for k, v in tf.items())
        )
    lines += format_energy_fatigue(summary)
    lines.append(f"model time {summary['model_time_s']:.2f} s, wall {summary['wall_s']:.2f} s")
    return "\n".join(lines)


def format_energy_fatigue(summary: dict) -> list[str]:
    """Energy error and damage-equivalent loads (full scale) as report lines."""
    lines = []
    e = summary.get("energy") or {}
    if "final_error_J_full" in e:
        lines.append(
            f"energy error (full scale): final {e['final_error_J_full'] / 1e3:.1f} kJ "
            f"({e['final_error_percent']:.2f} % of the reference's gross work), "
            f"max {e['max_error_J_full'] / 1e3:.1f} kJ ({e['max_error_percent']:.2f} %)"
        )
    f = summary.get("fatigue") or {}
    if "wohler_exponent" in f:
        lines.append(
            f"{'DEL, 1 Hz equiv., m = ' + format(f['wohler_exponent'], 'g'):<32}{'test':>12}{'ref':>12}{'err (%)':>9}"
        )
        for key, label in ((q.key, q.label) for q in FATIGUE_QUANTITIES):
            d = f.get(key) or {}
            if "DEL_test" in d:
                lines.append(
                    f"{label + ' (' + d['unit'] + ')':<32}{d['DEL_test']:12.1f}{d['DEL_reference']:12.1f}"
                    f"{d['DEL_error_percent']:9.2f}"
                )
    return lines


def run(args) -> int:
    """Check everything first (configuration, wind file, output folder, viewer target: exit 2), then compute.
    Whatever happens while computing, the result so far is written with ``--out`` (atomically, with its
    completion marker) and printed; the exit code follows rthm_mj.exitcodes."""
    import sys

    from rthm_mj.atomic import check_output_dir, listed_files
    from rthm_mj.errors import Interrupted
    from rthm_mj.exitcodes import INTERRUPTED, RUNTIME_FAILURE, code_for_status

    cfg = build_config(args)
    check_output_dir(args.out)
    sink = None
    if args.rerun:
        from rthm_mj.viz.rerun_sink import sink_from_args

        sink = sink_from_args(args.rerun, bind=args.rerun_bind)  # checks its target; unreachable: warns, None
    interrupted = False
    beside = oracle_beside(args, cfg)  # before the imports below: its process imports while this one does
    from rthm_mj.oracle import attach_diagnostics
    from rthm_mj.virtual_test import run_test

    try:
        try:
            result = run_test(cfg, sink=sink)
        except Interrupted as exc:
            result, interrupted = exc.partial, True
        if sink is not None:
            try:  # the recording says which metrics it holds; a viewer's trouble never loses the test
                sink.summary(result.summary())
            except Exception as exc:
                print(f"rthm run: warning: --rerun: the summary was not sent: {exc}", file=sys.stderr)
    except BaseException:
        if beside is not None:
            beside.abandon()
        raise
    finally:
        if sink is not None:
            sink.close()
    computed = None
    if beside is not None and interrupted:
        beside.abandon()
    elif beside is not None:
        computed = beside.result()
    try:  # diagnostics (oracle, tracking, error split) are extra: their failure never loses the record; after an
        # interrupt the command stops: no oracle (two more closed-loop runs) is computed then
        attach_diagnostics(result, cfg, oracle=not (args.no_oracle or interrupted), computed=computed)
    except Exception as exc:
        print(f"rthm run: warning: diagnostics not computed: {type(exc).__name__}: {exc}", file=sys.stderr)
    rc = INTERRUPTED if interrupted else code_for_status(result.status)
    figure_error = None
    # a test stopped before the start-up transient ended has a record but no metrics: its figures (which plot the
    # metrics) are left out, and it stays a safety stop (exit 3)
    no_metrics = "J1_percent" not in (result.metrics.get("rot_thrust") or {})
    if args.out:
        result.write(args.out)  # the record first: figures are extra
        if no_metrics:
            print("rthm run: no figures: the record is too short for metrics", file=sys.stderr)
    if args.out and not no_metrics:
        try:
            from rthm_mj.viz.diagnostics_figures import write_diagnostics_figures
            from rthm_mj.viz.figures import write_run_figures

            write_run_figures(result, args.out)
            write_diagnostics_figures(result, args.out)
        except Exception as exc:  # the record is written; say what is missing and fail
            figure_error = f"figures not written: {type(exc).__name__}: {exc}"
            rc = max(rc, RUNTIME_FAILURE) if rc != INTERRUPTED else rc
    summary = result.summary()
    summary["exit_code"] = rc
    if figure_error:
        summary["error"] = figure_error
    if args.json:
        print_json(summary)
    else:
        print(format_metrics(summary))
        if args.out:
            print(
                f"wrote {args.out}: {', '.join(listed_files(args.out))}"
                + ("" if figure_error or no_metrics else ", figures (PNG)")
            )
    if figure_error:
        print(f"rthm run: error: {figure_error}", file=sys.stderr)
    if rc:
        print(f"rthm run: {result.status}", file=sys.stderr)
    if sink is not None and sink.mode == "serve" and not interrupted:
        sink.serve_until_interrupted()
    return rc
