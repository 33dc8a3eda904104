"""The paper's figures of one virtual RTHM test, as PNG files (matplotlib, Agg canvas; no pyplot state).

==================  =====================================================================  ==================
file                what it shows                                                           paper
==================  =====================================================================  ==================
forces.png          (a) close-up of desired / command / measured actuator force [N],       Figs. 3-5
                    model scale, around the largest |Ec - 1|; (b) Ec = FMeas / FDes
thrust.png          rotor thrust, test vs reference [kN], full scale, and a close-up        Fig. 9
thrust_psd.png      Welch PSD of the thrust [kN^2/Hz], log-log, 0.01 Hz and up (100 s      Fig. 10
                    segments), rotor 1P, 3P, 6P (from the mean rotor speed) and the test
                    tower's first frequency marked
tower_top.png       tower-top fore-aft displacement, test vs reference [m] full scale       Fig. 11
                    (right axis: model scale [mm])
sync_error.png      synchronisation error e(t) of thrust and tower-top displacement [%]     eq. (19) ff.
                    with J1, J2, J3
estimates.png       the compensator's estimates (``Comp.*`` channels) over time, named in   Figs. 12 / 15
                    words with their units
comparison_*.png    (``rthm table --out``) reference, uncompensated and compensated runs    Figs. 9, 11
                    of one load case on one axes: thrust and tower-top displacement
==================  =====================================================================  ==================

The start-up transient (``config["metrics_skip_full_s"]``, full-scale seconds) is left out of the PSD and the Ec
close-up search, as the metrics leave it out, and shaded on the time histories. Each ``*_figure`` function
returns the Figure (tests read its data); ``write_run_figures`` writes them all. Imported only by the CLI, never
by the numerics.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rthm_mj.metrics import psd
from rthm_mj.objects import ROT_THRUST, SYNC_QUANTITIES, TOWER_TOP_DISPLACEMENT
from rthm_mj.result import HybridTestResult, RunRecord
from rthm_mj.scaling import FROUDE_90
from rthm_mj.tower.params import AS_BUILT_F1_HZ, DESIGN_F1_HZ
from rthm_mj.viz.labels import estimate_label
from rthm_mj.viz.layout import fit_margins

#: First fore-aft frequency of the model tower [Hz, model scale] by variant, the tower package's targets (paper
#: Table 4: 3.15 Hz design, 3.28 Hz as built). Used when the run's metadata does not carry the tuned model's own
#: frequency (``meta["tower_f1_model_hz"]``).
TOWER_F1_MODEL_HZ = {"design": DESIGN_F1_HZ, "as-built": AS_BUILT_F1_HZ}
TEST_COLOR, REF_COLOR = "tab:orange", "tab:blue"


def _figure(nrows=1, ncols=1, size=(9.0, 4.5), layout="constrained", **kw):
    """A Figure on its own Agg canvas with a grid of axes (2-D array). ``layout=None``: no layout engine; the
    caller fits the margins once its content is complete (``_fitted``), and ``savefig`` draws it once."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _run_figure(nrows=1, ncols=1, size=(9.0, 4.5), **kw):
    """``_figure`` for the figures of a run (written by every ``rthm run --out``): no layout engine, margins
    from the texts (``viz.layout``; constrained layout cost about 1 s of the 2.8 s of these figures)."""
    return _figure(nrows, ncols, size, layout=None, **kw)


#: zlib level of the PNG files: 3 instead of Pillow's 6 writes the same pixels in about half the time (27 vs 47 ms
#: for a 990 x 715 figure), files about 7 % larger
PNG_COMPRESS_LEVEL = 3


def save_png(fig, path: str | Path, dpi: int) -> Path:
    """Write ``fig`` as a PNG file (one draw: the run's figures have no layout engine, see ``_run_figure``)."""
    fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return Path(path)


def _fitted(fig):
    """``fig`` with its margins fitted to its texts (``viz.layout.fit_margins``), ready to save."""
    fit_margins(fig)
    return fig


MIN_PSD_SAMPLES = 16  # rthm_mj.metrics.psd needs at least 16 samples


def skip_full_s(result: HybridTestResult) -> float:
    """The start-up transient the metrics left out (full-scale s): ``metrics["skip_full_s"]`` when the run
    reports it, else ``config["metrics_skip_full_s"]``."""
    v = result.metrics.get("skip_full_s") if isinstance(result.metrics, dict) else None
    if v is None:
        v = result.config.get("metrics_skip_full_s", 0.0)
    return float(v or 0.0)


def _skip_rows(result: HybridTestResult, rec: RunRecord | None = None) -> int:
    """Rows of ``rec`` (default the reference) inside the start-up transient; 0 when the record (e.g. a test
    stopped early) would keep fewer than 16 samples after it."""
    rec = result.reference if rec is None else rec
    tf = rec["TimeFull_[s]"]
    skip = skip_full_s(result)
    k0 = int(np.searchsorted(tf, tf[0] + skip)) if skip > 0 and tf.size else 0
    return k0 if rec.n - k0 >= MIN_PSD_SAMPLES else 0


def _check(result: HybridTestResult, needed: tuple[str, ...]) -> None:
    for run_name, rec in (("test", result.test), ("reference", result.reference)):
        missing = [k for k in needed if k not in rec.channels]
        if missing:
            raise ValueError(f"{run_name} record lacks channel(s) {', '.join(missing)}")
        if rec.n < 2:
            raise ValueError(f"{run_name} record has {rec.n} samples; figures need at least 2")


def _test_label(result: HybridTestResult) -> str:
    label = f"test ({result.config.get('compensator')})"
    return label if result.test.completed else label + ", stopped early"


def _status_note(result: HybridTestResult) -> str:
    return "" if result.test.completed else f"\ntest {result.test.status}"


def _two_runs(a, result: HybridTestResult, name: str, window: tuple[float, float] | None = None) -> None:
    """Plot channel ``name`` of the reference and the test against full-scale time, each over its own length."""
    for rec, label, color in (
        (result.reference, "reference simulation", REF_COLOR),
        (result.test, _test_label(result), TEST_COLOR),
    ):
        t = rec["TimeFull_[s]"]
        sel = slice(None) if window is None else (t >= window[0]) & (t <= window[1])
        a.plot(t[sel], rec[name][sel], color=color, lw=1.0, label=label)


TRANSIENT_LABEL = "start-up transient (not in the metrics)"


def mark_transient(a, result: HybridTestResult, scale: str = "full") -> None:
    """Shade the start-up transient the metrics leave out on a time axis of ``scale`` ("full" or "model")."""
    skip = skip_full_s(result)
    if skip > 0:
        end = skip if scale == "full" else skip / math.sqrt(FROUDE_90.lam)
        a.axvspan(0.0, end, color="0.88", zorder=0, label=TRANSIENT_LABEL)


def rotor_harmonics_hz(rotor_rpm_mean: float) -> dict[str, float]:
    """The rotor's 1P, 3P (blade passing) and 6P frequencies [Hz] from its mean speed [rpm], full scale."""
    if not (math.isfinite(rotor_rpm_mean) and rotor_rpm_mean > 0):
        raise ValueError(f"rotor_rpm_mean must be a finite number > 0, got {rotor_rpm_mean}")
    f1 = rotor_rpm_mean / 60.0
    return {"1P": f1, "3P": 3 * f1, "6P": 6 * f1}


def tower_frequency_full_hz(result: HybridTestResult) -> tuple[float, str]:
    """(first tower frequency [Hz] at full scale, where it came from). Froude: f_full = f_model / sqrt(90)."""
    f_model = result.test.meta.get("tower_f1_model_hz")
    variant = result.test.meta.get("tower") or result.config.get("tower", "design")
    source = f"test's {variant} tower with its loading hardware, tuned model"
    if f_model is None:
        f_model = TOWER_F1_MODEL_HZ.get(variant, TOWER_F1_MODEL_HZ["design"])
        source = f"test's {variant} tower, target"
    return FROUDE_90.to_full("frequency", float(f_model)), source


def closeup_window(result: HybridTestResult, width_model_s: float = 4.0) -> tuple[float, float]:
    """A model-time window of ``width_model_s`` centred on the largest |Ec - 1| after the start-up transient."""
    if not width_model_s > 0:
        raise ValueError(f"width_model_s must be > 0, got {width_model_s}")
    t, ec = result.test["Time_[s]"], result.test["Ec_[-]"]
    k0 = _skip_rows(result, result.test)
    err = np.abs(ec[k0:] - 1.0)
    err[~np.isfinite(err)] = -1.0
    tc = t[k0 + int(np.argmax(err))]
    lo = max(t[0], min(tc - width_model_s / 2, t[-1] - width_model_s))
    return float(lo), float(lo + width_model_s)


def forces_figure(result: HybridTestResult, width_model_s: float = 4.0):
    """Figs. 3-5: (a) close-up of FDes, FCmd, FMeas (model scale), (b) Ec history."""
    _check(result, ("Time_[s]", "FDes_[N]", "FCmd_[N]", "FMeas_[N]", "Ec_[-]"))
    rec = result.test
    fig, ax = _run_figure(2, 1, size=(9.0, 6.5))
    lo, hi = closeup_window(result, width_model_s)
    t = rec["Time_[s]"]
    sel = (t >= lo) & (t <= hi)
    for name, label, ls, color in (
        ("FDes_[N]", "desired $F_e$", "-", "k"),
        ("FCmd_[N]", "command $F_c$", "--", "tab:green"),
        ("FMeas_[N]", "measured $F_a$", "-", TEST_COLOR),
    ):
        ax[0, 0].plot(t[sel], rec[name][sel], ls=ls, color=color, label=label, lw=1.2)
    ax[0, 0].set(
        xlabel="time [s] (model scale)",
        ylabel="actuator force [N] (model scale)",
        title=f"(a) close-up of the forces, compensator: {result.config.get('compensator')}" + _status_note(result),
    )
    ax[0, 0].legend(loc="best")
    k0 = _skip_rows(result, rec)
    ax[1, 0].plot(t[k0:], (rec["Ec_[-]"][k0:] - 1.0) * 100.0, color=TEST_COLOR, lw=0.8)
    ax[1, 0].axvspan(lo, hi, color="0.85", zorder=0, label="close-up window")
    ax[1, 0].set(
        xlabel="time [s] (model scale)", ylabel="$E_c - 1 = F_a/F_e - 1$ [%]", title="(b) correlation error, eq. (18)"
    )
    ax[1, 0].legend(loc="best")
    return _fitted(fig)


def thrust_figure(result: HybridTestResult, width_full_s: float = 40.0):
    """Fig. 9: rotor thrust of the test and the reference (full scale), whole record and a close-up."""
    _check(result, ("TimeFull_[s]", "RotThrust_[kN]"))
    fig, ax = _run_figure(2, 1, size=(9.0, 6.5))
    lo_m, _ = closeup_window(result, width_full_s / math.sqrt(FROUDE_90.lam))
    lo = lo_m * math.sqrt(FROUDE_90.lam)
    mark_transient(ax[0, 0], result)
    for a, window in ((ax[0, 0], None), (ax[1, 0], (lo, lo + width_full_s))):
        _two_runs(a, result, "RotThrust_[kN]", window)
        a.set(xlabel="time [s] (full scale)", ylabel="rotor thrust [kN] (full scale)")
        a.legend(loc="best")
    ax[0, 0].set_title("rotor thrust RotThrust, test vs reference" + _status_note(result))
    ax[1, 0].set_title("close-up")
    return _fitted(fig)


#: Welch segment of the thrust PSD (full-scale s): 100 s resolve 0.01 Hz, the paper's Fig. 10 starts there
PSD_SEGMENT_FULL_S = 100.0


def thrust_psd_figure(result: HybridTestResult, segment_full_s: float | None = PSD_SEGMENT_FULL_S):
    """Fig. 10: PSD of the rotor thrust (log-log) with 1P, 3P, 6P and the tower frequency marked. Welch segments
    of ``segment_full_s`` (shortened to the record after the transient when that is shorter; None: an eighth)."""
    _check(result, ("TimeFull_[s]", "RotThrust_[kN]", "RotSpeed_[rpm]"))
    fig, ax = _run_figure(size=(9.0, 5.0))
    a = ax[0, 0]
    for rec, label, color in (
        (result.reference, "reference simulation", REF_COLOR),
        (result.test, _test_label(result), TEST_COLOR),
    ):
        k0 = _skip_rows(result, rec)
        if rec.n - k0 < MIN_PSD_SAMPLES:
            a.plot([], [], color=color, label=f"{label}: too short for a PSD ({rec.n} samples)")
            continue
        dt = float(np.median(np.diff(rec["TimeFull_[s]"])))
        seg = None if segment_full_s is None else min(segment_full_s, (rec.n - k0) * dt)
        f, p = psd(rec["RotThrust_[kN]"][k0:], dt, seg)
        a.loglog(f[1:], p[1:], color=color, lw=1.0, label=label)  # f = 0 cannot sit on a log axis
    a.set_xscale("log")
    a.set_yscale("log")
    # marks from the mean rotor speed after the transient (of the test; of the reference if the test is short)
    speed = result.test if result.test.n - _skip_rows(result, result.test) >= MIN_PSD_SAMPLES else result.reference
    rpm = float(np.mean(speed["RotSpeed_[rpm]"][_skip_rows(result, speed) :]))
    marks = rotor_harmonics_hz(rpm)
    f_tower, src = tower_frequency_full_hz(result)
    for (label, fm), color in zip(marks.items(), ("tab:green", "tab:red", "tab:purple"), strict=True):
        a.axvline(fm, color=color, ls="--", lw=0.9, label=f"{label} = {fm:.3f} Hz")
    a.axvline(f_tower, color="k", ls=":", lw=1.2, label=f"tower f1 = {f_tower:.3f} Hz ({src})")
    a.set(
        xlabel="frequency [Hz] (full scale)",
        ylabel="PSD of rotor thrust [kN$^2$/Hz] (full scale)",
        title="rotor thrust PSD (Welch"
        + ("" if segment_full_s is None else f", {segment_full_s:g} s segments")
        + f"), mean rotor speed {rpm:.2f} rpm",
    )
    a.legend(loc="lower left", fontsize=8)
    return _fitted(fig)


def tower_top_figure(result: HybridTestResult):
    """Fig. 11: tower-top fore-aft displacement of the test and the reference (full scale; model on the right)."""
    _check(result, ("TimeFull_[s]", "TTDspFA_[m]"))
    fig, ax = _run_figure(size=(9.0, 4.5))
    a = ax[0, 0]
    mark_transient(a, result)
    _two_runs(a, result, "TTDspFA_[m]")
    a.set(
        xlabel="time [s] (full scale)",
        ylabel="tower-top displacement [m] (full scale)",
        title="tower-top fore-aft displacement, test vs reference" + _status_note(result),
    )
    lam = FROUDE_90.lam
    sec = a.secondary_yaxis("right", functions=(lambda x: x / lam * 1e3, lambda y: y * lam / 1e3))
    sec.set_ylabel("[mm] (model scale)")
    a.legend(loc="best")
    return _fitted(fig)


def sync_error_figure(result: HybridTestResult):
    """e(t) = (test - reference) / max|reference| [%] of the rotor thrust and the tower-top displacement (full
    scale), normalised as the metrics are (max|reference| after the start-up transient), with J1, J2, J3."""
    _check(result, ("TimeFull_[s]", *(q.channel for q in SYNC_QUANTITIES)))
    fig, ax = _run_figure(len(SYNC_QUANTITIES), 1, size=(9.0, 6.0), sharex=True)
    n = min(result.test.n, result.reference.n)
    k0 = min(_skip_rows(result, result.reference), max(n - 1, 0))
    t = result.reference["TimeFull_[s]"][:n]
    for a, q in zip(ax[:, 0], SYNC_QUANTITIES, strict=True):
        ref, test = result.reference[q.channel][:n], result.test[q.channel][:n]
        scale = float(np.max(np.abs(ref[k0:]))) if n else 0.0
        mark_transient(a, result)
        if scale > 0:
            a.plot(t, (test - ref) / scale * 100.0, color=TEST_COLOR, lw=0.8, label="e(t)")
        m = result.metrics.get(q.key) if isinstance(result.metrics, dict) else None
        title = f"{q.label}: synchronisation error e = (test - reference) / max|reference|"
        if m and "J3_percent" in m:
            title += f"\nJ1 {m['J1_percent']:.2f} %, J2 {m['J2_percent']:.2f} %, J3 {m['J3_percent']:.2f} %"
        a.set(ylabel="e [%]", title=title)
        a.axhline(0.0, color="k", lw=0.6)
        a.legend(loc="best", fontsize=8)
    ax[-1, 0].set_xlabel("time [s] (full scale)")
    return _fitted(fig)


#: how the comparison figures draw each run: reference first, then the tests in the order given
_COMPARE_COLORS = ("tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def comparison_figure(results: dict[str, HybridTestResult], quantity=ROT_THRUST):
    """Figs. 9 / 11 as the paper draws them: the reference and every test of one load case (e.g. uncompensated
    and compensated) on one axes, full scale; ``results`` maps a label (the compensator) to a result that shares
    the reference (``rthm table``). The start-up transient is shaded."""
    if not results:
        raise ValueError("comparison_figure needs at least one result")
    first = next(iter(results.values()))
    _check(first, ("TimeFull_[s]", quantity.channel))
    fig, ax = _run_figure(size=(10.0, 4.8))
    a = ax[0, 0]
    mark_transient(a, first)
    ref = first.reference
    a.plot(ref["TimeFull_[s]"], ref[quantity.channel], color=REF_COLOR, lw=1.4, label="reference simulation")
    for (label, res), color in zip(results.items(), _COMPARE_COLORS, strict=False):
        rec = res.test
        text = f"test, {label}" + ("" if rec.completed else f" ({rec.status})")
        a.plot(rec["TimeFull_[s]"], rec[quantity.channel], color=color, lw=0.9, label=text)
    unit = quantity.channel.partition("_[")[2].rstrip("]")
    a.set(
        xlabel="time [s] (full scale)",
        ylabel=f"{quantity.label} [{unit}] (full scale)",
        title=f"{first.config.get('name')}: {quantity.label}, reference and tests on one axes",
    )
    a.legend(loc="best", fontsize=8)
    return _fitted(fig)


def write_comparison_figures(results: dict[str, HybridTestResult], out_dir: str | Path, dpi: int = 110) -> list:
    """``comparison_thrust.png`` (Fig. 9) and ``comparison_tower_top.png`` (Fig. 11) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, q in (("comparison_thrust", ROT_THRUST), ("comparison_tower_top", TOWER_TOP_DISPLACEMENT)):
        paths.append(out / f"{name}.png")
        save_png(comparison_figure(results, q), paths[-1], dpi)
    return paths


def estimate_panels(record: RunRecord, max_panels: int = 6) -> list[list[str]]:
    """The ``Comp.*`` channels worth plotting, grouped into panels: all ``theta_*`` parameters together, then
    each other estimate that varies alone (at most ``max_panels`` panels). Flags (only 0/1 values, or NaN),
    constants and counters (``n_*``) are left out: they are in the time series and the rerun stream."""
    names = [k for k in record.channels if k.startswith("Comp.")]
    theta = [k for k in names if k[5:].startswith("theta")]
    panels = [theta] if theta else []
    for k in names:
        if k in theta or k[5:].startswith("n_"):
            continue
        v = np.asarray(record[k], dtype=float)
        v = v[np.isfinite(v)]
        if v.size == 0 or np.all((v == 0.0) | (v == 1.0)) or np.ptp(v) == 0.0:
            continue  # nothing, a flag, or a constant (e.g. a polynomial compensator's fixed noise gain)
        panels.append([k])
    return panels[:max_panels]


def estimates_figure(record: RunRecord, title: str = "compensator estimates", max_panels: int = 6):
    """Figs. 12 / 15: the compensator's estimates over model time (None when it has none to plot)."""
    panels = estimate_panels(record, max_panels)
    if not panels:
        return None
    fig, ax = _run_figure(len(panels), 1, size=(9.0, 1.6 + 1.5 * len(panels)), sharex=True)
    t = record["Time_[s]"]
    for a, group in zip(ax[:, 0], panels, strict=True):
        for name in group:
            a.plot(t, record[name], lw=1.0, label=name[5:], color=TEST_COLOR if len(group) == 1 else None)
        if len(group) > 1:
            a.legend(loc="best", fontsize=8, ncol=min(len(group), 5))
            a.set_ylabel(_two_lines("RLS parameters theta [-]"))
        else:
            a.set_ylabel(_estimate_label(group[0][5:]))
    ax[-1, 0].set_xlabel("time [s] (model scale)")
    ax[0, 0].set_title(title)
    return _fitted(fig)


def _estimate_label(name: str) -> str:
    """Axis label in words with the unit (``viz.labels``), the unit on a second line."""
    return _two_lines(estimate_label(name))


def _two_lines(label: str) -> str:
    """``words [unit]`` as two lines: an estimate's panel is ~1.3 in high, shorter than most labels on one line
    (which then ran into the neighbouring panels)."""
    return label.replace(" [", "\n[", 1)


def write_run_figures(result: HybridTestResult, out_dir: str | Path, dpi: int = 110) -> dict[str, Path]:
    """Write the figures of a run into ``out_dir`` as PNG; returns {name: path} (no estimates.png when the
    compensator has no estimates)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = {
        "forces": forces_figure(result),
        "thrust": thrust_figure(result),
        "thrust_psd": thrust_psd_figure(result),
        "tower_top": tower_top_figure(result),
        "sync_error": sync_error_figure(result),
        "estimates": estimates_figure(result.test, f"estimated parameters, {result.config.get('compensator')}"),
    }
    paths = {}
    for name, fig in figs.items():
        if fig is None:
            continue
        paths[name] = out / f"{name}.png"
        save_png(fig, paths[name], dpi)
    return paths
