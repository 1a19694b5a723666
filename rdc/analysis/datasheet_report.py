"""``rdc-emu datasheet``: the measured columns (``rdc.analysis.datasheet``), the AD2S1210 column
(``rdc.analysis.ad2s1210``), and the files: ``datasheet.md``, ``datasheet.json`` and the figures."""

import math
import os
import time

import numpy as np

from rdc import config
from rdc import scenario as scn
from rdc.analysis import ad2s1210, ds_common, ds_steps
from rdc.analysis import datasheet as ds
from rdc.analysis import loop_models as lm
from rdc.analysis import margins as mg
from rdc.fmt import finite_or_none
from rdc.io.plots import legend_outside, new_figure

PARTS = (ad2s1210.PART,)
FIGURES = ("accuracy.png", "ramp.png", "steps.png", "bandwidth.png")


def _part(option, value):
    if value is not None and value not in PARTS:
        raise scn.ScenarioError(option, value, "one of " + ", ".join(PARTS))


def _title(base):
    fw, adc = base["firmware"], base["adc"]
    return (
        f"{fw['rdc']} RDC, {fw['bandwidth_hz']:g} Hz, {fw['angle']} angle, "
        f"{adc['bits']}-bit ADC, {base['run']['isr_hz'] / 1e3:g} kHz ISR"
    )


def build_datasheet(sc, compare=None, match=None, plan=ds.DEFAULT_PLAN, processes=None):
    """The datasheet of scenario ``sc``: ``(json object, sheets)``; ``sheets`` maps a
    column name to its :class:`rdc.analysis.datasheet.Sheet` (for the figures).  ``match`` implies
    ``compare`` of the same part.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    compare : str, optional
        A part to put beside it (``"ad2s1210"``).
    match : str, optional
        A part whose loop the traditional RDC is tuned to (``"ad2s1210"``).
    plan : rdc.analysis.ds_common.Plan
        The measurement plan.
    processes : int, optional
        Worker processes (default: one per core).
    """
    _part("--compare", compare)
    _part("--match", match)
    base = ds_common.converter_scenario(sc)
    part = match or compare
    bits = ad2s1210.resolution_for(base["adc"]["bits"]) if part else None
    matched = ds.matched_scenario(base, bits) if match else None  # refused before measuring
    t0 = time.perf_counter()
    sheets = {"this firmware": ds.measure(base, plan, processes)}
    out = {
        "title": _title(base),
        "scenario": sc,
        "gains": {
            "kp": sheets["this firmware"].loop.kp,
            "ki": sheets["this firmware"].loop.ki,
            "kii": sheets["this firmware"].loop.kii,
        },  # fmt: skip
        "loop_type": 3 if sheets["this firmware"].loop.type3 else 2,
        "figures": sheets["this firmware"].figures,
    }
    if part:
        out["compare"] = {part: ad2s1210.figures(bits)}
    if match:
        name = f"traditional, matched to {part.upper()} {bits}-bit"
        sheets[name] = ds.measure(matched, plan, processes)
        lp = sheets[name].loop
        out["match"] = {
            part: {
                "resolution_bits": bits,
                "gains": {"kp": lp.kp, "ki": lp.ki, "kii": 0.0},
                "how": "firmware.rdc = traditional, K_I = Ka and K_P = Ka t1 (AD2S1210 "
                "Table 29): (K_P s + K_I) / s^2 = Ka (1 + s t1) / s^2; the lag pole 1/t2 "
                "has no counterpart in a PI + integrator (quantised gains above)",
                "figures": sheets[name].figures,
            }
        }
    out["runs"] = sum(s.runs for s in sheets.values())
    out["wall_s"] = time.perf_counter() - t0
    return finite_or_none(out), sheets


# --------------------------------------------------------------------------------------
# The table
# --------------------------------------------------------------------------------------


def fmt(v):
    """A figure's value for the table: 4 significant digits, dicts as ``a / b``.

    Parameters
    ----------
    v : float, dict or None
        The figure's value.
    """
    if v is None:
        return "n/a"
    if isinstance(v, dict):
        return " / ".join(fmt(x) for x in v.values())
    if isinstance(v, int):
        return str(v)
    if v == 0:
        return "0"
    if abs(v) >= 1e7 or abs(v) < 1e-3:
        return f"{v:.3e}"
    if abs(v) >= 1e4:
        digits = 3 - int(math.floor(math.log10(abs(v))))
        return f"{round(v, digits):,.0f}"
    return f"{v:.4g}"


def _compare_cell(e):
    pub, ana = e.get("published"), e.get("analytic")
    if pub is not None and ana is not None and fmt(pub) != fmt(ana):
        return f"{fmt(pub)} ({fmt(ana)})"
    if pub is None and ana is not None:
        return f"({fmt(ana)})"
    return fmt(e["value"])


def columns(obj):
    """(header, figures, cell formatter) per column of the table.

    Parameters
    ----------
    obj : dict
        The datasheet's JSON object (:func:`build_datasheet`).
    """
    cols = [("this firmware", obj["figures"], lambda e: fmt(e["value"]))]
    for part, m in obj.get("match", {}).items():
        cols.append(
            (f"traditional matched to {part.upper()}", m["figures"], lambda e: fmt(e["value"]))
        )
    for part, figs in obj.get("compare", {}).items():
        bits = figs["resolution_bits"]["value"]
        cols.append((f"{part.upper()} {bits}-bit, published (analytic)", figs, _compare_cell))
    return cols


def table(obj):
    """The specifications table (markdown): one row per figure, a note number per row.

    Parameters
    ----------
    obj : dict
        The datasheet's JSON object (:func:`build_datasheet`).
    """
    cols = columns(obj)
    head = "| Parameter | " + " | ".join(c[0] for c in cols) + " | Unit | Note |"
    lines = [head, "|---|" + "---|" * len(cols) + "---|---|"]
    for i, (key, label, unit) in enumerate(ds.ROWS, 1):
        cells = " | ".join(f(figs[key]) for _, figs, f in cols)
        lines.append(f"| {label} | {cells} | {unit} | {i} |")
    return "\n".join(lines) + "\n"


def markdown(obj):
    """datasheet.md of a data sheet: the table, then each figure's conditions.

    Parameters
    ----------
    obj : dict
        The data sheet (:func:`build_datasheet`).

    Returns
    -------
    str
    """
    cols = columns(obj)
    out = [
        f"# Datasheet: {obj['title']}",
        "",
        "Measured by `rdc-emu datasheet` on the bit-accurate firmware under prescribed motion "
        "(a resolver simulator); angles, rates and accelerations of the resolver signal "
        f"(electrical), speeds in rpm mechanical. Loop type {obj['loop_type']}; quantised "
        f"gains K_P = {obj['gains']['kp']:.6g} 1/s, K_I = {obj['gains']['ki']:.6g} 1/s^2, "
        f"K_II = {obj['gains']['kii']:.6g} 1/s^3. {obj['runs']} runs, {obj['wall_s']:.3g} s.",
        "",
        table(obj),
        "## Conditions",
        "",
    ]
    for i, (key, label, _) in enumerate(ds.ROWS, 1):
        out.append(f"{i}. **{label}**")
        for name, figs, _ in cols:
            out.append(f"   - *{name}*: {figs[key]['conditions']}")
    for m in obj.get("match", {}).values():
        g = m["gains"]
        out += [
            "",
            f"Matched column: {m['how']}: K_P = {g['kp']:.6g} 1/s, K_I = {g['ki']:.6g} 1/s^2.",
        ]
    out += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in FIGURES), ""]
    return "\n".join(out)


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------


_DEG = 180.0 / math.pi  # deg per rad, for the plots


def write_figures(dest, obj, sheets):
    """The figures of a data sheet in ``dest``: accuracy.png, ramp.png, steps.png and
    bandwidth.png.

    Parameters
    ----------
    dest : str
        Directory written into.
    obj : dict
        The data sheet (:func:`build_datasheet`).
    sheets : dict
        ``{column name: rdc.analysis.datasheet.Sheet}``.
    """
    _accuracy_figure(dest, sheets)
    _ramp_figure(dest, sheets)
    _steps_figure(dest, sheets)
    _bandwidth_figure(dest, obj, sheets)


def _accuracy_figure(dest, sheets):
    """Draw the accuracy over the turn (accuracy.png)."""
    fig = new_figure(figsize=(8, 4), layout="constrained")
    ax = fig.subplots()
    for name, sh in sheets.items():
        th, e = sh.data["accuracy"][0]
        ax.plot(np.degrees(th - th[0]), e, lw=0.7, label=name)
    ax.set_xlabel("electrical angle over the turn [deg]")
    ax.set_ylabel("P_RD - theta [arcmin]")
    ax.set_title("static accuracy, one slow turn")
    ax.grid(True, alpha=0.3)
    legend_outside(ax, "below")
    fig.savefig(os.path.join(dest, "accuracy.png"), dpi=110)


def _ramp_figure(dest, sheets):
    """Draw the lag under the Ka ramp (ramp.png)."""
    fig = new_figure(figsize=(8, 4), layout="constrained")
    ax = fig.subplots()
    dashed = False
    for name, sh in sheets.items():
        curves, a_e = sh.data["ramp"]
        t, lag = curves[0]
        (line,) = ax.plot(
            t * 1e3, lag * _DEG, lw=0.8, label=f"{name} ({a_e / (2 * math.pi):.4g} rps^2)"
        )
        if not sh.loop.type3:  # a type-2 loop's steady lag a / K_I
            ax.axhline(
                a_e / sh.loop.ki * _DEG,
                ls="--",
                lw=0.8,
                color=line.get_color(),
                label=f"{name}: steady lag a / K_I",
            )
            dashed = True
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("lag theta - P_RD [deg]")
    ax.set_title(
        "lag under a constant-acceleration ramp" + (" (dashed: a / K_I)" if dashed else "")
    )
    ax.grid(True, alpha=0.3)
    legend_outside(ax, "below")
    fig.savefig(os.path.join(dest, "ramp.png"), dpi=110)


def _steps_figure(dest, sheets):
    """Draw the settling after the steps (steps.png)."""
    fig = new_figure(figsize=(8, 7), layout="constrained")
    ax = fig.subplots(2, 1)
    band = config.LSB16_RAD * _DEG
    t_max = 0.0
    for name, sh in sheets.items():
        for key in ("settling_179_ms", "settling_1deg_ms"):
            t_max = max(t_max, *(v or 0.0 for v in sh.figures[key]["value"].values()))
        for a, step in zip(ax, (config.LARGE_STEP_DEG, config.SMALL_STEP_DEG), strict=True):
            t, y, cf, y_f = sh.data["steps"][step]
            t0 = ds_steps.step_start_s(sh.loop)
            m = t >= t0 - 1e-3
            tm = (t[m] - t0) * 1e3
            (line,) = a.semilogy(
                tm, np.abs(y[m] - y_f) * _DEG + 1e-9, lw=0.9, label=f"{name}, measured"
            )
            a.semilogy(
                tm,
                np.abs(cf[m] - y_f) * _DEG + 1e-9,
                "--",
                lw=0.9,
                color=line.get_color(),
                label=f"{name}, closed form",
            )
            a.set_xlim(-1.0, 1.5 * t_max + 1.0)
    for a, step in zip(ax, (config.LARGE_STEP_DEG, config.SMALL_STEP_DEG), strict=True):
        a.axhline(band, color="k", lw=0.6)
        a.axhline(config.BAND_DEG, color="k", lw=0.6, ls=":")
        a.set_ylim(band / 30, step * 2)
        a.set_ylabel("|P_RD - settled| [deg]")
        a.set_title(
            f"{step:g} deg step (black lines: 1 LSB of 16 bits, solid; {config.BAND_DEG:g} deg, "
            "dotted)"
        )
    ax[1].set_xlabel("time after the step [ms]")
    legend_outside(ax[1], "below", list(ax), ncols=2)
    fig.savefig(os.path.join(dest, "steps.png"), dpi=110)


def _bandwidth_figure(dest, obj, sheets):
    """Draw the position response (bandwidth.png)."""
    fig = new_figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    for name, sh in sheets.items():
        f, h = sh.data["bode"]
        ax.semilogx(f, mg.db(h), "o", ms=4, label=f"{name}, sine dwell")
        fa = np.geomspace(f[0] / 3, f[-1] * 2, 400)
        lp = sh.loop
        ha = lm.discrete_tracking_response(fa, lp.kp, lp.ki, lp.kii, lp.isr_hz)
        ax.semilogx(fa, mg.db(ha), "-", lw=0.8, label=f"{name}, implemented loop (analytic)")
    for part, figs in obj.get("compare", {}).items():
        bits = figs["resolution_bits"]["value"]
        fa = np.geomspace(10.0, 2e4, 400)
        ax.semilogx(fa, mg.db(ad2s1210.response(bits, fa)), "k--", lw=0.8,
                    label=f"{part.upper()} {bits}-bit, Table 29 transfer function")  # fmt: skip
    ax.axhline(-3.0, color="k", lw=0.5, ls=":")
    ax.set_ylim(-20, 6)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|P_RD / theta| [dB]")
    ax.set_title("position response (-3 dB bandwidth, peaking)")
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax, "below")
    fig.savefig(os.path.join(dest, "bandwidth.png"), dpi=110)
