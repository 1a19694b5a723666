"""matplotlib figures (PNG, no display needed)."""

import math
import textwrap

import numpy as np

from rdc.config import RPM_PER_RAD_S as RPM

# Points per plotted line at most: a min and a max per pixel column of the 990-pixel-wide
# PNG (the axes are narrower).  Drawing 30 s of trace whole (480,000 points a line) took
# 4.9 s; decimated, 0.4 s, most of it matplotlib's floor for this figure.
MAX_PLOT_POINTS = 2000


# Rows of a series read at a time by ``envelope_blocks`` (a streamed trace is read from
# disk in blocks of this size: rdc.io.stream).
BLOCK_ROWS = 1 << 18


def envelope(t, y, max_points=MAX_PLOT_POINTS):
    """``(t, y)`` decimated to at most ``max_points`` points keeping every bin's minimum and
    maximum (in time order), so peaks and ripple stay visible.  Short series are returned
    unchanged.

    Parameters
    ----------
    t, y : array_like, shape (n,)
        The series (``t`` in any unit).
    max_points : int >= 2
        Points kept at most.
    """
    t = np.asarray(t)
    y = np.asarray(y)
    n = y.size
    if n <= max_points or max_points // 2 < 1:
        return t, y
    return envelope_blocks(n, lambda a, b: t[a:b], lambda a, b: y[a:b], max_points)


def envelope_blocks(n, read_t, read_y, max_points=MAX_PLOT_POINTS, block_rows=BLOCK_ROWS):
    """``envelope`` of a series of ``n > max_points`` points read in blocks of about
    ``block_rows``: ``read_t(a, b)`` and ``read_y(a, b)`` give points ``a .. b - 1``.  The
    same points as ``envelope`` of the whole series (each bin is reduced on its own; the
    last bins are padded with the last point, as there).

    Parameters
    ----------
    n : int > max_points
        Points of the series.
    read_t, read_y : callable
        The time and value blocks.
    max_points : int >= 2
        Points kept at most.
    block_rows : int >= 1
        Points read at a time (whole bins).
    """
    bins = max_points // 2
    width = -(-n // bins)  # samples per bin; the last bins may be short or padding only
    per = max(1, block_rows // width)
    t_last, y_last = read_t(n - 1, n), read_y(n - 1, n)
    ts, ys = [], []
    for b0 in range(0, bins, per):
        b1 = min(bins, b0 + per)
        a, b = b0 * width, b1 * width
        yb, tb = read_y(min(a, n), min(b, n)), read_t(min(a, n), min(b, n))
        pad = (b - a) - yb.size
        if pad:
            yb = np.concatenate([yb, np.repeat(y_last, pad)])
            tb = np.concatenate([tb, np.repeat(t_last, pad)])
        rows = yb.reshape(b1 - b0, width)
        base = np.arange(b1 - b0) * width
        lo = base + np.argmin(rows, axis=1)
        hi = base + np.argmax(rows, axis=1)
        idx = np.sort(np.stack([lo, hi], axis=1), axis=1).reshape(-1)
        ts.append(tb[idx])  # a padding index stands for the last point, as clipped there
        ys.append(yb[idx])
    return np.concatenate(ts), np.concatenate(ys)


def new_figure(**kw):
    """A matplotlib Figure on the Agg canvas, without pyplot (whose import and global
    figure registry cost ~0.2 s at start-up; nothing needs closing).  With
    ``layout="constrained"`` the layout makes room for :func:`legend_outside`.

    Parameters
    ----------
    **kw
        Passed to ``matplotlib.figure.Figure`` (``figsize``, ``layout``, ...).
    """
    # matplotlib on first use: its import costs ~0.2 s, and most commands draw nothing
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # (matplotlib: as above)

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


# The series of the model's run plot: name -> (columns, the series from their blocks).
_SERIES = {
    "pos_err_deg": (("p_est", "theta"), lambda p, th: (p - th) * 180 / math.pi),
    "err_deg": (("err",), lambda e: e * 180 / math.pi),
    "v_cmd_rpm": (("v_cmd",), lambda v: v * RPM),
    "v_est_rpm": (("v_est",), lambda v: v * RPM),
    "omega_rpm": (("omega",), lambda v: v * RPM),
    "iq_cmd": (("iq_cmd",), lambda v: v),
    "iq": (("iq",), lambda v: v),
    "td": (("td",), lambda v: v),
}


def _reader(trace):
    """``(n, read(name, a, b))`` of a trace: a dict of arrays, or a streamed trace
    (``rdc.io.stream.StreamedTrace``: read from disk in blocks)."""
    if hasattr(trace, "read"):
        return trace.n_rows, trace.read
    return np.asarray(trace["t"]).size, lambda name, a, b: np.asarray(trace[name])[a:b]


def legend_outside(ax, where="right", axes=None, fontsize=8, ncols=1):
    """A legend that covers no data: beside ``ax`` (``where="right"``), in a row above it
    (``"above"``), or under every panel of the figure (``"below"``, a figure legend).
    Its entries are those of ``axes`` (default ``[ax]``; a twin's too), one per label.
    The figure needs ``layout="constrained"`` (:func:`new_figure`), which makes room.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes the legend belongs to.
    where : {"right", "above", "below"}
        Its place.
    axes : list of matplotlib.axes.Axes or None
        The axes whose labelled artists it lists.
    fontsize : float > 0
        [pt]
    ncols : int >= 1
        Columns (``"above"``: one per entry).

    Returns
    -------
    matplotlib.legend.Legend or None
        None when nothing is labelled.
    """
    handles, labels = [], []
    for a in axes or [ax]:
        for h, lab in zip(*a.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if not handles:
        return None
    kw = dict(fontsize=fontsize, markerscale=1.0)
    if where == "right":
        return ax.legend(
            handles,
            labels,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            borderaxespad=0.0,
            ncols=ncols,
            **kw,
        )
    if where == "above":
        return ax.legend(
            handles,
            labels,
            loc="lower left",
            bbox_to_anchor=(0.0, 1.01),
            borderaxespad=0.0,
            ncols=len(handles),
            frameon=False,
            **kw,
        )
    if where == "below":
        return ax.figure.legend(handles, labels, loc="outside lower center", ncols=ncols, **kw)
    raise ValueError(f"where = {where!r}: one of right, above, below")


def wrapped(title, width=90):
    """``title`` broken into lines of at most ``width`` characters (a long sweep or file
    name would run over the figure's edge).

    Parameters
    ----------
    title : str
        The text.
    width : int >= 1
        Characters a line at most.
    """
    return "\n".join(textwrap.wrap(title, width)) or title


def run_plot(trace, title, path):
    """Speed, current and tracking-error panels of a run, saved as PNG at ``path``; each
    line drawn from its min/max ``envelope``, each panel's legend above it.

    A C firmware's trace (``rdc.sil``, no ``err`` column) gives speed and current panels,
    and the position error only when it reported estimates (``v_est``).  A streamed trace
    (``rdc.io.stream``) is read from disk in blocks of ``BLOCK_ROWS`` rows.

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        SI trace columns (``t`` [s], ``omega`` [rad/s], ``iq`` [A], ...).
    title : str
    path : str
        The PNG file written.
    """
    if "err" not in trace:
        _run_plot_c(trace, title, path)
        return
    n, read = _reader(trace)

    def read_t(a, b):
        return read("t", a, b) * 1e3

    env = {}
    td_max = 0.0
    for name, (cols, f) in _SERIES.items():

        def read_y(a, b, cols=cols, f=f):
            return f(*(read(c, a, b) for c in cols))

        if n <= MAX_PLOT_POINTS:
            env[name] = (read_t(0, n), read_y(0, n))
        else:
            env[name] = envelope_blocks(n, read_t, read_y)
        if name == "td":  # the envelope keeps every bin's extremes: its max is the series'
            td_max = float(np.abs(env[name][1]).max()) if n else 0.0
    fig = new_figure(figsize=(9, 8.5), layout="constrained")
    ax = fig.subplots(3, 1, sharex=True)
    ax[0].plot(*env["v_cmd_rpm"], "k--", lw=1, label="command")
    ax[0].plot(*env["v_est_rpm"], lw=0.8, alpha=0.7, label="firmware estimate v_est")
    ax[0].plot(*env["omega_rpm"], lw=1.4, label="true speed omega", zorder=3)
    ax[0].set_ylabel("speed [rpm]")
    ax[1].plot(*env["iq_cmd"], lw=0.8, label="i_q command")
    ax[1].plot(*env["iq"], lw=1.2, label="i_q")
    panel = [ax[1]]
    if td_max > 0:
        tw = ax[1].twinx()
        tw.plot(*env["td"], "k:", lw=1, label="load torque T_D")
        tw.set_ylabel("load torque T_D [Nm]")
        panel.append(tw)
    ax[1].set_ylabel("current [A]")
    ax[2].plot(*env["err_deg"], lw=0.8, label="tracking error P_RES - P_RD (elec)")
    ax[2].plot(*env["pos_err_deg"], lw=0.8, label="position error p_est - theta (mech)")
    ax[2].set_ylabel("angle [deg]")
    ax[2].set_xlabel("time [ms]")
    for a, axes in zip(ax, ([ax[0]], panel, [ax[2]]), strict=True):
        a.grid(True, alpha=0.3)
        legend_outside(a, "above", axes)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)


def _run_plot_c(trace, title, path):
    """``run_plot`` of a C firmware's trace: speed, current and (with estimates)
    position-error panels."""
    t = trace["t"] * 1e3
    est = "v_est" in trace
    fig = new_figure(figsize=(9, 8.5 if est else 6.5), layout="constrained")
    ax = fig.subplots(3 if est else 2, 1, sharex=True)
    ax[0].plot(*envelope(t, trace["v_cmd"] * RPM), "k--", lw=1, label="command")
    if est:
        ax[0].plot(*envelope(t, trace["v_est"] * RPM), lw=0.8, alpha=0.7, label="firmware v_est")
    ax[0].plot(*envelope(t, trace["omega"] * RPM), lw=1.4, label="true speed omega", zorder=3)
    ax[0].set_ylabel("speed [rpm]")
    ax[1].plot(*envelope(t, trace["iq_cmd"]), lw=0.8, label="i_q command")
    ax[1].plot(*envelope(t, trace["iq"]), lw=1.2, label="i_q")
    ax[1].set_ylabel("current [A]")
    if est:
        err = (np.asarray(trace["p_est"]) - trace["theta"]) * 180 / math.pi
        ax[2].plot(*envelope(t, err), lw=0.8, label="position error p_est - theta (mech)")
        ax[2].set_ylabel("angle [deg]")
    ax[-1].set_xlabel("time [ms]")
    for a in ax:
        a.grid(True, alpha=0.3)
        legend_outside(a, "above")
    fig.suptitle(title)
    fig.savefig(path, dpi=110)


def capture_plot(trace, regs, title, path, skip_s=0.0, pole_pairs=1):
    """``rdc-emu capture``'s plot.png: what a capture has (no plant, no current loop).
    With a reference angle (finite ``theta``): the speed estimate against the reference's
    derivative and the electrical angle error (the first ``skip_s``, the tracking loop's
    start-up, shaded); without, the estimates alone.  Last panel: the demodulated SIN and
    COS envelopes.  Every line from its min/max ``envelope``.

    Parameters
    ----------
    trace : dict of str to numpy.ndarray
        The capture's SI trace (``rdc.analysis.capture.trace_from_registers``).
    regs : numpy structured array
        Every register after every ISR (``sin_res``, ``cos_res``: Q31 envelopes).
    title : str
    path : str
        The PNG file written.
    skip_s : float >= 0
        Start-up left out of the statistics [s].
    pole_pairs : int >= 1
        Electrical turns per mechanical turn (the error is drawn electrical, as the
        statistics are).
    """
    t = np.asarray(trace["t"])
    tm = t * 1e3
    theta = np.asarray(trace["theta"])
    ref = bool(np.any(np.isfinite(theta)))
    fig = new_figure(figsize=(9, 8.5 if ref else 6.5), layout="constrained")
    ax = fig.subplots(3 if ref else 2, 1, sharex=True)
    ax[0].plot(*envelope(tm, np.asarray(trace["v_est"]) * RPM), lw=0.9, label="estimate v_est")
    if ref:
        ax[0].plot(
            *envelope(tm, np.asarray(trace["omega"]) * RPM),
            "k--",
            lw=1.0,
            label="reference d(angle)/dt",
        )
        e = pole_pairs * (np.asarray(trace["p_est"]) - theta)
        e = (e + math.pi) % (2 * math.pi) - math.pi  # wrapped, electrical
        late = (t >= t[0] + skip_s) & np.isfinite(e)
        e = (e - (np.mean(e[late]) if late.any() else 0.0)) * (180 / math.pi * 60)
        ax[1].plot(
            *envelope(tm, e),
            lw=0.8,
            color="tab:red",
            label="angle error pp (p_est - reference), mean removed",
        )
        ax[1].set_ylabel("angle error [arcmin, elec]")
        if skip_s > 0:
            ax[1].axvspan(
                tm[0],
                tm[0] + skip_s * 1e3,
                color="0.85",
                lw=0,
                label=f"start-up ({skip_s * 1e3:g} ms, left out of the statistics)",
            )
    ax[0].set_ylabel("speed [rpm]")
    env = ax[-1]
    env.plot(*envelope(tm, regs["sin_res"] / 2.0**31), lw=0.8, label="SIN envelope sin_res")
    env.plot(*envelope(tm, regs["cos_res"] / 2.0**31), lw=0.8, label="COS envelope cos_res")
    env.set_ylabel("envelope [FS]")
    env.set_xlabel("time [ms]")
    for a in ax:
        a.grid(True, alpha=0.3)
        legend_outside(a, "above")
    fig.suptitle(wrapped(title))
    fig.savefig(path, dpi=110)


def bode_plot(f, curves, title, path, ylabel="magnitude [dB]", marks=None):
    """Bode plot: ``curves`` is a list of (label, complex response, style) sampled at ``f``,
    or (label, f_curve, h, style) for a curve with its own frequencies, or
    (label, f_curve, h, style, reliable) with a boolean mask: unreliable points are drawn
    as hollow markers of the same colour, labelled as such.  A curve has one colour in
    both panels; the legend lies under the panels.  ``marks`` (an open loop's
    ``rdc.analysis.margins.margin_marks``) adds the 0 dB and -180 deg lines, the
    crossover, the phase margin and the gain margin (or that no phase crossover lies in
    the measured range); a list of them, one per curve (None: not marked), marks several
    open loops, each in its curve's colour and named by its label.

    Parameters
    ----------
    f : array_like
        [Hz] The frequencies of the curves without their own.
    curves : list of tuple
        As above.
    title : str
    path : str
        The PNG file written.
    ylabel : str
        The magnitude axis label.
    marks : dict or list of (dict or None) or None
        The margins to mark (of the one open loop, or of each curve).
    """
    fig = new_figure(figsize=(9, 8), layout="constrained")
    ax = fig.subplots(2, 1, sharex=True)
    drawn = []  # (label, colour) of each curve
    for c in curves:
        ok = None
        if len(c) == 5:
            label, fc, h, style, ok = c
        elif len(c) == 4:
            label, fc, h, style = c
        else:
            label, h, style = c
            fc = f
        h = np.asarray(h)
        fc = np.asarray(fc)
        mag = 20 * np.log10(np.abs(h))
        ph = np.degrees(np.unwrap(np.angle(h)))
        if ok is None or np.all(ok):
            (line,) = ax[0].semilogx(fc, mag, style, label=label, lw=1.2, ms=4)
            ax[1].semilogx(fc, ph, style, color=line.get_color(), lw=1.2, ms=4)
            drawn.append((label, line.get_color()))
            continue
        ok = np.asarray(ok, bool)
        (line,) = ax[0].semilogx(fc[ok], mag[ok], style, label=label, lw=1.2, ms=4)
        ax[1].semilogx(fc[ok], ph[ok], style, color=line.get_color(), lw=1.2, ms=4)
        drawn.append((label, line.get_color()))
        hollow = dict(ls="none", marker="o", mfc="none", color=line.get_color(), ms=5)
        ax[0].semilogx(
            fc[~ok],
            mag[~ok],
            label=f"{label}: unreliable points (hollow: change at half the excitation)",
            **hollow,
        )
        ax[1].semilogx(fc[~ok], ph[~ok], **hollow)
    if isinstance(marks, dict):
        _margin_marks(ax, marks)
    elif marks is not None:
        for m, (label, colour) in zip(marks, drawn, strict=False):
            if m is not None:
                _margin_marks(ax, m, colour, label.split(",")[0])
    ax[0].set_ylabel(ylabel)
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    labels = [lab for a in ax for lab in a.get_legend_handles_labels()[1]]
    legend_outside(ax[0], "below", list(ax), ncols=2 if max(map(len, labels)) < 55 else 1)
    fig.suptitle(wrapped(title))
    fig.savefig(path, dpi=110)


def _margin_marks(ax, m, colour=None, name=None):
    """The open loop's margins on a Bode plot's panels ``ax`` (magnitude, phase): in black,
    red and purple, or with ``colour`` (its curve's) all in that colour, the labels
    starting with ``name``."""
    ax[0].axhline(0.0, color="0.4", lw=0.8, zorder=1)
    ax[1].axhline(-180.0, color="0.4", lw=0.8, zorder=1)
    pre = f"{name}: " if name else ""
    fc, pm = m.get("crossover_hz"), m.get("phase_margin_deg")
    top = m.get("measured_to_hz")
    if fc is not None:
        for a in ax:
            a.axvline(fc, color=colour or "k", ls=":", lw=1.0, label=f"{pre}crossover {fc:.4g} Hz")
        if pm is not None:
            ax[1].plot(
                [fc, fc],
                [-180.0, pm - 180.0],
                color=colour or "tab:red",
                lw=3,
                alpha=0.7,
                solid_capstyle="butt",
                label=f"{pre}phase margin {pm:.3g} deg",
            )
    else:
        ax[0].plot([], [], " ", label=f"{pre}no 0 dB crossing below {top:.4g} Hz: no crossover")
    f180, gm = m.get("phase_crossover_hz"), m.get("gain_margin_db")
    if f180 is not None and gm is not None:
        ax[0].plot(
            [f180, f180],
            [-gm, 0.0],
            color=colour or "tab:purple",
            lw=3,
            alpha=0.8 if colour is None else 0.45,
            solid_capstyle="butt",
            label=f"{pre}gain margin {gm:.3g} dB at {f180:.4g} Hz",
        )
    elif top is not None:
        ax[1].plot(
            [],
            [],
            " ",
            label=f"{pre}gain margin not measured: no phase crossover (-180 deg) below "
            f"{top:.4g} Hz",
        )


def time_plot(series, title, path, ylabel, xlabel="time [ms]"):
    """Overlay of (label, t [s], y, style) series, the legend beside the axes.

    Parameters
    ----------
    series : list of tuple
        ``(label, t [s], y, style)``.
    title : str
    path : str
        The PNG file written.
    ylabel, xlabel : str
        Axis labels.
    """
    fig = new_figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.subplots(1, 1)
    for label, t, y, style in series:
        ax.plot(t * 1e3, y, style, label=label, lw=1.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    legend_outside(ax, "right")
    ax.set_title(wrapped(title, 70))
    fig.savefig(path, dpi=110)
