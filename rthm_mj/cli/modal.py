"""``rthm modal``: frequencies, damping, mass and centre of mass of the tuned 1:90 tower (model scale), by
linearisation and checked by a free-decay simulation; plus the first fore-aft frequency with the loading
hardware attached and the loading system's delay at 2 Hz."""

from __future__ import annotations

import math

from rthm_mj.cli._common import float_in, int_in, print_json


def add_tower_arguments(p, *, damping: bool = True) -> None:
    """--segments, --target-hz (and --damping): the tower model's settings shared by modal and model."""
    p.add_argument(
        "--segments",
        type=int_in("--segments", 2, 100),
        default=10,
        metavar="N",
        help="number of flexible hinge segments (2..100, default 10; one segment has no second mode)",
    )
    p.add_argument(
        "--target-hz",
        type=float_in("target frequency (Hz)", 0.5, 20.0),
        default=3.15,
        metavar="F",
        help="first bending frequency to tune to, model scale (0.5..20 Hz; 3.15 design, 3.28 as built)",
    )
    if damping:
        p.add_argument(
            "--damping",
            type=float_in("damping ratio", 0.0, 1.0, hi_open=True),
            default=0.01,
            metavar="Z",
            help="first-mode damping ratio (0 <= Z < 1, default 0.01)",
        )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "modal", help="modal analysis of the tuned tower (linearisation + free decay)", description=__doc__
    )
    add_tower_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=run)


def modal_report(segments: int, target_hz: float, damping: float) -> dict:
    """Everything ``rthm modal`` prints, as a dict (model scale, SI; full-scale frequency for reference)."""
    from rthm_mj.tower.build import build_tower
    from rthm_mj.tower.loading import exchange_loop_delay, loop_delay
    from rthm_mj.tower.modal import free_decay, linearise, modal_analysis, tower_mass
    from rthm_mj.tower.params import LAMBDA, LoadingParams, TowerParams

    tower = TowerParams(segments=segments, target_f1_hz=target_hz, damping_ratio=damping)
    alone = build_tower(tower)
    lin = linearise(alone.model)
    modal = modal_analysis(alone.model, lin)
    decay = free_decay(alone.model, lin=lin)
    mass = tower_mass(alone.model, segments)
    attached = build_tower(tower, LoadingParams())
    modal_att = modal_analysis(attached.model)
    delay = loop_delay(attached, 2.0)
    tu = alone.tuning
    return {
        "segments": segments,
        "target_hz": target_hz,
        "f1_fa_hz": float(modal.f_fa_hz[0]),
        "f2_fa_hz": float(modal.f_fa_hz[1]) if modal.f_fa_hz.size > 1 else math.nan,
        "f1_ss_hz": float(modal.f_ss_hz[0]),
        "zeta1": float(modal.zeta_fa[0]),
        "mass_kg": mass.mass_kg,
        "com_z_m": mass.com_z_m,
        "free_decay_f1_hz": decay.f1_hz,
        "free_decay_zeta1": decay.zeta1,
        "f1_fa_attached_hz": float(modal_att.f_fa_hz[0]),
        "zeta1_attached": float(modal_att.zeta_fa[0]),
        "f1_fa_full_scale_hz": float(modal.f_fa_hz[0]) / math.sqrt(LAMBDA),
        "f1_untuned_hz": tu.f1_untuned_hz,
        "stiffness_factor": tu.stiffness_factor,
        "joint_stiffness_Nm_per_rad": tu.stiffness_Nm_per_rad,
        "joint_damping_Nms_per_rad": tu.damping_Nms_per_rad,
        "joint_armature_kgm2": tu.armature_kgm2,
        "omega_max_dt": tu.omega_max_dt,
        "dt_physics_s": tower.dt_physics_s,
        "loop_delay_2hz_ms": 1e3 * delay.total_s,
        "loop_delay_exchange_2hz_ms": 1e3 * exchange_loop_delay(attached, 2.0, 0.01),
        "loop_delay_transport_ms": 1e3 * delay.transport_s,
        "loop_delay_lag_ms": 1e3 * delay.lag_s,
        "loop_delay_mechanics_ms": 1e3 * delay.mechanics_s,
        "loop_gain_2hz": delay.gain,
    }


_TABLE = (
    ("first fore-aft frequency", "f1_fa_hz", "Hz", 4),
    ("second fore-aft frequency", "f2_fa_hz", "Hz", 3),
    ("first side-side frequency", "f1_ss_hz", "Hz", 4),
    ("first-mode damping ratio", "zeta1", "", 5),
    ("free decay: first frequency", "free_decay_f1_hz", "Hz", 4),
    ("free decay: damping ratio", "free_decay_zeta1", "", 5),
    ("total mass (tube+flange+block)", "mass_kg", "kg", 4),
    ("centre of mass above SWL", "com_z_m", "m", 4),
    ("f1 fore-aft, actuator attached", "f1_fa_attached_hz", "Hz", 4),
    ("f1 at full scale (x 1/sqrt(90))", "f1_fa_full_scale_hz", "Hz", 4),
    ("untuned f1 (k = EI/h)", "f1_untuned_hz", "Hz", 4),
    ("tuned k / (EI/h)", "stiffness_factor", "", 4),
    ("hinge armature", "joint_armature_kgm2", "kg m^2", 3),
    ("omega_max * dt", "omega_max_dt", "", 3),
    ("loop delay at 2 Hz, continuous", "loop_delay_2hz_ms", "ms", 2),
    ("loop delay 2 Hz, 0.01 s exchange", "loop_delay_exchange_2hz_ms", "ms", 2),
)


def run(args) -> int:
    from rthm_mj.errors import computing

    with computing():  # the flags were range-checked by argparse
        rep = modal_report(args.segments, args.target_hz, args.damping)
    if args.json:
        print_json(rep)
        return 0
    print(f"1:90 tower, {rep['segments']} segments, tuned to {rep['target_hz']} Hz (model scale)")
    for label, key, unit, digits in _TABLE:
        v = rep[key]
        text = f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{digits}f}"
        print(f"  {label:<32} {text} {unit}".rstrip())
    return 0
