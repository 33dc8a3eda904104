"""``rthm stability``: linear stability of a test design: closed-loop poles, tower-mode damping, critical delay and
delay margin per compensator, the rotor's aerodynamic damping (``rthm_mj.stability``)."""

from __future__ import annotations

from rthm_mj.cli._common import float_in, int_in, print_json
from rthm_mj.config import COMPENSATORS


def register(sub) -> None:
    p = sub.add_parser(
        "stability",
        help="closed-loop poles, tower-mode damping and critical delay per compensator (linearised loop)",
        description="Linearise the hybrid loop of a load case (rig from the MuJoCo model, transport delay, force "
        "lag, the compensator as a linear filter with its identified parameters, the rotor's aerodynamic damping "
        "dT/dV from the BEM) and report the discrete closed-loop poles on the exchange clock, the tower mode's "
        "damping test vs reference, the critical transport delay of each compensator and the delay margin.",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--lc", type=int_in("--lc", 1, 5), default=None, help="built-in load case 1-5 (default 2)")
    src.add_argument("--config", metavar="FILE.toml", help="load case from a TOML file")
    p.add_argument("--compensator", nargs="+", choices=COMPENSATORS, default=None, help="only these (default: all)")
    p.add_argument(
        "--grid-ms",
        type=float_in("--grid-ms", 0.5, 50.0),
        default=10.0,
        help="coarse step of the critical-delay search (ms, model scale; refined to the physics step)",
    )
    p.add_argument("--poles", action="store_true", help="list the closed-loop poles (z plane) as well")
    p.add_argument(
        "--free-decay",
        action="store_true",
        help="also run the free-decay test (no wind, zero desired force) of the ideal loading system and of each "
        "compensator on the rig: the damping the loading system adds or removes (simulated)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def format_report(d: dict) -> str:
    a = d["aero_damping"]
    lines = [
        f"{d['load_case']}: rotor at {a['wind_mps']:g} m/s, {a['rotor_speed_rpm']:.2f} rpm, pitch "
        f"{a['pitch_deg']:.2f} deg: aerodynamic damping dT/dV = {a['dT_dV_kN_per_mps']:.1f} kN/(m/s) (full scale), "
        f"adds zeta = {a['zeta_added']:.4f} to the tower's first mode",
        f"reference (ideal loading): tower mode {d['reference']['tower_mode_hz']:.3f} Hz, "
        f"zeta {d['reference']['tower_mode_zeta']:.4f}",
        f"configured transport delay {d['configured_delay_ms']:.1f} ms (model scale); critical delay searched on "
        f"[{d['delay_range_ms'][0]:g}, {d['delay_range_ms'][1]:g}] ms",
        f"{'compensator':<16}{'tower zeta':>11}{'f (Hz)':>8}{'|z|max':>8}{'crit. delay':>13}{'at (Hz)':>9}"
        f"{'margin':>9}{'noise gain':>12}",
    ]
    fmt = lambda v, spec: format("-", ">" + spec.split(".")[0]) if v is None else format(v, spec)
    for name, c in d["compensators"].items():
        if "note" in c and c["tower_mode_zeta"] is None:
            lines.append(f"{name:<16}  {c['note']}")
            continue
        crit = "none" if c["critical_delay_ms"] is None else f"{c['critical_delay_ms']:.1f} ms"
        margin = "-" if c["delay_margin_ms"] is None else f"{c['delay_margin_ms']:.1f} ms"
        lines.append(
            f"{name:<16}{fmt(c['tower_mode_zeta'], '11.4f')}{fmt(c['tower_mode_hz'], '8.3f')}"
            f"{fmt(c['spectral_radius'], '8.4f')}{crit:>13}{fmt(c.get('critical_mode_hz'), '9.1f')}{margin:>9}"
            f"{fmt(c['noise_gain'], '12.3g')}"
        )
        if c.get("note"):
            lines.append(f"{'':<16}note: {c['note']}")
        for zr, zi in c.get("poles_z", []):
            lines.append(f"{'':<16}pole z = {zr:+.6f} {zi:+.6f}j  |z| = {(zr * zr + zi * zi) ** 0.5:.6f}")
    return "\n".join(lines)


def run(args) -> int:
    from rthm_mj.config import COMPENSATORS
    from rthm_mj.config_load import load_config
    from rthm_mj.errors import computing
    from rthm_mj.loadcases import DEFAULT_LC, load_case
    from rthm_mj.setup_phase import check_compensator
    from rthm_mj.stability import analyse, with_compensator

    cfg = load_config(args.config) if args.config else load_case(args.lc or DEFAULT_LC)
    # default: every compensator that builds without parameters ("poly" needs its order: --config)
    names = list(dict.fromkeys(args.compensator)) if args.compensator else [c for c in COMPENSATORS if c != "poly"]
    for name in names:  # the compensators' parameters, before computing
        check_compensator(with_compensator(cfg, name))
    with computing():
        report = analyse(cfg, names, grid_step_s=args.grid_ms / 1e3).as_dict(with_poles=args.poles)
        if args.free_decay:
            from rthm_mj.free_decay import free_decay_table

            report["free_decay"] = {r.compensator: r.as_dict() for r in free_decay_table(cfg, names)}
    if args.json:
        print_json(report)
    else:
        print(format_report(report))
        if args.free_decay:
            print(format_free_decay(report["free_decay"]))
    return 0


def format_free_decay(rows: dict) -> str:
    lines = [
        "free decay (no wind, zero desired force; first mode, log decrement of the tower-top displacement):",
        f"{'loading':<16}{'f1 (Hz)':>9}{'zeta':>9}{'added':>10}{'energy err (J, model)':>24}",
    ]
    for name, r in rows.items():
        lines.append(
            f"{name:<16}{r['f1_model_hz']:9.3f}{r['zeta']:9.5f}{r['zeta_added']:+10.5f}{r['energy_error_J_model']:24.3g}"
        )
    return "\n".join(lines)
