"""``rthm fit-actuator``: fit a loading-system model (transport delay, force-loop lag, noise) to a lab's
identification record, and write a TOML ``[loading]`` section that ``rthm run --config`` accepts."""

from __future__ import annotations

import math

from rthm_mj.cli._common import print_json


def register(sub) -> None:
    p = sub.add_parser(
        "fit-actuator",
        help="fit a loading-system model (delay, lag, noise) to an identification record",
        description="Fit transport delay + first- or second-order force-loop lag (+ gain, offset) to a record of "
        "command and measured force, at any sampling rate. FILE is a CSV with a header row (name the columns "
        "with --time, --command, --measured, optionally --displacement) or the .npz of `rthm identify --out` "
        "(its offline multisine record). Units: seconds and the force unit of the record (N at model scale for "
        "a TOML that `rthm run` uses).",
    )
    p.add_argument("file", metavar="FILE", help="FILE.csv or FILE.npz (`rthm identify --out`)")
    p.add_argument("--time", dest="time_col", metavar="COL", help="CSV column of the time, s")
    p.add_argument("--command", dest="command_col", metavar="COL", help="CSV column of the force command")
    p.add_argument("--measured", dest="measured_col", metavar="COL", help="CSV column of the measured force")
    p.add_argument(
        "--displacement",
        dest="displacement_col",
        metavar="COL",
        help="CSV column of the displacement (optional): fits the stiffness the force works against",
    )
    p.add_argument("--order", type=int, choices=(1, 2), default=1, help="order of the force-loop lag (default 1)")
    p.add_argument(
        "--hold",
        choices=("zoh", "foh"),
        default=None,
        help="the command between samples: held (zoh) or linear (foh); default zoh (a controller's output)",
    )
    p.add_argument("--out", metavar="loading.toml", help="write the fitted [loading] section here")
    p.add_argument(
        "--figure",
        metavar="FRF.png",
        help="write the measured vs fitted frequency response here (default with --out: next to it, <name>_frf.png)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def read_record(args):
    """(t, command, measured, displacement or None, command_offset_s, source description)."""
    from pathlib import Path

    import numpy as np

    from rthm_mj.errors import ConfigError

    path = Path(args.file)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    if path.suffix.lower() == ".npz":
        try:
            data = np.load(path)
            c, m, dt = data["command_N"], data["measured_N"], float(data["dt_s"])
        except (KeyError, ValueError, OSError) as exc:
            raise ConfigError(
                f"{path}: not a record of `rthm identify --out` (needs command_N, measured_N, dt_s): {exc}"
            ) from None
        t = np.arange(c.size) * dt
        # identify's pairing: command[k] is held over [t_{k-1}, t_k], measured[k] read at t_k
        return t, c, m, None, -dt, f"{path.name} (rthm identify record, {c.size} samples at {1 / dt:g} Hz)"
    missing = [f for f in ("time", "command", "measured") if getattr(args, f + "_col") is None]
    if missing:
        raise ConfigError(f"a CSV record needs --{', --'.join(missing)} (the column names)")
    import csv

    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ConfigError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    wanted = {"time": args.time_col, "command": args.command_col, "measured": args.measured_col}
    if args.displacement_col is not None:
        wanted["displacement"] = args.displacement_col
    cols = {}
    for role, name in wanted.items():
        if name not in header:
            raise ConfigError(f"{path}: no column {name!r} (--{role}); columns: {', '.join(header)}")
        cols[role] = header.index(name)
    values = {role: [] for role in cols}
    for i, row in enumerate(rows[1:], start=2):
        if not row or all(not v.strip() for v in row):
            continue
        for role, j in cols.items():
            try:
                values[role].append(float(row[j]))
            except (IndexError, ValueError):
                cell = row[j] if j < len(row) else ""
                raise ConfigError(f"{path}: row {i}, column {wanted[role]!r}: not a number ({cell!r})") from None
    arr = {k: np.array(v) for k, v in values.items()}
    n = arr["time"].size
    return arr["time"], arr["command"], arr["measured"], arr.get("displacement"), 0.0, f"{path.name} ({n} rows)"


def toml_text(fit, source: str, dt_physics_s: float) -> tuple[str, list[str]]:
    """The [loading] section and the warnings about it."""
    warnings = []
    delay = round(fit.transport_delay_s / dt_physics_s) * dt_physics_s
    lag = fit.force_lag_s
    for name, v in (("transport_delay_s", delay), ("force_lag_s", lag)):
        if not 0.0 <= v <= 0.2:
            warnings.append(f"{name} = {v:.4g} s is outside what `rthm run` accepts ([0, 0.2] s)")
    noise = min(max(fit.noise_std, 0.0), 1.0)
    if abs(fit.gain - 1.0) > 0.05:
        warnings.append(f"the fitted static gain is {fit.gain:.3f}, not 1: rthm-mj's loading model has unit gain")
    lines = [
        f"# fitted by `rthm fit-actuator` from {source}",
        f"# fit NRMSE {fit.fit_nrmse_percent:.2f} %, median coherence {fit.coherence_median:.3f} over "
        f"{fit.coherence_band_hz[0]:.2f}-{fit.coherence_band_hz[1]:.2f} Hz, static gain {fit.gain:.4f}",
        f"# fitted transport delay {fit.transport_delay_s * 1e3:.3f} ms, rounded to the physics step "
        f"{dt_physics_s * 1e3:g} ms; lag: {fit.lag_description()}",
    ]
    if fit.lag[0] == "second":
        lines.append("# rthm-mj's force loop is first order: force_lag_s is the second-order lag's 2 zeta / wn")
    if fit.stiffness_N_per_m is not None:
        lines.append(
            f"# stiffness the force works against {fit.stiffness_N_per_m:.6g} N/m, damping "
            f"{fit.damping_Ns_per_m:.6g} N s/m (F = k x + c x' + F0)"
        )
    lines += [
        "[loading]",
        f"transport_delay_s = {delay:.6g}",
        f"force_lag_s = {lag:.6g}",
        f"force_noise_N = {noise:.6g}",
    ]
    return "\n".join(lines) + "\n", warnings


def run(args) -> int:
    from pathlib import Path

    from rthm_mj.atomic import check_output_file
    from rthm_mj.compensation.fitting import fit_actuator
    from rthm_mj.tower.params import TowerParams

    check_output_file(args.out)  # before the fit (bad input)
    check_output_file(args.figure, "--figure")
    t, c, m, x, offset, source = read_record(args)
    hold = args.hold or "zoh"
    fit = fit_actuator(t, c, m, x, order=args.order, hold=hold, command_offset_s=offset)
    text, warnings = toml_text(fit, source, TowerParams().dt_physics_s)
    out = fit.summary()
    out["source"] = source
    out["warnings"] = warnings
    figure = args.figure
    if args.out:
        path = Path(args.out)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
        out["toml"] = str(path)
        if figure is None:
            figure = str(path.with_name(path.stem + "_frf.png"))
    if figure:
        from rthm_mj.viz.rths_figures import fit_frf_figure

        Path(figure).parent.mkdir(parents=True, exist_ok=True)
        fit_frf_figure(fit).savefig(figure, dpi=110)
        out["figure"] = figure
    if args.json:
        print_json(out)
    else:
        print(f"record {source}, {1 / fit.dt_s:g} Hz, command held: {hold}")
        print(
            f"transport delay {fit.transport_delay_s * 1e3:.2f} ms, lag {fit.lag_description()}, gain {fit.gain:.4f}, "
            f"noise {fit.noise_std:.4g}"
        )
        coh = fit.coherence_median
        print(
            f"fit NRMSE {fit.fit_nrmse_percent:.2f} %, median coherence "
            f"{'n/a' if math.isnan(coh) else f'{coh:.3f}'}; cross-correlation delay {fit.xcorr_delay_s * 1e3:.2f} ms"
        )
        if fit.stiffness_N_per_m is not None:
            print(f"stiffness {fit.stiffness_N_per_m:.6g} N/m, damping {fit.damping_Ns_per_m:.6g} N s/m")
        for w in warnings:
            print(f"warning: {w}")
        if args.out:
            print(f"wrote {args.out} ([loading] for `rthm run --config`) and {figure}")
        elif figure:
            print(f"wrote {figure}")
    return 0
