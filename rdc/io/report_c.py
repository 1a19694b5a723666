"""summary.json, the printed table and plot.png of a run with C firmware."""

import math

from rdc.io.plots import RPM, envelope, new_figure
from rdc.io.summary import _fmt


def summarize_c(result):
    """The summary.json dictionary of a finished C-firmware run: the model's, without what
    only the model's registers give (gains, saturation counters, named faults, err rms),
    with ``firmware_c`` (sources, their SHA-256, the compiler command, ns per ISR, the
    fault bits of the last ISR and of any ISR)."""
    m = result.model
    sc = m.scenario
    n = m.n_isr
    sim_s = n / sc["run"]["isr_hz"]
    return {
        "scenario": sc,
        "firmware": "c",
        "firmware_c": result.extra["firmware_c"],
        "metrics": dict(result.metrics),
        "isr_count": n,
        "recorded": int(result.trace["t"].size),
        "columns": list(result.trace),
        "latency_s": m.schedule["latency_s"],
        "wall_s": result.wall_s,
        "compile_s": result.extra.get("compile_s"),
        "realtime_factor": sim_s / result.wall_s if result.wall_s > 0 else None,
    }


def print_table_c(s, out_dir):
    m, fw = s["metrics"], s["firmware_c"]
    rows = [
        ("firmware", ", ".join(fw["sources"])),
        ("source sha256", fw["source_sha256"][:16] + "..."),
        ("ISRs", _fmt(s["isr_count"])),
        ("wall time", _fmt(s["wall_s"], " s")),
        ("real-time factor", _fmt(s["realtime_factor"], "x")),
        ("ISR cost", _fmt(fw["ns_per_isr"], f" ns per ISR (over {fw['timed_isrs']} ISRs)")),
        ("rise time", _fmt(m.get("rise_time_s"), " s")),
        ("overshoot", _fmt(m.get("overshoot_pct"), " %")),
        ("settling time (2 %)", _fmt(m.get("settling_time_s"), " s")),
        ("velocity estimate error rms", _fmt(m["v_ripple_rms"], " rad/s (v_est - omega)")),
        ("faults (last ISR, any ISR)", f"0x{fw['faults']:x}, 0x{fw['faults_any']:x}"),
    ]
    w = max(len(r[0]) for r in rows)
    print(f"rdc-emu run --firmware-c -> {out_dir}/")
    for k, v in rows:
        print(f"  {k:<{w}}  {v}")


def plot_c(trace, title, path):
    """Speed, current and (with estimates) position-error panels, min/max envelopes."""
    import numpy as np

    t = trace["t"] * 1e3
    est = "v_est" in trace
    fig = new_figure(figsize=(9, 8 if est else 6))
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
        a.legend(loc="upper right", fontsize=8)  # fixed: "best" searches every point
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
