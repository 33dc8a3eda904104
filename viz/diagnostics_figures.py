"""Figures of a run's diagnostics (``rthm_mj.oracle.attach_diagnostics``), PNG, Agg canvas:

==================  ===========================================================================================
file                what it shows
==================  ===========================================================================================
tracking_tf.png     force-tracking transfer function desired -> measured (Welch, model scale): gain and delay
                    against frequency, coherence; the tower frequency and rotor 1P / 3P marked
error_split.png     the force-tracking error's parts (prediction, inversion, noise) over a close-up, and their
                    shares of the error variance; the oracle's J beside the test's
==================  ===========================================================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rthm_mj.diagnostics import apply_response
from rthm_mj.oracle import loading_response_of
from rthm_mj.result import HybridTestResult
from rthm_mj.viz.figures import _fitted, _run_figure, save_png

MARK_COLORS = {"1P": "tab:green", "3P": "tab:red", "tower": "k"}


def tracking_tf_figure(result: HybridTestResult):
    tf = result.metrics.get("transfer")
    if not tf:
        return None
    fig, ax = _run_figure(3, 1, size=(9.0, 7.5), sharex=True)
    f = np.asarray(tf["f_hz"])
    ax[0, 0].semilogx(f, tf["gain"], color="tab:orange")
    ax[0, 0].axhline(1.0, color="0.5", lw=0.8)
    ax[0, 0].set_ylabel("gain |measured / desired|")
    ax[1, 0].semilogx(f, tf["delay_ms"], color="tab:orange")
    ax[1, 0].axhline(0.0, color="0.5", lw=0.8)
    ax[1, 0].set_ylabel("delay [ms] (model)")
    ax[1, 0].set_ylim(-30, 30)
    ax[2, 0].semilogx(f, tf["coherence"], color="tab:orange")
    ax[2, 0].set_ylabel("coherence")
    ax[2, 0].set_xlabel("frequency [Hz] (model scale)")
    for a in ax[:, 0]:
        for name, m in tf.get("at", {}).items():
            a.axvline(
                m["f_hz"], color=MARK_COLORS.get(name, "0.3"), ls="--", lw=0.9, label=f"{name} {m['f_hz']:.2f} Hz"
            )
        a.grid(True, which="both", alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_title(f"force tracking, {result.config.get('name')} {result.config.get('compensator')}")
    return _fitted(fig)


def error_split_figure(result: HybridTestResult, width_model_s: float = 4.0):
    split = result.metrics.get("error_split")
    t = result.test
    if not split or "FMeasClean_[N]" not in t.channels:
        return None
    f, m, y, c = t["FDes_[N]"], t["FMeas_[N]"], t["FMeasClean_[N]"], t["FCmd_[N]"]
    target = apply_response(c, loading_response_of(result))
    time = t["Time_[s]"]
    mid = time[len(time) // 2]
    sel = (time >= mid) & (time <= mid + width_model_s)
    fig, ax = _run_figure(2, 1, size=(9.0, 6.5))
    a = ax[0, 0]
    for series, label in ((target - f, "prediction"), (y - target, "inversion"), (m - y, "noise")):
        a.plot(time[sel], series[sel] * 1e3, lw=0.9, label=label)
    a.plot(time[sel], (m - f)[sel] * 1e3, color="k", lw=1.2, label="total m - f")
    a.set_xlabel("time [s] (model)")
    a.set_ylabel("force error [mN]")
    a.legend(fontsize=8, ncol=4)
    b = ax[1, 0]
    names = ("prediction", "inversion", "noise")
    b.bar(names, [split[f"{n}_share"] * 100 for n in names], color=("tab:blue", "tab:orange", "tab:green"))
    b.set_ylabel("share of error variance [%]")
    title = f"total {split['total_rms_N'] * 1e3:.2f} mN rms"
    orc = result.metrics.get("oracle")
    if orc and "rot_thrust" in orc:
        th, tt = result.metrics["rot_thrust"], orc["rot_thrust"]
        title += f"; thrust J3 {th['J3_percent']:.3f} % (oracle {tt['J3_percent']:.3f} %)"
    b.set_title(title)
    return _fitted(fig)


def write_diagnostics_figures(result: HybridTestResult, out_dir: str | Path, dpi: int = 110) -> dict[str, Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, fig in (("tracking_tf", tracking_tf_figure(result)), ("error_split", error_split_figure(result))):
        if fig is None:
            continue
        paths[name] = out / f"{name}.png"
        save_png(fig, paths[name], dpi)
    return paths
