"""Margins of a grid of axes computed from their texts, without drawing: the layout of the run's figures.

``savefig`` draws a figure that has a layout engine twice (a dry draw for the layout, then the real one), and
constrained layout measures every artist (ticks, tick labels, legends) in each: for the 8 figures of one
``rthm run`` that was about 1 s of the 2.8 s they took. The room the axes need around them depends on a few texts,
all known before the draw: the titles, the axis labels, the tick labels (the locators' positions in the final
view, formatted as the draw formats them) and the axis offset texts. ``fit_margins`` measures those (font
metrics, no renderer), sets the figure's subplot parameters, and the figure is drawn once, with no layout engine.

Only plain grids of axes (``Figure.subplots``), with secondary axes and a suptitle, are fitted; other texts placed
freely in figure coordinates are not looked at. Lengths are in points (1/72 in)."""

from __future__ import annotations

import functools

import numpy as np

# matplotlib is imported in the functions (they run only when a figure is made): importing the figure modules
# stays free of it, as ``viz.figures._figure``

#: clearance between the outermost text and the figure's edge, and between neighbouring axes' texts [pt]
#: (constrained layout's default pad is 3 pt)
EDGE_PT = 4.0
#: line spacing of matplotlib's multi-line texts (``Text`` default)
LINE_SPACING = 1.2


@functools.lru_cache(maxsize=4096)
def _size(text: str, prop) -> tuple[float, float]:
    """(width, height) [pt] of ``text`` in font ``prop`` (FontProperties) as matplotlib lays it out: lines
    stacked at 1.2 line spacing."""
    from matplotlib.cbook import is_math_text
    from matplotlib.textpath import text_to_path

    if not text:
        return 0.0, 0.0
    lines = text.split("\n") if not is_math_text(text) else [text]
    line_h = float(text_to_path.get_text_width_height_descent("lp", prop, False)[1])
    widths = []
    for line in lines:
        lw, lh, _ = text_to_path.get_text_width_height_descent(line, prop, is_math_text(line))
        widths.append(float(lw))
        line_h = max(line_h, float(lh))
    return max(widths), line_h * (1 + LINE_SPACING * (len(lines) - 1))


def _text_size(artist) -> tuple[float, float]:
    if artist is None or not artist.get_visible():
        return 0.0, 0.0
    return _size(artist.get_text(), artist.get_fontproperties())


def _tick_labels(axis) -> list[tuple[float, str]]:
    """(position along the axis as a fraction of the view, text) of the tick labels the draw will write: the
    locators' positions inside the view, formatted as the draw formats them (all positions at once: a formatter's
    precision depends on them)."""
    scale = axis.get_transform()
    lo, hi = (float(v) for v in scale.transform(sorted(axis.get_view_interval())))
    out = []
    for locs, fmt in (
        (axis.get_majorticklocs(), axis.get_major_formatter()),
        (axis.get_minorticklocs(), axis.get_minor_formatter()),
    ):
        if not len(locs):
            continue
        frac = (scale.transform(np.asarray(locs, dtype=float)) - lo) / (hi - lo)
        labels = fmt.format_ticks(list(locs))
        out += [(float(f), s) for f, s in zip(frac, labels, strict=True) if -1e-9 <= f <= 1 + 1e-9 and s]
    return out


def _tick_side(axis, side: str) -> dict[str, float]:
    """Of ``axis``'s ticks on ``side``: "depth" away from the frame [pt] (tick and pad, without the labels), "w"
    and "h" of the widest / tallest label, "overhang" how far labels centred near the far end of the axis (right
    for x, top for y) reach beyond the frame."""
    import matplotlib as mpl
    from matplotlib.font_manager import FontProperties

    params = axis.get_tick_params()
    name = axis.axis_name
    rc = f"{name}tick.major"
    ticks = params.get(side, False)
    tick_len = mpl.rcParams[f"{rc}.size"] if ticks and mpl.rcParams[f"{name}tick.direction"] != "in" else 0.0
    out = {"depth": tick_len, "w": 0.0, "h": 0.0, "overhang": 0.0}
    if not params.get(f"label{side}", False):
        return out
    prop = FontProperties(size=mpl.rcParams[f"{name}tick.labelsize"])
    sizes = [(f, *_size(s, prop)) for f, s in _tick_labels(axis)]
    if sizes:
        out["depth"] += mpl.rcParams[f"{rc}.pad"]
        out["w"] = max(w for _, w, _ in sizes)
        out["h"] = max(h for _, _, h in sizes)
        pos = axis.axes.get_position()
        length = pos.width * axis.figure.get_figwidth() if name == "x" else pos.height * axis.figure.get_figheight()
        along = 0 if name == "x" else 1  # the label's extent along the axis: its width (x) or height (y)
        out["overhang"] = max(0.0, *(size[along] / 2 - (1.0 - f) * length * 72.0 for f, *size in sizes))
    return out


def _label(axis) -> float:
    """Depth [pt] of ``axis``'s label (its text height, the label is parallel to the axis) with its pad."""
    _, h = _text_size(axis.label)
    return h + axis.labelpad if h else 0.0


def _offset(axis) -> float:
    """Height [pt] of ``axis``'s offset text ("1e-5", "+2.5e3"), which sits beyond the axes' end."""
    import matplotlib as mpl
    from matplotlib.font_manager import FontProperties

    fmt = axis.get_major_formatter()
    text = fmt.get_offset() if hasattr(fmt, "get_offset") else ""
    if not text:
        return 0.0
    _, h = _size(text, FontProperties(size=mpl.rcParams[f"{axis.axis_name}tick.labelsize"]))
    return h + EDGE_PT


def _frame_sides(ax) -> dict[str, float]:
    """Room [pt] the ticks, tick labels, axis labels and offset texts of ``ax`` take beyond its frame."""
    # the y tick labels first: formatting them sets the offset text
    yl, yr = _tick_side(ax.yaxis, "left"), _tick_side(ax.yaxis, "right")
    xb, xt = _tick_side(ax.xaxis, "bottom"), _tick_side(ax.xaxis, "top")
    y_side = ax.yaxis.get_label_position()
    x_side = ax.xaxis.get_label_position()
    return {
        "left": yl["depth"] + yl["w"] + (_label(ax.yaxis) if y_side == "left" else 0.0),
        "right": max(yr["depth"] + yr["w"] + (_label(ax.yaxis) if y_side == "right" else 0.0), xb["overhang"]),
        "bottom": xb["depth"] + xb["h"] + (_label(ax.xaxis) if x_side == "bottom" else 0.0) + _offset(ax.xaxis),
        # what sits above the frame and pushes a title up (matplotlib's automatic title placement)
        "top": max(xt["depth"] + xt["h"] + (_label(ax.xaxis) if x_side == "top" else 0.0), _offset(ax.yaxis)),
        # the top y tick label, centred near the frame's top, reaches above it (a title passes above it)
        "top_overhang": max(yl["overhang"], yr["overhang"]),
    }


def needs(ax) -> dict[str, float]:
    """Room [pt] that axes ``ax`` (with its secondary axes) needs beyond its frame on each side for its texts."""
    import matplotlib as mpl

    sides = _frame_sides(ax)
    for child in ax.child_axes:  # secondary axes (e.g. the tower-top displacement in mm on the right)
        child.apply_aspect()  # a secondary axis takes its limits from its parent's here (else at the draw)
        for side, depth in _frame_sides(child).items():
            sides[side] = max(sides[side], depth)
    prop = ax.title.get_fontproperties()
    title = max(_size(ax.get_title(loc), prop)[1] for loc in ("center", "left", "right"))
    if title and sides["top"] == 0.0:
        _pin_titles(ax)
    if title:
        sides["top"] += title + mpl.rcParams["axes.titlepad"]
    sides["top"] = max(sides["top"], sides.pop("top_overhang"))
    return sides


def _pin_titles(ax) -> None:
    """Fix ``ax``'s titles on top of its frame, where matplotlib's automatic placement puts them when nothing
    (top tick labels, an offset text) sits above the frame: the draw then does not lay out the axes' tick labels
    once more only to find that out. ``set_title(..., y=1.0)`` is the public way to switch the automatic
    placement off; the texts and fonts stay the title defaults they were."""
    for loc in ("center", "left", "right"):
        text = ax.get_title(loc)
        if text:
            ax.set_title(text, loc=loc, y=1.0)


def fit_margins(fig, passes: int = 2) -> None:
    """Set ``fig``'s subplot parameters so that its grid of axes leaves room for every title, label and tick
    label (measured, not drawn), with ``EDGE_PT`` of clearance. Call it after the figure's content is complete.
    The tick locators choose their ticks by the axes' size, so the margins are measured again on the new size
    (``passes``; the second rarely changes anything)."""
    for _ in range(passes):
        _fit_once(fig)


def _fit_once(fig) -> None:
    grid = [(ax, ax.get_subplotspec()) for ax in fig.axes if ax.get_subplotspec() is not None]
    if not grid:
        return
    nrows, ncols = grid[0][1].get_gridspec().get_geometry()
    rows_top = [0.0] * nrows
    rows_bottom = [0.0] * nrows
    cols_left = [0.0] * ncols
    cols_right = [0.0] * ncols
    for ax, spec in grid:
        n = needs(ax)
        r0, r1 = spec.rowspan.start, spec.rowspan.stop - 1
        c0, c1 = spec.colspan.start, spec.colspan.stop - 1
        rows_top[r0] = max(rows_top[r0], n["top"])
        rows_bottom[r1] = max(rows_bottom[r1], n["bottom"])
        cols_left[c0] = max(cols_left[c0], n["left"])
        cols_right[c1] = max(cols_right[c1], n["right"])
    w_pt, h_pt = fig.get_figwidth() * 72.0, fig.get_figheight() * 72.0
    left, right = cols_left[0] + EDGE_PT, cols_right[-1] + EDGE_PT
    top, bottom = rows_top[0] + EDGE_PT, rows_bottom[-1] + EDGE_PT
    top += _suptitle(fig, h_pt)
    hgap = max((rows_bottom[i] + rows_top[i + 1] + EDGE_PT for i in range(nrows - 1)), default=0.0)
    wgap = max((cols_right[i] + cols_left[i + 1] + EDGE_PT for i in range(ncols - 1)), default=0.0)
    axes_h = (h_pt - top - bottom - (nrows - 1) * hgap) / nrows
    axes_w = (w_pt - left - right - (ncols - 1) * wgap) / ncols
    if axes_h <= 0 or axes_w <= 0:  # texts larger than the figure: keep matplotlib's defaults
        return
    fig.subplots_adjust(
        left=left / w_pt,
        right=1.0 - right / w_pt,
        bottom=bottom / h_pt,
        top=1.0 - top / h_pt,
        hspace=hgap / axes_h,
        wspace=wgap / axes_w,
    )


def _suptitle(fig, h_pt: float) -> float:
    """Put ``fig``'s suptitle (if any) ``EDGE_PT`` below the top edge; returns the room it takes [pt]."""
    import matplotlib as mpl
    from matplotlib.font_manager import FontProperties

    text = fig.get_suptitle()
    if not text:
        return 0.0
    prop = FontProperties(size=mpl.rcParams["figure.titlesize"], weight=mpl.rcParams["figure.titleweight"])
    fig.suptitle(text, y=1.0 - EDGE_PT / h_pt)  # its top (va="top", the default) there
    return _size(text, prop)[1] + EDGE_PT
