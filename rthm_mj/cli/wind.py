"""``rthm wind``: generate an IEC Kaimal turbulent wind file (.bts), or describe an existing one."""

from __future__ import annotations

import argparse

from rthm_mj.cli._common import float_in, int_in, print_json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "wind",
        help="generate an IEC 61400-1 Kaimal turbulent wind field (.bts), or show a .bts file's statistics",
        description=(
            "Generate a full-field IEC 61400-1 Ed.3 Kaimal turbulent wind (full scale) on a y-z grid centred "
            "at the hub and write it as a TurbSim .bts file (the format OpenFAST InflowWind reads), printing "
            "its hub-point statistics; or, with --info, print an existing .bts file's grid, time step, "
            "duration and hub-point statistics."
        ),
    )
    p.add_argument("--info", metavar="FILE.bts", help="describe an existing .bts file instead of generating")
    p.add_argument(
        "--mean",
        type=float_in("--mean", 0.0, 100.0, lo_open=True),
        metavar="U",
        help="mean hub-height wind speed, m/s, in (0, 100]",
    )
    p.add_argument(
        "--ti",
        type=float_in("--ti", 0.0, 100.0, lo_open=True),
        metavar="PCT",
        help="turbulence intensity sigma_u / U in percent, in (0, 100]",
    )
    p.add_argument(
        "--duration",
        type=float_in("--duration", 0.0, 36000.0, lo_open=True),
        metavar="S",
        help="record length, s (a whole number of time steps), in (0, 36000]",
    )
    p.add_argument("--seed", type=int_in("--seed", 0, 2**63 - 1), metavar="N", help="random seed, integer >= 0")
    p.add_argument("--out", metavar="FILE.bts", help="output .bts file")
    p.add_argument(
        "--dt",
        type=float_in("--dt", 0.0, 10.0, lo_open=True),
        default=0.05,
        metavar="S",
        help="time step, s (default 0.05, TurbSim's usual)",
    )
    p.add_argument(
        "--ny", type=int_in("--ny", 3, 101), default=13, metavar="N", help="lateral grid points, odd (default 13)"
    )
    p.add_argument(
        "--nz", type=int_in("--nz", 3, 101), default=13, metavar="N", help="vertical grid points, odd (default 13)"
    )
    p.add_argument(
        "--shear",
        type=float_in("--shear", -1.0, 1.0),
        default=0.2,
        metavar="A",
        help="power-law shear exponent (default 0.2, IEC normal wind profile)",
    )
    p.add_argument(
        "--hub-height",
        type=float_in("--hub-height", 0.0, 1000.0, lo_open=True),
        default=90.0,
        metavar="M",
        help="hub height, m (default 90, NREL 5 MW)",
    )
    p.add_argument(
        "--grid-width",
        type=float_in("--grid-width", 0.0, 2000.0, lo_open=True),
        default=145.0,
        metavar="M",
        help="grid width, m (default 145)",
    )
    p.add_argument(
        "--grid-height",
        type=float_in("--grid-height", 0.0, 2000.0, lo_open=True),
        default=145.0,
        metavar="M",
        help="grid height, m (default 145)",
    )
    p.add_argument(
        "--rotor-diameter",
        type=float_in("--rotor-diameter", 0.0, 1000.0),
        default=126.0,
        metavar="M",
        help="rotor the grid must cover, m (default 126, NREL 5 MW)",
    )
    p.add_argument(
        "--scaling",
        choices=("hub", "none"),
        default="hub",
        help="hub: scale so the hub point's std is exactly the requested TI (TurbSim ScaleIEC=1, "
        "default); none: no scaling (ScaleIEC=0)",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=run)


def _summary(field, path: str) -> dict:
    stats = field.hub_stats()
    return {
        "file": path,
        "mean_mps": stats["mean_mps"],
        "ti_percent": stats["ti_percent"],
        "std_mps": stats["std_mps"],
        "sigma_v_over_u": stats["sigma_v_over_u"],
        "sigma_w_over_u": stats["sigma_w_over_u"],
        "dt_s": field.dt_s,
        "duration_s": field.duration_s,
        "nt": field.nt,
        "ny": field.ny,
        "nz": field.nz,
        "grid_width_m": float(field.y_m[-1] - field.y_m[0]),
        "grid_height_m": float(field.z_m[-1] - field.z_m[0]),
        "grid_bottom_m": float(field.z_m[0]),
        "hub_height_m": field.hub_height_m,
        "reference_mean_mps": field.mean_mps,
        "periodic": field.periodic,
        "description": field.description,
    }


def _print_text(d: dict, verb: str) -> None:
    def num(x, fmt):
        return "n/a" if x is None else format(x, fmt)

    print(f"{verb} {d['file']}")
    print(
        f"  grid      {d['ny']} x {d['nz']} points (y x z), {d['grid_width_m']:.2f} m x {d['grid_height_m']:.2f} m, "
        f"bottom {d['grid_bottom_m']:.2f} m, hub {d['hub_height_m']:.2f} m"
    )
    print(
        f"  time      dt {d['dt_s']:g} s, {d['nt']} steps, duration {d['duration_s']:g} s, "
        f"{'periodic' if d['periodic'] else 'not periodic'}"
    )
    print(
        f"  hub point mean {num(d['mean_mps'], '.4f')} m/s, std {num(d['std_mps'], '.4f')} m/s, "
        f"TI {num(d['ti_percent'], '.3f')} %, sigma_v/sigma_u {num(d['sigma_v_over_u'], '.3f')}, "
        f"sigma_w/sigma_u {num(d['sigma_w_over_u'], '.3f')}"
    )


def run(args: argparse.Namespace) -> int:
    from rthm_mj.aero.wind import read_bts
    from rthm_mj.atomic import check_output_file
    from rthm_mj.errors import ConfigError

    if args.info is not None:
        given = [f"--{n}" for n in ("mean", "ti", "duration", "seed", "out") if getattr(args, n) is not None]
        if given:
            raise ConfigError(f"--info describes an existing file; do not combine it with {', '.join(given)}")
        field = read_bts(args.info)
        summary = _summary(field, args.info)
        verb = "read"
    else:
        missing = [f"--{n}" for n in ("mean", "ti", "duration", "seed", "out") if getattr(args, n) is None]
        if missing:
            raise ConfigError(f"generating a wind file needs {', '.join(missing)} (or use --info FILE.bts)")
        check_output_file(args.out)
        summary = _generate(args)
        verb = "wrote"
    if args.json:
        print_json(summary)
    else:
        _print_text(summary, verb)
    return 0


def _generate(args) -> dict:
    """Generate (kaimal_field checks its parameters first: bad input) and write the file (computing)."""
    from rthm_mj.aero.wind import kaimal_field, read_bts, write_bts
    from rthm_mj.atomic import atomic_path
    from rthm_mj.errors import computing

    field = kaimal_field(
        args.mean,
        args.ti,
        args.duration,
        args.dt,
        args.seed,
        ny=args.ny,
        nz=args.nz,
        grid_width_m=args.grid_width,
        grid_height_m=args.grid_height,
        hub_height_m=args.hub_height,
        shear_exponent=args.shear,
        rotor_diameter_m=args.rotor_diameter,
        scaling=args.scaling,
    )
    with computing():
        with atomic_path(args.out) as tmp:
            write_bts(field, tmp)
        # Report what the file holds (after int16 quantisation), as --info would.
        summary = _summary(read_bts(args.out), args.out)
    summary["seed"] = args.seed
    summary["scaling"] = args.scaling
    return summary
