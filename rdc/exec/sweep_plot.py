"""``rdc-emu plot``: figures of a sweep's results (PNG).

* Two grid axes (``--x``, ``--y``): a heat map of the metric; every other axis is
  fixed by ``--where AXIS=VALUE`` or aggregated (``--agg``: mean, max or p95; the
  aggregation is named in the title).
* One grid axis (``--x``): the metric against it, a line per value of a second grid axis
  (``--y``) if given, aggregated over the rest.
* A Monte Carlo (random) axis as ``--x``: every scenario as a point, coloured by the
  metric over a second random axis ``--y`` (``--bins N``: a heat map of the aggregate per
  bin instead), or against the metric with one colour and one binned line per value of a
  grid axis ``--y``.
"""

import math
from pathlib import Path

import numpy as np

from rdc import scenario as scn
from rdc.exec.sweep_run import selected_columns
from rdc.exec.sweep_spec import SweepError
from rdc.io.plots import legend_outside, new_figure, wrapped

AGGREGATIONS = ("mean", "max", "p95")

#: Units of the metric columns (``rdc.exec.sweep_columns.METRIC_COLUMNS``), as
#: ``summary.json``'s table prints them; the saturation counters count events.
METRIC_UNITS = {
    "rise_time_s": "s",
    "overshoot_pct": "%",
    "settling_time_s": "s",
    "oscillation_cycles": "cycles",
    "err_rms": "rad, elec",
    "v_ripple_rms": "rad/s",
    "sat_adc": "events",
    "sat_demod": "events",
    "sat_vel": "events",
    "sat_acc": "events",
    "sat_cur": "events",
}


def axis_label(key):
    """A figure's label of a sweep axis or a metric column: the name and its unit in
    brackets (the schema's ``Field.unit`` for a scenario key, ``METRIC_UNITS`` for a
    metric; ``[-]`` for a dimensionless number); a word-valued key (``firmware.rdc``)
    as it is.

    Parameters
    ----------
    key : str
        ``section.key`` or a metric column.
    """
    if key in METRIC_UNITS:
        return f"{key} [{METRIC_UNITS[key]}]"
    section, _, name = key.partition(".")
    field = scn.FIELDS.get(section, {}).get(name)
    if field is None:
        return key
    if field.unit:
        return f"{key} [{field.unit}]"
    return key if field.kind in ("enum", "bool") else f"{key} [-]"


def _agg(values, how):
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return math.nan
    if how == "mean":
        return float(v.mean())
    if how == "max":
        return float(v.max())
    return float(np.percentile(v, 95))


def _numeric(values):
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def _parse_where(where, sweep, table):
    """``["AXIS=VALUE", ...]`` -> ``{axis: value}`` with VALUE matched to the axis's values."""
    out = {}
    axes = {a.key: a for a in sweep.axes}
    for item in where or ():
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or key not in axes:
            raise SweepError(
                "--where", item, "AXIS=VALUE with AXIS one of " + ", ".join(axes) or "(no axes)"
            )
        a = axes[key]
        if a.random:
            raise SweepError("--where", item, "a grid axis (random axes take no fixed value)")
        try:
            v = scn.parse_override(f"x.y={text}")[2]
        except scn.ScenarioError:
            v = text
        match = [x for x in a.values if x == v or (isinstance(x, float) and _close(x, v))]
        if not match:
            raise SweepError(
                "--where",
                item,
                f"one of the values of {key}: " + ", ".join(str(x) for x in a.values),
            )
        out[key] = match[0]
    return out


def _close(x, v):
    try:
        return math.isclose(x, float(v), rel_tol=1e-9, abs_tol=0.0)
    except (TypeError, ValueError):
        return False


def _cells(values, keys_x, keys_y, xs, ys, how):
    """``grid[r, c]``: the aggregate of ``values`` where ``xs == keys_x[c]`` and
    ``ys == keys_y[r]``."""
    grid = np.full((len(keys_y), len(keys_x)), np.nan)
    for r, yv in enumerate(keys_y):
        for c, xv in enumerate(keys_x):
            grid[r, c] = _agg(
                [m for m, a, b in zip(values, xs, ys, strict=True) if a == xv and b == yv], how
            )
    return grid


def _bin_edges(axis, vals, bins):
    lo, hi = min(vals), max(vals)
    if axis.kind == "loguniform" and lo > 0:
        return np.geomspace(lo, hi, bins + 1)
    return np.linspace(lo, hi, bins + 1)


def _binned(vals, edges):
    """Index of each value's bin (the last bin includes its upper edge)."""
    return np.clip(np.searchsorted(edges, vals, side="right") - 1, 0, len(edges) - 2)


def plot_results(sweep, table, metric, x=None, y=None, where=(), agg="mean", path=None, bins=None):
    """Draw ``metric`` of a results table into the PNG ``path``; returns ``path``.

    Grid axes: a line (or bars) over ``x``, a heat map over ``x`` and ``y``; the other
    grid axes are fixed by ``where`` or aggregated with ``agg``.  Random (Monte Carlo)
    axes: every scenario as a point; over two random axes coloured by the metric (or, with
    ``bins``, a heat map of the ``agg`` per bin); against a grid ``y``, one colour and one
    binned ``agg`` line per value of ``y``.

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    table : pyarrow.Table
        The results (``rdc.exec.sweep_store.read_results``).
    metric : str
        A numeric column.
    x, y : str or None
        Axes (None: chosen from the sweep).
    where : iterable of str
        ``AXIS=VALUE`` fixing other axes.
    agg : {"mean", "max", "p95"}
        How the other grid axes are aggregated.
    path : str or pathlib.Path
        The PNG file written.
    bins : int >= 1 or None
        Bins of a Monte Carlo heat map.
    """
    axes = {a.key: a for a in sweep.axes}
    numeric = [c for c in table.column_names if c not in ("index", "faults", "run.seed")]
    numeric = [c for c in numeric if c not in axes]
    if metric not in numeric:
        raise SweepError("--metric", metric, "one of " + ", ".join(numeric))
    if agg not in AGGREGATIONS:
        raise SweepError("--agg", agg, "one of " + ", ".join(AGGREGATIONS))
    if bins is not None and not (isinstance(bins, int) and 2 <= bins <= 100):
        raise SweepError("--bins", bins, "an integer in 2..100")
    for flag, k in (("--x", x), ("--y", y)):
        if k is not None and k not in axes:
            raise SweepError(flag, k, "an axis of the sweep: " + (", ".join(axes) or "(none)"))
    if x is None:
        grid = [a.key for a in sweep.axes if not a.random and len(a.values) > 1]
        x = grid[0] if grid else (sweep.axes[0].key if sweep.axes else None)
    if x is None:
        raise SweepError("--x", None, "an axis (this sweep has none)")
    if y == x:
        raise SweepError("--y", y, "an axis other than --x")
    xa, ya = axes[x], axes.get(y)
    if ya is not None and ya.random and not xa.random:
        xa, ya, x, y = ya, xa, y, x  # the random axis goes along x
    fixed = _parse_where(where, sweep, table)
    for k in (x, y):
        if k in fixed:
            raise SweepError("--where", k, "an axis other than --x and --y")
    data = {c: table.column(c).to_pylist() for c in table.column_names}
    keep = [i for i in range(table.num_rows) if all(data[k][i] == v for k, v in fixed.items())]
    mval = [data[metric][i] for i in keep]
    xs = [data[x][i] for i in keep]
    ys = [data[y][i] for i in keep] if y else None
    others = [a.key for a in sweep.axes if a.key not in (x, y) and a.key not in fixed]
    if not xa.random:
        others = [k for k in others if not axes[k].random] + [k for k in others if axes[k].random]
    fixed_txt = ", ".join(f"{k} = {v}" for k, v in fixed.items())
    how = f"{agg} over {', '.join(others)}" if others else ""
    fig = new_figure(figsize=(9.5, 5.0), layout="constrained")
    ax = fig.subplots()
    ylabel = axis_label(metric)
    if not xa.random and ya is None:
        vals = [_agg([m for m, a in zip(mval, xs, strict=True) if a == v], agg) for v in xa.values]
        if _numeric(xa.values):
            ax.plot(xa.values, vals, "o-")
            _logscale(ax, xa, "x")
        else:
            ax.bar([str(v) for v in xa.values], vals)
    elif not xa.random:
        grid = _cells(mval, xa.values, ya.values, xs, ys, agg)
        _heat(fig, ax, grid, [_tick(v) for v in xa.values], [_tick(v) for v in ya.values], metric)
        ylabel = axis_label(y)
    elif ya is not None and ya.random:
        if bins:
            ex, ey = _bin_edges(xa, xs, bins), _bin_edges(ya, ys, bins)
            bx, by = _binned(xs, ex), _binned(ys, ey)
            grid = _cells(mval, range(bins), range(bins), list(bx), list(by), agg)
            _heat(
                fig,
                ax,
                grid,
                [_tick(float(v)) for v in (ex[:-1] + ex[1:]) / 2],
                [_tick(float(v)) for v in (ey[:-1] + ey[1:]) / 2],
                metric,
            )
            how = f"{agg} per bin" + (f" and over {', '.join(others)}" if others else "")
        else:
            cval = np.array([v if v is not None else np.nan for v in mval], float)
            sca = ax.scatter(xs, ys, c=cval, s=14, cmap="viridis")
            fig.colorbar(sca, ax=ax, label=axis_label(metric))
            _logscale(ax, xa, "x")
            _logscale(ax, ya, "y")
            how = "every scenario"
        ylabel = axis_label(y)
    else:
        groups = [None] if ya is None else list(ya.values)
        edges = _bin_edges(xa, xs, bins or 10)
        centres = (edges[:-1] + edges[1:]) / 2
        bx = _binned(xs, edges)
        for g in groups:
            sel = [j for j in range(len(xs)) if g is None or ys[j] == g]
            label = "every scenario" if g is None else f"{y} = {g}"
            pts = ax.scatter(
                [xs[j] for j in sel], [mval[j] for j in sel], s=8, alpha=0.45, label=label
            )
            line = [_agg([mval[j] for j in sel if bx[j] == b], agg) for b in range(len(centres))]
            ax.plot(
                centres,
                line,
                "-",
                color=pts.get_facecolor()[0][:3],
                lw=2,
                label=f"{agg} per bin" + ("" if g is None else f" ({g})"),
            )
        legend_outside(ax, "right")
        _logscale(ax, xa, "x")
        how = f"points: every scenario; lines: {agg} per bin" + (
            f" (over {', '.join(others)})" if others else ""
        )
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(ylabel)
    parts = [p for p in (fixed_txt, how) if p]
    ax.set_title(wrapped(metric + (f" ({'; '.join(parts)})" if parts else ""), 80), fontsize=10)
    if not ax.images:  # no grid lines across a heat map
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    return path


def _logscale(ax, axis, which):
    if axis.kind in ("log", "loguniform"):
        (ax.set_xscale if which == "x" else ax.set_yscale)("log")


def _heat(fig, ax, grid, xticks, yticks, metric):
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xticks)), xticks, rotation=45)
    ax.set_yticks(range(len(yticks)), yticks)
    fig.colorbar(im, ax=ax, label=axis_label(metric))
    if grid.size <= 100:  # small maps carry their numbers
        for r in range(grid.shape[0]):
            for c in range(grid.shape[1]):
                if math.isfinite(grid[r, c]):
                    ax.text(
                        c, r, f"{grid[r, c]:.3g}", ha="center", va="center", fontsize=7, color="w"
                    )


def _tick(v):
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def default_figure(out, sweep, table):
    """``DIR/sweep.png``: the first selected metric over the first one or two axes.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep directory.
    sweep : rdc.exec.sweep_spec.Sweep
    table : pyarrow.Table
        Its results.
    """
    metric = next((c for c in selected_columns(sweep.metrics) if c != "faults"), None)
    grid = [a.key for a in sweep.axes if not a.random and len(a.values) > 1]
    rnd = [a.key for a in sweep.axes if a.random]
    if metric is None or table.num_rows == 0 or not (grid or rnd):
        return None  # nothing to draw: no numeric metric, or no axis that varies
    if len(grid) >= 2:
        x, y = grid[-1], grid[-2]
    elif grid and rnd:
        x, y = rnd[0], grid[0]  # the metric against the draw, a colour per grid value
    elif grid:
        x, y = grid[0], None
    else:
        x, y = rnd[0], (rnd[1] if len(rnd) > 1 else None)
    return plot_results(sweep, table, metric, x, y, path=Path(out) / "sweep.png")
