"""``rthm bem``: steady BEM rotor loads of the NREL 5 MW (or another turbine's AeroDyn v15 files).

rthm bem --wind U --rpm R --pitch P [--json]      loads at a given rotor speed and pitch
rthm bem --wind U --operating-point [--json]      steady operating point with the baseline controller
rthm bem --openfast-curve [--json]                 operating points 5-25 m/s next to the OpenFAST curve
"""

from __future__ import annotations

from rthm_mj.cli._common import float_in, print_json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bem", help="steady BEM rotor loads or operating point (full scale)", description=__doc__.split("\n\n")[0]
    )
    p.add_argument(
        "--wind", type=float_in("--wind", 0.0, 60.0, lo_open=True), help="hub-height wind speed, m/s (0, 60]"
    )
    p.add_argument("--rpm", type=float_in("--rpm", 0.0, 30.0), help="rotor speed, rpm [0, 30]")
    p.add_argument("--pitch", type=float_in("--pitch", -30.0, 90.0), help="collective blade pitch, deg [-30, 90]")
    p.add_argument(
        "--operating-point",
        action="store_true",
        help="solve rotor speed and pitch with the baseline controller's steady laws",
    )
    p.add_argument(
        "--openfast-curve",
        action="store_true",
        help="compare the operating points at 5, 6, ..., 25 m/s with the OpenFAST steady curve (NREL 5 MW only)",
    )
    p.add_argument(
        "--shear",
        type=float_in("--shear", 0.0, 1.0),
        default=0.0,
        help="power-law shear exponent for --rpm/--pitch loads [0, 1] (default 0)",
    )
    p.add_argument("--blade-file", help="AeroDyn v15 blade file (default: NREL 5 MW)")
    p.add_argument("--aerodyn-file", help="AeroDyn v15 main file: options and airfoil list (default: NREL 5 MW)")
    p.add_argument("--airfoil-dir", help="folder holding the airfoil files named in the AeroDyn file")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from rthm_mj.errors import ConfigError, computing

    if args.openfast_curve:
        if args.wind is not None or args.rpm is not None or args.pitch is not None or args.operating_point:
            raise ConfigError("--openfast-curve takes no --wind, --rpm, --pitch or --operating-point")
        if args.blade_file or args.aerodyn_file or args.airfoil_dir:
            raise ConfigError("--openfast-curve compares the built-in NREL 5 MW only")
        import numpy as np

        from rthm_mj.aero.operating_point import format_comparison, openfast_comparison
        from rthm_mj.aero.turbine import load_turbine

        with computing():
            rows = openfast_comparison(load_turbine(), np.arange(5.0, 25.01, 1.0))
        if args.json:
            print_json({"rows": rows})
        else:
            print(format_comparison(rows))
        return 0
    if args.wind is None:
        raise ConfigError("--wind is required (m/s, in (0, 60])")
    if args.operating_point:
        if args.rpm is not None or args.pitch is not None:
            raise ConfigError("--operating-point solves rotor speed and pitch: do not give --rpm or --pitch")
    elif args.rpm is None or args.pitch is None:
        raise ConfigError("give --rpm and --pitch, or --operating-point")

    from rthm_mj.aero.turbine import load_turbine

    turbine = load_turbine(args.blade_file, args.airfoil_dir, aerodyn_file=args.aerodyn_file)  # checks the files
    with computing():
        out = _loads(args, turbine)
    if args.json:
        print_json(out)
        return 0
    _print_loads(out)
    return 0


def _loads(args, turbine) -> dict:
    from rthm_mj.aero.bem import rotor_loads
    from rthm_mj.aero.operating_point import operating_point

    if args.operating_point:
        op = operating_point(turbine, args.wind)
        out = {
            "wind_mps": op.wind_mps,
            "thrust_N": op.thrust_N,
            "torque_Nm": op.torque_Nm,
            "power_W": op.power_W,
            "ct": op.ct,
            "cp": op.cp,
            "rotor_speed_rpm": op.rotor_speed_rpm,
            "pitch_deg": op.pitch_deg,
            "gen_torque_Nm": op.gen_torque_Nm,
            "region": op.region,
        }
    else:
        ld = rotor_loads(turbine, args.wind, args.rpm, args.pitch, shear_exponent=args.shear)
        out = {
            "wind_mps": ld.wind_mps,
            "thrust_N": ld.thrust_N,
            "torque_Nm": ld.torque_Nm,
            "power_W": ld.power_W,
            "ct": ld.ct,
            "cp": ld.cp,
            "rotor_speed_rpm": ld.rotor_speed_rpm,
            "pitch_deg": ld.pitch_deg,
        }
    return out


def _print_loads(out: dict) -> None:
    units = {
        "wind_mps": "m/s",
        "thrust_N": "N",
        "torque_Nm": "N m",
        "power_W": "W",
        "rotor_speed_rpm": "rpm",
        "pitch_deg": "deg",
        "gen_torque_Nm": "N m",
    }
    for key, val in out.items():
        if isinstance(val, float):
            print(f"{key:16s} {val:14.6g} {units.get(key, '-')}")
        else:
            print(f"{key:16s} {val:>14s}")
