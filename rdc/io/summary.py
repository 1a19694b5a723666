"""``rdc-emu run``: simulate a scenario and write trace.npz, summary.json, plot.png."""

import os

import numpy as np

from firmware_model.registers import FAULT_NAMES, STATE_NAMES
from rdc import scenario as scn
from rdc.io.output import write_json
from rdc.io.plots import run_plot
from rdc.sim.driver import build, progress_stream, simulate

FW_EST = ("p_est", "v_est")


def summarize(result):
    """The summary.json dictionary of a finished run."""
    m = result.model
    sc = m.scenario
    tr = result.trace
    c = m.compiled
    n = m.n_isr
    sim_s = n / sc["run"]["isr_hz"]
    # accumulated in the loop at full ISR rate: the same for every decimate and record
    metrics = dict(result.metrics)
    st = result.fw_state
    sat = {k: int(st[k]) for k in ("sat_adc", "sat_demod", "sat_vel", "sat_acc", "sat_cur")}
    metrics["saturation"] = sat
    faults = int(st["faults"])
    metrics["faults"] = [name for bit, name in FAULT_NAMES.items() if faults & bit]
    out = {
        "scenario": sc,
        "gains": c.gains,
        "metrics": metrics,
        "isr_count": n,
        "recorded": int(tr["t"].size),
        "reference": "float" if m.reference else None,
        "latency_s": m.schedule["latency_s"],
        "wall_s": result.wall_s,
        "compile_s": result.extra.get("compile_s"),
        "realtime_factor": sim_s / result.wall_s if result.wall_s > 0 else None,
    }
    if "ranges" in result.extra:  # run.ranges: rdc.sim.ranges.finish
        out["ranges"] = result.extra["ranges"]
    return out


def simulate_scenario(sc, reference=False, label=None, firmware=None):
    """Build and simulate a resolved scenario (registers recorded when ``run.record``);
    ``(model, result, summary)``.  A trace that is not finite is a ScenarioError.
    ``firmware``: a C ISR (``rdc.sil.build.FirmwareC``) instead of the model."""
    model = build(sc, reference=reference)
    result = simulate(
        model,
        record_regs=sc["run"]["record"],
        progress=progress_stream(model.n_isr),
        firmware=firmware,
    )
    # A C firmware's estimates may be NaN where it reported none: the plant decides.
    checked = {k: v for k, v in result.trace.items() if firmware is None or k not in FW_EST}
    bad = [k for k, v in checked.items() if not np.all(np.isfinite(v))]
    if bad:
        raise scn.ScenarioError(
            "scenario",
            label or "<default>",
            f"a scenario whose simulation stays finite (trace column {bad[0]} is not): "
            "check the plant and gain values",
        )
    if firmware is not None:
        from rdc.io.report_c import summarize_c

        return model, result, summarize_c(result)
    return model, result, summarize(result)


def write_run(dest, model, result, summary):
    """Write a run's files (trace.npz and plot.png when recorded, summary.json) into the
    existing directory ``dest``."""
    sc = model.scenario
    if sc["run"]["record"]:
        arrays = dict(result.trace)
        if result.regs is not None and result.regs.size:
            for name in STATE_NAMES:
                arrays["reg_" + name] = result.regs[name]
        # Uncompressed: for 30 s of default recording (146 MB) np.savez takes 0.33 s,
        # deflate level 1 2.6 s, np.savez_compressed 6.0 s, the loop itself 0.75 s.
        np.savez(os.path.join(dest, "trace.npz"), **arrays)
        if "firmware_c" in result.extra:
            from rdc.io.report_c import plot_c

            srcs = result.extra["firmware_c"]["sources"]
            cm = sc["command"]
            names = ", ".join(os.path.basename(s) for s in srcs)
            title = f"C firmware {names}, {cm['kind']} {cm['amplitude_rpm']:g} rpm"
            plot_c(result.trace, title, os.path.join(dest, "plot.png"))
            write_json(os.path.join(dest, "summary.json"), summary)
            return
        title = (
            f"{sc['firmware']['rdc']} RDC, {sc['command']['kind']} "
            f"{sc['command']['amplitude_rpm']:g} rpm" + (" (float twin)" if model.reference else "")
        )
        run_plot(result.trace, title, os.path.join(dest, "plot.png"))
    write_json(os.path.join(dest, "summary.json"), summary)


def _fmt(v, unit=""):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}{unit}"
    return f"{v}{unit}"


def print_table(s, out_dir):
    m = s["metrics"]
    g = s["gains"]
    rows = [
        ("ISRs", _fmt(s["isr_count"])),
        ("wall time", _fmt(s["wall_s"], " s") + f"  (+ {s['compile_s']:.2f} s compile/cache load)"),
        ("real-time factor", _fmt(s["realtime_factor"], "x")),
        ("K_PRD / K_IRD / K_IIRD", f"{g['kp']:.5g} 1/s, {g['ki']:.5g} 1/s^2, {g['kii']:.5g} 1/s^3"),
        ("rise time", _fmt(m.get("rise_time_s"), " s")),
        ("overshoot", _fmt(m.get("overshoot_pct"), " %")),
        ("settling time (2 %)", _fmt(m.get("settling_time_s"), " s")),
        ("oscillation cycles", _fmt(m.get("oscillation_cycles"))),
        ("tracking error rms", _fmt(m["err_rms"], " rad (elec)")),
        ("velocity estimate error rms", _fmt(m["v_ripple_rms"], " rad/s (v_est - omega)")),
        ("saturation events", ", ".join(f"{k}={v}" for k, v in m["saturation"].items())),
        ("faults", ", ".join(m["faults"]) or "none"),
    ]
    w = max(len(r[0]) for r in rows)
    print(f"rdc-emu run -> {out_dir}/")
    for k, v in rows:
        print(f"  {k:<{w}}  {v}")
