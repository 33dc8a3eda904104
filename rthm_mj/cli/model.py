"""``rthm model``: write the exact compiled, tuned MJCF of the 1:90 tower that the simulations use (open it
in MuJoCo's viewer: ``python -m mujoco.viewer --mjcf FILE.xml``)."""

from __future__ import annotations

from pathlib import Path

from rthm_mj.cli.modal import add_tower_arguments


def register(subparsers) -> None:
    p = subparsers.add_parser("model", help="write the tuned tower's MJCF", description=__doc__)
    p.add_argument("--out", required=True, metavar="FILE.xml", help="file to write (its folder must exist)")
    add_tower_arguments(p)
    p.add_argument(
        "--tower-only",
        action="store_true",
        help="the tower alone (the reference simulation's model), without rod, link and motor",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from rthm_mj.atomic import check_output_file, write_text_atomic
    from rthm_mj.errors import RthmError, computing
    from rthm_mj.tower.build import build_tower
    from rthm_mj.tower.params import LoadingParams, TowerParams

    out = Path(args.out)
    if out.is_dir():
        raise RthmError(f"--out must be a file path, got the folder {out}")
    if not out.parent.is_dir():
        raise RthmError(f"--out: folder {out.parent} does not exist")
    check_output_file(out)
    tower = TowerParams(segments=args.segments, target_f1_hz=args.target_hz, damping_ratio=args.damping)
    with computing():
        tm = build_tower(tower, None if args.tower_only else LoadingParams())
        write_text_atomic(out, tm.xml)
    what = "tower alone" if args.tower_only else "tower with loading hardware"
    print(f"wrote {out} ({what}, {args.segments} segments, f1 = {tm.tuning.f1_tuned_hz:.4f} Hz)")
    return 0
