"""``rthm lab run`` and ``rthm lab emulate``: a hybrid test whose rig sits behind the UDP lab link, and the MuJoCo
rig behind that link (``docs/lab_protocol.md``).

Exit codes of ``rthm lab run``: 0 completed, 2 bad input, 3 stopped by a safety or link limit (the record is
kept), 4 the link could not be used (the rig did not answer), 130 interrupted (the command is ramped down first).
"""

from __future__ import annotations

import sys

from rthm_mj.cli._common import float_in, int_in, print_json
from rthm_mj.config import COMPENSATORS

DEFAULT_RIG_PORT = 47015


def register(sub) -> None:
    p = sub.add_parser(
        "lab",
        help="run a hybrid test against a rig over the UDP lab link, or emulate the rig",
        description="The lab link (docs/lab_protocol.md): `rthm lab run` is the numerical side of a hybrid test "
        "whose rig is reached over UDP; `rthm lab emulate` serves the MuJoCo rig behind the same protocol.",
    )
    lab = p.add_subparsers(dest="lab_command", required=True, metavar="LAB_COMMAND")
    _register_run(lab)
    _register_emulate(lab)


def _source_args(p) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--lc", type=int_in("--lc", 1, 5), default=None, help="built-in load case 1-5 (default 2)")
    src.add_argument("--config", metavar="FILE.toml", help="load case from a TOML file")
    p.add_argument("--seed", type=int_in("--seed", 0), default=None, help="wind and noise seed")
    p.add_argument("--allow-remote", action="store_true", help="allow a non-loopback --listen / --rig address")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _register_run(lab) -> None:
    p = lab.add_parser(
        "run",
        help="the numerical side of a hybrid test over the lab link",
        description="Identification and test over the lab link, paced on the exchange clock; the reference "
        "simulation in-process; the same record, metrics, figures and rerun streaming as `rthm run`, plus the "
        "link's counts and timing. Exit 0 completed, 3 stopped by a safety or link limit, 4 no link.",
    )
    p.add_argument("--rig", required=True, metavar="HOST:PORT", help="the rig's address")
    p.add_argument(
        "--listen", default="127.0.0.1:0", metavar="HOST:PORT", help="bind here (default 127.0.0.1, any port)"
    )
    _source_args(p)
    p.add_argument("--compensator", choices=COMPENSATORS, default=None, help="delay compensator (default adaptive)")
    p.add_argument(
        "--duration", type=float_in("--duration", 1.0, 36000.0), default=None, help="full-scale seconds (default 380)"
    )
    p.add_argument("--out", metavar="DIR", help="write time series, metrics.json and figures here")
    g = p.add_argument_group("link limits (model-scale seconds)")
    g.add_argument("--timeout", type=float_in("--timeout", 0.0, 60.0, lo_open=True), default=0.1, help="silent rig")
    g.add_argument(
        "--late-window",
        type=float_in("--late-window", 0.0, 1.0, lo_open=True, hi_open=True),
        default=0.5,
        help="wait this fraction of a period past a sample's expected arrival, then hold the last (default 0.5)",
    )
    g.add_argument(
        "--max-held", type=float_in("--max-held", 0.0, 100.0), default=10.0, help="percent of held exchanges"
    )
    g.add_argument("--max-overruns", type=int_in("--max-overruns", 1), default=10, help="overruns in a row")
    g.add_argument("--ramp", type=float_in("--ramp", 0.0, 60.0), default=0.3, help="ramp-down time at the end")
    g.add_argument("--start-timeout", type=float_in("--start-timeout", 0.0, 600.0, lo_open=True), default=5.0)
    from rthm_mj.viz.cli_args import add_rerun_argument

    add_rerun_argument(p)
    p.set_defaults(func=lab_run)


def _register_emulate(lab) -> None:
    p = lab.add_parser(
        "emulate",
        help="serve the MuJoCo rig (tower + loading system) behind the lab link, in real time",
        description="The rig emulator: the physical substructure of the load case (tower, loading system, "
        "sensors and their noise) behind the lab protocol, paced in real time, with seeded fault injection.",
    )
    p.add_argument(
        "--listen",
        default=f"127.0.0.1:{DEFAULT_RIG_PORT}",
        metavar="HOST:PORT",
        help=f"bind here (default 127.0.0.1:{DEFAULT_RIG_PORT}; port 0 picks one, printed first)",
    )
    _source_args(p)
    f = p.add_argument_group("fault injection (probability per datagram, seeded)")
    for name, what in (
        ("drop", "drop a datagram sent or received"),
        ("delay", "send a sample --delay-ms late"),
        ("duplicate", "send a sample twice"),
        ("reorder", "send a sample after the next one"),
    ):
        f.add_argument(f"--{name}", type=float_in(f"--{name}", 0.0, 1.0), default=0.0, help=what)
    f.add_argument("--delay-ms", type=float_in("--delay-ms", 0.0, 10000.0), default=15.0)
    f.add_argument("--fault-seed", type=int_in("--fault-seed", 0), default=0)
    p.add_argument("--watchdog", type=float_in("--watchdog", 0.0, 60.0, lo_open=True), default=0.5)
    p.add_argument("--once", action="store_true", help="exit after the first segment ended by a stop")
    p.add_argument(
        "--max-runtime",
        type=float_in("--max-runtime", 0.0, 86400.0, lo_open=True),
        default=3600.0,
        help="exit after this many seconds (default 3600)",
    )
    p.set_defaults(func=lab_emulate)


def _config(args):
    from rthm_mj.cli.run import build_config

    if not hasattr(args, "compensator"):
        args.compensator = None
    if not hasattr(args, "duration"):
        args.duration = None
    return build_config(args)


def lab_run(args) -> int:
    from rthm_mj.atomic import check_output_dir
    from rthm_mj.cli.run import format_metrics
    from rthm_mj.errors import RunFailedError
    from rthm_mj.exitcodes import code_for_status
    from rthm_mj.lab.client import LabRig, LinkError, LinkLimits
    from rthm_mj.lab.net import parse_address
    from rthm_mj.lab.session import run_lab_test

    cfg = _config(args)
    rig_addr = parse_address(args.rig, "--rig")
    listen = parse_address(args.listen, "--listen", allow_port_zero=True)
    check_output_dir(args.out)  # before the test (rthm_mj.exitcodes: bad input, exit 2)
    limits = LinkLimits(
        timeout_s=args.timeout,
        late_window=args.late_window,
        max_held_percent=args.max_held,
        max_overruns=args.max_overruns,
        ramp_s=args.ramp,
        start_timeout_s=args.start_timeout,
    )
    sink = None
    if args.rerun:
        from rthm_mj.viz.rerun_sink import sink_from_args

        sink = sink_from_args(args.rerun)
    try:
        with LabRig(rig_addr, cfg.dt_exchange_s, listen=listen, limits=limits, allow_remote=args.allow_remote) as rig:
            result = run_lab_test(cfg, rig, sink=sink)
    except LinkError as exc:
        raise RunFailedError(f"lab link: {exc}") from exc
    finally:
        if sink is not None:
            sink.close()
    if args.out:
        result.write(args.out)
        if result.test.n and result.reference.n:
            from rthm_mj.viz.figures import write_run_figures

            write_run_figures(result, args.out)
    summary = result.summary()
    for w in result.link.get("warnings", []):
        print(f"rthm lab run: warning: {w}", file=sys.stderr)
    if args.json:
        print_json(summary)
    else:
        if result.test.n and "rot_thrust" in summary:
            print(format_metrics(summary))
        else:
            print(f"{summary['load_case']}  status: {summary['status']}")
        print(format_link(result.link))
        if args.out:
            what = "test and reference records, link.tsv, metrics.json" + (", figures" if result.test.n else "")
            print(f"wrote {args.out}: {what}")
    return code_for_status(result.status)  # 0, 3 safety stop, 4 failure (rthm_mj.exitcodes)


def format_link(link: dict) -> str:
    def ms(v):
        return "-" if v is None else f"{v:.2f}"

    return "\n".join(
        [
            f"link: {link['exchanges']} exchanges in {link['segments']} segments; held {link['held']}, "
            f"lost {link['lost']}, late {link['late']}, duplicate {link['duplicate']}, reordered "
            f"{link['reordered']}, malformed {link['malformed']}, wrong version {link['wrong_version']}, "
            f"foreign {link['foreign']}, rig held command {link['rig_cmd_held']}, overruns {link['overruns']}",
            f"period jitter (ms): median {ms(link['jitter_median_ms'])}, p99 {ms(link['jitter_p99_ms'])}, "
            f"max {ms(link['jitter_max_ms'])}; round trip (ms): median {ms(link['rtt']['median_ms'])}, "
            f"p99 {ms(link['rtt']['p99_ms'])}; command -> measurement (ms): median "
            f"{ms(link['latency']['median_ms'])}",
        ]
    )


def lab_emulate(args) -> int:
    from rthm_mj.lab.emulator import Faults, RigEmulator
    from rthm_mj.lab.net import parse_address
    from rthm_mj.virtual_test import make_physical, make_tower

    cfg = _config(args)
    listen = parse_address(args.listen, "--listen", allow_port_zero=True)
    faults = Faults(
        drop=args.drop,
        delay=args.delay,
        delay_s=args.delay_ms / 1e3,
        duplicate=args.duplicate,
        reorder=args.reorder,
        seed=args.fault_seed,
    )
    phys = make_physical(cfg, make_tower(cfg, cfg.tower, with_loading=True), noisy=True)

    def log(text: str) -> None:
        print(f"rthm lab emulate: {text}", file=sys.stderr, flush=True)

    emu = RigEmulator(phys, listen, faults=faults, watchdog_s=args.watchdog, allow_remote=args.allow_remote, log=log)
    host, port = emu.address
    # first line on stderr (stdout stays one JSON object with --json): tests and scripts read the port here
    print(f"rthm lab emulate: listening on {host}:{port} ({cfg.name}, dt {cfg.dt_exchange_s:g} s)", file=sys.stderr)
    sys.stderr.flush()
    try:
        report = emu.serve(max_runtime_s=args.max_runtime, once=args.once)
    except KeyboardInterrupt:
        report = emu.report()
    finally:
        emu.close()
    if args.json:
        print_json(report)
    else:
        print(
            f"rthm lab emulate: {report['starts']} segments, {report['ticks']} ticks, {report['overruns']} overruns, "
            f"tick jitter p99 {report['jitter_p99_ms'] or 0:.2f} ms; commands {report['commands']}, held "
            f"{report['cmd_held']}; injected: dropped {report['dropped_in']} in / {report['dropped_out']} out, "
            f"delayed {report['delayed']}, duplicated {report['duplicated']}, reordered {report['reordered']}"
        )
    return 0
