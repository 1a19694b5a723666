"""``rdc-emu run``: simulate a scenario and write trace.npz, summary.json, plot.png.

One summary, one printed table and one plot for the model and a C firmware
(``rdc.sil``): what only the model's registers give (gains, saturation counters, named
faults, err rms) is absent for a C firmware, which adds ``firmware_c`` instead.
"""

import os

import numpy as np

from firmware_model.reference import REF_STATE_DTYPE
from firmware_model.registers import FAULT_NAMES, STATE_DTYPE, STATE_NAMES
from rdc import scenario as scn
from rdc.fmt import fmt_metric
from rdc.io import stream
from rdc.io.output import write_json
from rdc.io.plots import run_plot
from rdc.sil.loop import simulate
from rdc.sim import driver as sim_driver
from rdc.sim.driver import build, progress_stream, recorded_rows
from rdc.sim.timeline import TRACE_COLUMNS

FW_EST = ("p_est", "v_est")
VRIPPLE = " rad/s (v_est - omega)"
# A streamed run's part files, inside the output set's temporary directory.
STREAM_PARTS = ".trace-parts"
# Disk kept free beyond trace.npz for plot.png and summary.json.
DISK_MARGIN_BYTES = 16 * 2**20


def fault_bits(value):
    """``0x..`` of a C ISR's fault bits as the 32-bit pattern the firmware wrote (an
    ``int32_t``: -1 is ``0xffffffff``, not ``0x-1``).

    Parameters
    ----------
    value : int
        The fault word.
    """
    return f"0x{int(value) & 0xFFFFFFFF:x}"


def model_metrics(metrics, fw_state):
    """``summary.json``'s ``metrics`` of a run of the model: the in-loop figures
    (``rdc.sim.metrics.finish``) with the saturation counters and the named fault flags of
    the firmware's final state (a batch-kernel run, ``rdc.sim.batch``, is summed up here
    too).

    Parameters
    ----------
    metrics : dict
        ``rdc.sim.metrics.finish`` of the run's accumulator.
    fw_state : numpy.void
        The firmware's register state after the last ISR (``STATE_DTYPE``, or the float
        twin's).
    """
    out = dict(metrics)
    out["saturation"] = {
        k: int(fw_state[k]) for k in ("sat_adc", "sat_demod", "sat_vel", "sat_acc", "sat_cur")
    }
    faults = int(fw_state["faults"])
    out["faults"] = [name for bit, name in FAULT_NAMES.items() if faults & bit]
    return out


def summarize(result):
    """The summary.json dictionary of a finished run.

    For a C firmware (``result.extra["firmware_c"]``): the model's, without what only the
    model's registers give (gains, saturation counters, named faults, err rms), with
    ``firmware_c`` (sources, their SHA-256, the compiler command, ns per ISR, the fault
    bits of the last ISR and of any ISR) and the trace's ``columns``.

    Parameters
    ----------
    result : rdc.sim.driver.Result
    """
    m = result.model
    sc = m.scenario
    tr = result.trace
    sim_s = m.n_isr / sc["run"]["isr_hz"]
    # accumulated in the loop at full ISR rate: the same for every decimate and record
    metrics = dict(result.metrics)
    if "firmware_c" in result.extra:
        head = {"firmware": "c", "firmware_c": result.extra["firmware_c"]}
        middle = {"columns": list(tr)}
    else:
        metrics = model_metrics(result.metrics, result.fw_state)
        head = {"gains": m.compiled.gains}
        middle = {"reference": "float" if m.reference else None}
    summary = {
        "scenario": sc,
        **head,
        "metrics": metrics,
        "isr_count": m.n_isr,
        "recorded": int(tr["t"].size),
        **middle,
        "latency_s": m.schedule["latency_s"],
        "wall_s": result.wall_s,
        "compile_s": result.extra.get("compile_s"),
        "realtime_factor": sim_s / result.wall_s if result.wall_s > 0 else None,
    }
    out = summary
    if "ranges" in result.extra:  # run.ranges: rdc.sim.ranges.finish
        out["ranges"] = result.extra["ranges"]
    return out


def simulate_scenario(
    sc, reference=False, label=None, firmware=None, stream_dir=None, gains="ideal"
):
    """Build and simulate a resolved scenario (registers recorded when ``run.record``);
    ``(model, result, summary)``.  A trace that is not finite is a ScenarioError.

    With ``stream_dir`` (the output set's temporary directory) a recorded run of the model
    streams its recording there (``rdc.io.stream``; memory bounded whatever the run's
    length), after a check that its outputs fit on that disk (``check_disk``);
    ``write_run`` into the same directory then packs it.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    reference : bool
        Run the float twin.
    label : str or None
        The scenario's name in an error message (None: ``<default>``).
    firmware : rdc.sil.build.FirmwareC or None
        A C ISR instead of the model.
    stream_dir : str or None
        Stream the recording into this directory (None: in memory).
    gains : str
        The float twin's gains, ``"ideal"`` or ``"quantised"`` (``rdc.sim.model.Model``).
    """
    model = build(sc, reference=reference, gains=gains)
    record = sc["run"]["record"]
    if stream_dir is not None and record and firmware is None:
        sink = trace_sink(model, stream_dir)
        result = sim_driver.simulate(model, True, progress_stream(model.n_isr), sink=sink)
        bad = result.trace.nonfinite  # checked block by block as streamed
    else:
        result = simulate(
            model, record_regs=record, progress=progress_stream(model.n_isr), firmware=firmware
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
    return model, result, summarize(result)


def _trace_specs(model):
    """``(columns, register dtype or None, rows)`` of a recorded run's trace.npz."""
    _, n_rec = recorded_rows(model)
    regs = REF_STATE_DTYPE if model.reference else STATE_DTYPE
    return TRACE_COLUMNS, regs, n_rec


def check_disk(model, directory):
    """Refuse (ScenarioError on ``run.duration_s``, exit 2) a streamed run whose outputs do
    not fit in the free space of ``directory``'s file system: trace.npz, one column twice
    while it is packed (``rdc.io.stream.ColumnFiles.pack``) and ``DISK_MARGIN_BYTES``
    for the plot and the summary.

    Parameters
    ----------
    model : rdc.sim.model.Model
    directory : str
        Where the run is written (the output set's temporary directory).
    """
    sc = model.scenario
    columns, regs, n_rec = _trace_specs(model)
    sink_specs = [(c, np.float64, (n_rec,)) for c in columns]
    sink_specs += [(n, regs[n].base, (n_rec, *regs[n].shape)) for n in regs.names]
    npz = stream.npz_bytes(sink_specs)
    biggest = max(stream.npz_bytes([sp]) for sp in sink_specs)
    need = npz + biggest + DISK_MARGIN_BYTES
    free = stream.free_bytes(directory)
    if need > free:
        run = sc["run"]
        raise scn.ScenarioError(
            "run.duration_s",
            run["duration_s"],
            f"a run whose outputs fit on the disk of {os.path.dirname(directory) or '.'} "
            f"({free} bytes free; this one needs {need} bytes for {n_rec} recorded ISRs at "
            f"run.decimate = {run['decimate']}): shorten it, raise run.decimate, set "
            "run.record = false or free space",
        )


def trace_sink(model, directory):
    """The ``rdc.io.stream.TraceSink`` of a recorded run in ``directory`` (its part files
    in a subdirectory), after ``check_disk``.

    Parameters
    ----------
    model : rdc.sim.model.Model
        The run.
    directory : str
        The output set's temporary directory.
    """
    check_disk(model, directory)
    columns, regs, n_rec = _trace_specs(model)
    parts = os.path.join(directory, STREAM_PARTS)
    os.makedirs(parts, exist_ok=True)
    return stream.TraceSink(parts, columns, regs, n_rec)


def write_run(dest, model, result, summary):
    """Write a run's files (trace.npz and plot.png when recorded, summary.json) into the
    existing directory ``dest``.

    Parameters
    ----------
    dest : str
        An existing directory.
    model : rdc.sim.model.Model
    result : rdc.sim.driver.Result
    summary : dict
        ``summarize(result)``.
    """
    sc = model.scenario
    streamed = isinstance(result.trace, stream.StreamedTrace)
    if sc["run"]["record"] and streamed:
        run_plot(result.trace, _plot_title(model, result), os.path.join(dest, "plot.png"))
        parts = result.trace.sink.files
        parts.pack(os.path.join(dest, "trace.npz"))
        os.rmdir(parts.directory)
    elif sc["run"]["record"]:
        arrays = dict(result.trace)
        if result.regs is not None and result.regs.size:
            for name in STATE_NAMES:
                arrays["reg_" + name] = result.regs[name]
        # Uncompressed: for 30 s of default recording (146 MB) np.savez takes 0.33 s,
        # deflate level 1 2.6 s, np.savez_compressed 6.0 s, the loop itself 0.75 s.
        np.savez(os.path.join(dest, "trace.npz"), **arrays)
        run_plot(result.trace, _plot_title(model, result), os.path.join(dest, "plot.png"))
    write_json(os.path.join(dest, "summary.json"), summary)


def _plot_title(model, result):
    sc = model.scenario
    cm = sc["command"]
    if "firmware_c" in result.extra:
        srcs = result.extra["firmware_c"]["sources"]
        names = ", ".join(os.path.basename(s) for s in srcs)
        return f"C firmware {names}, {cm['kind']} {cm['amplitude_rpm']:g} rpm"
    return f"{sc['firmware']['rdc']} RDC, {cm['kind']} {cm['amplitude_rpm']:g} rpm" + (
        " (float twin)" if model.reference else ""
    )


def print_table(s, out_dir):
    """Print a run's summary as a table on stdout (``rdc-emu run``).

    Parameters
    ----------
    s : dict
        ``summarize``'s dictionary, of the model or of a C firmware.
    out_dir : str
        The output directory named in the heading.
    """
    m = s["metrics"]
    fw = s.get("firmware_c")
    if fw is None:
        g = s["gains"]
        wall = fmt_metric(s["wall_s"], " s") + f"  (+ {s['compile_s']:.2f} s compile/cache load)"
        rows = [("ISRs", fmt_metric(s["isr_count"])), ("wall time", wall)]
    else:
        rows = [
            ("firmware", ", ".join(fw["sources"])),
            ("source sha256", fw["source_sha256"][:16] + "..."),
            ("ISRs", fmt_metric(s["isr_count"])),
            ("wall time", fmt_metric(s["wall_s"], " s")),
        ]
    rows.append(("real-time factor", fmt_metric(s["realtime_factor"], "x")))
    if fw is None:
        gains = f"{g['kp']:.5g} 1/s, {g['ki']:.5g} 1/s^2, {g['kii']:.5g} 1/s^3"
        rows.append(("K_PRD / K_IRD / K_IIRD", gains))
    else:
        cost = f" ns per ISR (over {fw['timed_isrs']} ISRs)"
        rows.append(("ISR cost", fmt_metric(fw["ns_per_isr"], cost)))
    rows += [
        ("rise time", fmt_metric(m.get("rise_time_s"), " s")),
        ("overshoot", fmt_metric(m.get("overshoot_pct"), " %")),
        ("settling time (2 %)", fmt_metric(m.get("settling_time_s"), " s")),
    ]
    if fw is None:
        rows += [
            ("oscillation cycles", fmt_metric(m.get("oscillation_cycles"))),
            ("tracking error rms", fmt_metric(m["err_rms"], " rad (elec)")),
        ]
    rows.append(("velocity estimate error rms", fmt_metric(m["v_ripple_rms"], VRIPPLE)))
    if fw is None:
        sat = ", ".join(f"{k}={v}" for k, v in m["saturation"].items())
        rows += [("saturation events", sat), ("faults", ", ".join(m["faults"]) or "none")]
    else:
        bits = f"{fault_bits(fw['faults'])}, {fault_bits(fw['faults_any'])}"
        rows.append(("faults (last ISR, any ISR)", bits))
        bad = fw.get("i_cmd_out_of_range", 0)
        if bad:
            rows.append(
                (
                    "output faults",
                    f"i_cmd outside Q15 -32768..32767 in {bad} ISRs from ISR "
                    f"{fw['first_i_cmd_out_of_range_isr']} (clipped to the current limit: "
                    "the metrics above are the clip's)",
                )
            )
    w = max(len(r[0]) for r in rows)
    print(f"rdc-emu run{'' if fw is None else ' --firmware-c'} -> {out_dir}/")
    for k, v in rows:
        print(f"  {k:<{w}}  {v}")
