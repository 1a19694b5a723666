"""Legibility checks of a matplotlib figure, in display coordinates.

``problems(fig)`` lists what a reader would trip over:

* a legend box that covers a data point of its own axes (lines, markers, scatter points
  inside the axes' view);
* a text (title, axis label, tick label, legend text, annotation) that is cut by the figure's
  edge;
* an axis label without a unit in brackets, unless the quantity is dimensionless
  (``DIMENSIONLESS`` words), the label says ``[-]`` or the axis is categorical (every
  drawn tick label a word, not a number: a converter's name has no unit);
* one series (a line label) drawn in different colours in different panels.

``capture_figures`` (a context manager) collects every figure the product saves, so a test
can run a command as a user would and check every PNG it writes.
"""

from contextlib import contextmanager

import numpy as np
from matplotlib.collections import PathCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

DIMENSIONLESS = (
    "count",
    "scenarios",
    "ratio",
    "fraction",
    "cycles",
    "index",
    "bit",
    "register",
    "frequency of",
    "occupancy",
    "share",
    "probability",
    "samples",
)
EDGE_PX = 1.5  # a text may touch the edge by this much (antialiasing)


def _xy(line):
    return np.column_stack(
        [np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)]
    )


def _points(artist, ax):
    """Display coordinates of an artist's data points that lie inside the axes' view."""
    if isinstance(artist, Line2D):
        if not artist.get_visible():
            return np.empty((0, 2))
        xy = np.column_stack(
            [np.asarray(artist.get_xdata(), float), np.asarray(artist.get_ydata(), float)]
        )
        trans = artist.get_transform()
    elif isinstance(artist, PathCollection):
        xy = np.asarray(artist.get_offsets(), float)
        trans = artist.get_offset_transform()
    else:
        return np.empty((0, 2))
    if xy.size == 0:
        return np.empty((0, 2))
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    pts = trans.transform(xy)
    box = ax.get_window_extent()
    inside = (
        (pts[:, 0] >= box.x0)
        & (pts[:, 0] <= box.x1)
        & (pts[:, 1] >= box.y0)
        & (pts[:, 1] <= box.y1)
    )
    return pts[inside]


def _densify(line, ax, step_px=2.0):
    """Points along a drawn line (not only its vertices) every ~step_px pixels, so a
    legend over a straight segment between two far vertices counts."""
    if not isinstance(line, Line2D) or line.get_linestyle() in ("None", "none", "", " "):
        return _points(line, ax)
    xy = _xy(line)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) < 2:
        return _points(line, ax)
    pts = line.get_transform().transform(xy)
    seg = np.diff(pts, axis=0)
    n = np.maximum(1, (np.hypot(seg[:, 0], seg[:, 1]) / step_px).astype(int))
    n = np.minimum(n, 2000)
    dense = [pts[:-1][i] + seg[i] * (np.arange(k)[:, None] / k) for i, k in enumerate(n)]
    dense.append(pts[-1:])
    pts = np.concatenate(dense)
    box = ax.get_window_extent()
    inside = (
        (pts[:, 0] >= box.x0)
        & (pts[:, 0] <= box.x1)
        & (pts[:, 1] >= box.y0)
        & (pts[:, 1] <= box.y1)
    )
    return pts[inside]


def _legends(fig):
    """``(legend, axes whose data it must not cover, name)``: each axes' legend (over its
    own and its twins' data) and each figure legend (over every axes' data)."""
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is not None:
            # the legend may belong to this axes but cover a twin's data too
            twins = [a for a in fig.axes if a.bbox.bounds == ax.bbox.bounds]
            yield leg, twins, f"legend of axes {(ax.get_title() or ax.get_ylabel())!r}"
    for leg in fig.legends:
        yield leg, list(fig.axes), "figure legend"


def _legend_problems(fig, renderer):
    out = []
    for leg, covered, name in _legends(fig):
        if not leg.get_visible():
            continue
        box = leg.get_window_extent(renderer)
        for a in covered:
            for art in [*a.lines, *a.collections]:
                if (
                    art.get_label().startswith("_")
                    and isinstance(art, Line2D)
                    and art.get_alpha() == 0
                ):
                    continue
                pts = _densify(art, a)
                if len(pts) == 0:
                    continue
                hit = (
                    (pts[:, 0] > box.x0)
                    & (pts[:, 0] < box.x1)
                    & (pts[:, 1] > box.y0)
                    & (pts[:, 1] < box.y1)
                )
                if hit.any():
                    out.append(f"{name} covers {int(hit.sum())} point(s) of {art.get_label()!r}")
    return out


def _texts(fig):
    for ax in fig.axes:
        yield ax.title
        yield ax._left_title  # noqa: SLF001 - matplotlib keeps three titles
        yield ax._right_title  # noqa: SLF001
        yield ax.xaxis.label
        yield ax.yaxis.label
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            span = (hi - lo) * 1e-9
            for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
                if lo - span <= tick.get_loc() <= hi + span:  # drawn ticks only
                    yield tick.label1
                    yield tick.label2
        yield from ax.texts
        leg = ax.get_legend()
        if leg is not None:
            yield from leg.get_texts()
    for leg in fig.legends:
        yield from leg.get_texts()
    if fig._suptitle is not None:  # noqa: SLF001
        yield fig._suptitle  # noqa: SLF001
    yield from fig.texts


def _text_problems(fig, renderer):
    out = []
    w, h = fig.bbox.width, fig.bbox.height
    for t in _texts(fig):
        if not t.get_visible() or not t.get_text().strip():
            continue
        bb = t.get_window_extent(renderer)
        if bb.x0 < -EDGE_PX or bb.y0 < -EDGE_PX or bb.x1 > w + EDGE_PX or bb.y1 > h + EDGE_PX:
            out.append(f"text {t.get_text()!r} is cut by the figure's edge")
    return out


def _categorical(axis):
    """Every drawn tick label of ``axis`` is a word (no digit): the axis names categories."""
    lo, hi = sorted(axis.get_view_interval())
    texts = [
        t.label1.get_text()
        for t in axis.get_major_ticks()
        if lo <= t.get_loc() <= hi and t.label1.get_visible()
    ]
    texts = [t for t in texts if t.strip()]
    return bool(texts) and not any(ch.isdigit() for t in texts for ch in t)


def _unit_problems(fig):
    out = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        for label, axis in ((ax.get_xlabel(), ax.xaxis), (ax.get_ylabel(), ax.yaxis)):
            if _categorical(axis):
                continue
            text = label.strip()
            if not text:
                continue
            low = text.lower()
            if "[" in text and "]" in text:
                continue
            if any(word in low for word in DIMENSIONLESS):
                continue
            out.append(f"axis label {text!r} has no unit in brackets")
    return out


def _colour_problems(fig):
    seen = {}
    out = []
    for ax in fig.axes:
        for line in ax.lines:
            label = line.get_label()
            if not label or label.startswith("_"):
                continue
            c = to_rgba(line.get_color())
            if label in seen and not np.allclose(seen[label], c):
                out.append(f"series {label!r} drawn in two colours")
            seen.setdefault(label, c)
    return out


def problems(fig):
    """Everything :mod:`figcheck` finds wrong with ``fig`` (an empty list if nothing)."""
    if not hasattr(fig.canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    return [
        *_legend_problems(fig, renderer),
        *_text_problems(fig, renderer),
        *_unit_problems(fig),
        *_colour_problems(fig),
    ]


class _Found(list):
    def __init__(self):
        super().__init__()
        self.labels = []


@contextmanager
def capture_figures():
    """Collect ``(path, problems)`` of every figure saved inside the block (the product
    saves every figure with ``Figure.savefig``); ``found.labels[i]``: the labels of the
    i-th figure's lines and collections, for tests of what a figure shows."""
    found = _Found()
    original = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        found.append((str(fname), problems(self)))
        found.labels.append(
            [a.get_label() for ax in self.axes for a in [*ax.lines, *ax.collections]]
        )
        return original(self, fname, *args, **kwargs)

    Figure.savefig = savefig
    try:
        yield found
    finally:
        Figure.savefig = original
