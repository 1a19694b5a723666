"""The range analysis's files: ranges.md, ranges.json, ranges.csv and bits.png.

The rows come from ``rdc.analysis.ranges.table`` (one dict a register); this module only
formats them.
"""

import csv

import numpy as np

from rdc.io.output import write_json
from rdc.io.plots import new_figure

CSV_COLUMNS = (
    "register",
    "container",
    "format",
    "unit",
    "declared",
    "min",
    "max",
    "min_isr",
    "max_isr",
    "min_scenario",
    "max_scenario",
    "min_si",
    "max_si",
    "si_unit",
    "bits_used",
    "headroom_bits",
    "headroom_clamp_bits",
    "saturations",
    "wraps",
    "proposal",
)


def _si(v):
    return "-" if v is None else f"{v:.4g}"


def _opt(v):
    return "-" if v is None else str(v)


def markdown(rows, title, notes=(), against=None):
    """ranges.md: the table, then the float-twin comparison when given.

    Parameters
    ----------
    rows : list of dict
        The rows of ``rdc.analysis.ranges.table``.
    title : str
        The page's title.
    notes : sequence of str
        Lines put under the title.
    against : dict, optional
        The float-twin comparison (``rdc.analysis.ranges.against_float``).
    """
    sweep = any("min_scenario" in r for r in rows)
    out = [f"# {title}", ""] + [f"{n}" for n in notes] + [""]
    head = "| register | container | Q | unit | declared | min [LSB] | max [LSB] | min / max [SI]"
    head += " | bits used | headroom (container / clamp) | sat | wraps |"
    head += " min / max scenario |" if sweep else ""
    head += " proposal |"
    out += [head, head_rule(head)]
    for r in rows:
        si = f"{_si(r.get('min_si'))} / {_si(r.get('max_si'))} {r['si_unit'] or ''}".strip()
        cells = [
            f"`{r['register']}`",
            r["container"],
            r["format"],
            r["unit"],
            r["declared"],
            _opt(r["min"]),
            _opt(r["max"]),
            si,
            _opt(r["bits_used"]),
            f"{_opt(r['headroom_bits'])} / {_opt(r['headroom_clamp_bits'])}",
            str(r["saturations"]),
            str(r["wraps"]),
        ]
        if sweep:
            cells.append(f"{_opt(r.get('min_scenario'))} / {_opt(r.get('max_scenario'))}")
        cells.append(r["proposal"])
        out.append("| " + " | ".join(cells) + " |")
    if against:
        c = against["consequences"]
        out += ["", "## Against the float twin (same ISR inputs, open loop)", ""]
        out += [
            f"* angle estimate error: {c['angle_error_arcmin_max']:.4g} arcmin max, "
            f"{c['angle_error_arcmin_rms']:.4g} arcmin rms",
            f"* velocity estimate error: {c['velocity_error_rpm_rms']:.4g} rpm rms",
            f"* current command error: {c['current_error_a_rms']:.4g} A rms",
            "",
            "| register | max [LSB] | rms [LSB] | ISR of the max |",
            "|---|---|---|---|",
        ]
        for name, d in against.items():
            if name != "consequences":
                out.append(
                    f"| `{name}` | {d['max_lsb']:.4g} | {d['rms_lsb']:.4g} | {d['max_isr']} |"
                )
    return "\n".join(out) + "\n"


def head_rule(head):
    """The Markdown rule line under a header line.

    Parameters
    ----------
    head : str
        A Markdown table's header line.
    """
    return "|" + "---|" * (head.count("|") - 1)


def write_csv(path, rows):
    """ranges.csv: one row a register (the columns of ``rdc.analysis.ranges.table``).

    Parameters
    ----------
    path : pathlib.Path
        The CSV file.
    rows : list of dict
        The rows of ``rdc.analysis.ranges.table``.
    """
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in CSV_COLUMNS])


def json_data(rows, meta, against=None):
    """ranges.json: ``registers.<name>.{min, max, min_isr, max_isr, saturations, wraps,
    bits_used, headroom_bits, proposal, ...}`` plus ``meta`` and ``against_float``.

    Parameters
    ----------
    rows : list of dict
        The rows of ``rdc.analysis.ranges.table``.
    meta : dict
        The run's description (scenario, options).
    against : dict, optional
        The float-twin comparison.
    """
    regs = {}
    for r in rows:
        d = {k: v for k, v in r.items() if k not in ("register",)}
        regs[r["register"]] = d
    out = dict(meta)
    out["registers"] = regs
    if against is not None:
        out["against_float"] = against
    return out


def write_json_file(path, rows, meta, against=None):
    """Write :func:`json_data` to ``path`` (ranges.json).

    Parameters
    ----------
    path : pathlib.Path
        The JSON file.
    rows : list of dict
        The rows of ``rdc.analysis.ranges.table``.
    meta : dict
        The run's description.
    against : dict, optional
        The float-twin comparison.
    """
    write_json(path, json_data(rows, meta, against))


def bits_plot(rows, title, path):
    """bits.png: one row a register, one column a bit weight (bit length of |value|: 0 =
    zero, b = 2^(b-1)..2^b-1), colour the fraction of ISRs; the container's limit (black)
    and the proposal's (blue) marked, occupancy beyond the proposal in red.

    Parameters
    ----------
    rows : list of dict
        The rows of ``rdc.analysis.ranges.table``.
    title : str
        The figure's title.
    path : pathlib.Path
        The PNG file.
    """
    names = [r["register"] for r in rows]
    n = len(names)
    occ = np.zeros((n, 65))
    for i, r in enumerate(rows):
        h = np.asarray(r["hist"], np.float64)
        tot = h.sum()
        if tot > 0:
            occ[i, : h.size] = h / tot
    fig = new_figure(figsize=(11, 0.22 * n + 1.6))
    ax = fig.add_subplot(1, 1, 1)
    shown = np.where(occ > 0, np.log10(np.maximum(occ, 1e-12)), np.nan)
    im = ax.imshow(
        shown,
        aspect="auto",
        cmap="viridis",
        vmin=-7,
        vmax=0,
        interpolation="nearest",
        extent=(-0.5, 64.5, n - 0.5, -0.5),
    )
    for i, r in enumerate(rows):
        cont = int(r["container"][3:])
        ax.plot([cont + 0.5, cont + 0.5], [i - 0.45, i + 0.45], color="black", lw=2)
        det = r.get("proposal_detail") or {}
        limit = _proposal_magnitude_bits(det, r)
        if limit is not None:
            ax.plot([limit + 0.5, limit + 0.5], [i - 0.45, i + 0.45], color="tab:blue", lw=2)
            over = np.nonzero(occ[i, limit + 1 :] > 0)[0]
            for b in over + limit + 1:
                ax.add_patch(_rect(b, i))
    ax.set_yticks(range(n))
    ax.set_yticklabels(names, fontsize=7)
    ax.set_xlabel("bit length of |value| (0: zero; b: 2^(b-1) <= |v| < 2^b) [LSB]")
    ax.set_xlim(-0.5, 64.5)
    ax.set_title(title + "\nblack: container, blue: proposal, red: beyond the proposal")
    cb = fig.colorbar(im, ax=ax)
    cb.set_label("log10 fraction of ISRs")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def _proposal_magnitude_bits(det, row):
    """Magnitude bits (a signed word of B bits holds |v| up to B - 1 bits) of the
    proposal: the word length with its LSB shift, or the proposed container."""
    if det.get("kind") != "value":
        return None
    if "word_length" in det:
        return det["word_length"] - 1 + det["lsb_shift"]
    if det.get("container"):
        return int(det["container"][3:]) - 1
    return None


def _rect(b, i):
    from matplotlib.patches import Rectangle  # matplotlib: heavy, imported with the figure

    return Rectangle((b - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", lw=1.5)


def fmt_row(r):
    """A printed line of the command's short table.

    Parameters
    ----------
    r : dict
        A row of ``rdc.analysis.ranges.table``.
    """
    return (
        f"  {r['register']:<11} {r['container']:<6} used {r['bits_used']:>2} bits, "
        f"headroom {r['headroom_bits']:>2} (clamp {_opt(r['headroom_clamp_bits']):>2}), "
        f"sat {r['saturations']}  -> {r['proposal']}"
    )


def budget_markdown(rows):
    """The --budget table (``rdc.analysis.ranges.budget`` rows).

    Parameters
    ----------
    rows : list of dict
        The rows of ``rdc.analysis.ranges.budget``.
    """
    out = ["", "## Error budget (one source at its ideal setting at a time, closed loop)", ""]
    out += ["| source | ideal setting | angle error [arcmin rms] | velocity noise [rpm rms] "]
    out[-1] += "| share of angle error | share of velocity noise |"
    out += ["|---|---|---|---|---|---|"]
    for r in rows:
        pct = [
            ("-" if v is None else f"{100 * v:.3g} %")
            for v in (r["angle_share"], r["velocity_share"])
        ]
        out.append(
            f"| {r['source']} | {r['setting']} | {_si(r['angle_error_arcmin_rms'])} | "
            f"{_si(r['velocity_noise_rpm_rms'])} | {pct[0]} | {pct[1]} |"
        )
    return "\n".join(out) + "\n"


def budget_plot(rows, title, path):
    """budget.png: each source's share of the angle error and of the velocity noise.

    Parameters
    ----------
    rows : list of dict
        The rows of ``rdc.analysis.ranges.budget``.
    title : str
        The figure's title.
    path : pathlib.Path
        The PNG file.
    """
    src = [r for r in rows if r["angle_share"] is not None or r["velocity_share"] is not None]
    fig = new_figure(figsize=(8, 3.5))
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(src))
    ax.bar(x - 0.2, [100 * (r["angle_share"] or 0) for r in src], 0.4, label="angle error")
    ax.bar(x + 0.2, [100 * (r["velocity_share"] or 0) for r in src], 0.4, label="velocity noise")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{r['source']}\n({r['setting']})" for r in src], fontsize=8)
    ax.set_ylabel("share removed by the ideal setting [%]")
    ax.set_title(title)
    ax.axhline(0, color="black", lw=0.8)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
