"""The run's figures are laid out without a layout engine (``viz.layout``: margins measured from the texts, one
draw): every title, label and tick label lies inside the figure, the texts of stacked axes do not overlap, and the
margins are tight (no more than the clearance beyond the outermost text). On a synthetic result, on one stopped
early (two-line titles), on a real short run with its diagnostics figures, and on a sweep's summary figure."""

from __future__ import annotations

import pytest
from matplotlib.text import Text
from test_sweep_cli import _row
from test_viz_figures import _stopped
from test_viz_synthetic import synthetic_result

from rthm_mj import virtual_test
from rthm_mj.loadcases import load_case
from rthm_mj.oracle import attach_diagnostics
from rthm_mj.viz import diagnostics_figures as vd
from rthm_mj.viz import figures as vf
from rthm_mj.viz.layout import EDGE_PT
from rthm_mj.viz.sweep_figures import sweep_summary_figure

#: what a measured margin may differ from the drawn texts' (font hinting, rounding) [px at the figure's dpi]
SLACK_PX = 6.0


def _run_figures(result) -> dict:
    figs = {
        "forces": vf.forces_figure(result),
        "thrust": vf.thrust_figure(result),
        "thrust_psd": vf.thrust_psd_figure(result),
        "tower_top": vf.tower_top_figure(result),
        "sync_error": vf.sync_error_figure(result),
        "estimates": vf.estimates_figure(result.test),
        "comparison": vf.comparison_figure({"adaptive": result}),
    }
    return {k: f for k, f in figs.items() if f is not None}


def check_layout(name: str, fig) -> None:
    """The texts of every axes (its tight bbox: tick labels, axis labels, title, legend, secondary axes) inside
    the figure, no two axes' texts overlapping, and each side's margin no wider than the clearance needs."""
    assert fig.get_layout_engine() is None, f"{name}: a layout engine lays it out again at every draw"
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    edge_px = EDGE_PT * fig.dpi / 72.0
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
    names = [repr(ax.get_title() or ax.get_ylabel()) for ax in fig.axes]
    sup = [t for t in fig.findobj(Text) if fig.get_suptitle() and t.get_text() == fig.get_suptitle()]
    boxes += [t.get_window_extent(renderer) for t in sup[:1]]
    names += ["the suptitle"] * len(sup[:1])
    for what, b in zip(names, boxes, strict=True):
        inside = b.x0 >= box.x0 - 1 and b.y0 >= box.y0 - 1 and b.x1 <= box.x1 + 1 and b.y1 <= box.y1 + 1
        assert inside, f"{name}: texts of {what} leave the figure: {b} vs {box}"
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            overlap_x = min(a.x1, b.x1) - max(a.x0, b.x0)
            overlap_y = min(a.y1, b.y1) - max(a.y0, b.y0)
            assert overlap_x <= 1 or overlap_y <= 1, f"{name}: texts of axes {i} and {j} overlap: {a} / {b}"
    x0, y0 = min(b.x0 for b in boxes), min(b.y0 for b in boxes)
    x1, y1 = max(b.x1 for b in boxes), max(b.y1 for b in boxes)
    for side, gap in (("left", x0 - box.x0), ("bottom", y0 - box.y0), ("right", box.x1 - x1), ("top", box.y1 - y1)):
        assert gap <= edge_px + SLACK_PX, f"{name}: {side} margin {gap:.1f} px, texts need {edge_px:.1f} px"


@pytest.fixture(scope="module")
def real_result():
    """LC2, 30 s full scale, a 2 s identification, with the diagnostics the diagnostics figures plot."""
    cfg = load_case(2, duration_full_s=30.0, metrics_skip_full_s=5.0, identification_s=2.0)
    result = virtual_test.run_test(cfg)
    attach_diagnostics(result, cfg, oracle=False)
    return result


def test_synthetic_run_figures_are_laid_out():
    for name, fig in _run_figures(synthetic_result(4000)).items():
        check_layout(name, fig)


def test_stopped_run_figures_with_two_line_titles_are_laid_out():
    res = _stopped(synthetic_result(600), 300)
    figs = _run_figures(res)
    assert "\n" in figs["thrust"].axes[0].get_title()  # the status note: a second title line
    for name, fig in figs.items():
        check_layout(name, fig)


def test_real_run_and_diagnostics_figures_are_laid_out(real_result):
    figs = {**_run_figures(real_result)}
    figs["tracking_tf"] = vd.tracking_tf_figure(real_result)
    figs["error_split"] = vd.error_split_figure(real_result)
    assert figs["tracking_tf"] is not None and figs["error_split"] is not None
    for name, fig in figs.items():
        check_layout(name, fig)


def test_sweep_summary_figure_is_laid_out():
    rows = [_row(w, c, j, j + 1.0) for w in (8.0, 11.4, 18.0) for c, j in (("none", 4.0), ("adaptive", 1.0))]
    check_layout("sweep summary", sweep_summary_figure(rows + [_row(8.0, "none", None, None, "failed")]))


def test_the_check_sees_a_clipped_and_a_loose_layout():
    fig = vf.tower_top_figure(synthetic_result(600))
    fig.subplots_adjust(right=0.99)  # the secondary axis' label now leaves the figure
    with pytest.raises(AssertionError, match="leave the figure"):
        check_layout("clipped", fig)
    fig.subplots_adjust(left=0.3, right=0.8)  # room to spare on the left
    with pytest.raises(AssertionError, match="left margin"):
        check_layout("loose", fig)
