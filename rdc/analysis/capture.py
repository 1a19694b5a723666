"""``rdc-emu capture``: run the firmware on a capture of a resolver's SIN and COS signals.

The capture's file formats are :mod:`rdc.analysis.capture_io`'s; the firmware's ADC samples
are taken from it as :mod:`rdc.analysis.capture_resample` describes and run through the
firmware-only runner (open loop: zero current feedback and velocity command).
"""

import os

import numpy as np

from firmware_model.runner import run_firmware
from rdc.analysis.capture_io import (
    COLUMNS,
    parse_map,
    read_capture,
    refuse_input_inside,
    write_examples,
)
from rdc.analysis.capture_resample import firmware_inputs
from rdc.analysis.signals import angle_error_stats
from rdc.config import CAL_SETTLE_S
from rdc.scenario import ScenarioError


def run_capture(cap, sc, compiled):
    """Run the firmware over a capture; ``(trace, regs)``: SI trace columns as
    ``rdc-emu run`` writes them (those without meaning open loop are 0, ``theta``/``omega``
    NaN without a reference angle) and every register after every ISR."""
    adc_sin, adc_cos, t_first, theta = firmware_inputs(cap, sc, compiled)
    n = t_first.size
    regs, _ = run_firmware(compiled, adc_sin, adc_cos, np.zeros(n), np.zeros(n))
    return trace_from_registers(regs, compiled, t_first, theta), regs


def trace_from_registers(regs, compiled, t, theta):
    """SI trace columns from a register trace (as the closed loop records them: ``p_est`` is
    the unwrapped mechanical estimate before each ISR, at its first sample instant)."""
    sc = compiled.scales
    n = regs.size
    pm = regs["p_mech"].astype(np.int64)
    # wrapped int32 differences (qmath.angle_diff), from the reset value 0
    steps = (np.diff(pm, prepend=0) + 2**31) % 2**32 - 2**31
    p_before = np.concatenate([[0], np.cumsum(steps)[:-1]]).astype(float)[:n]
    omega = np.gradient(theta, t) if n > 1 else np.full(n, np.nan)
    zero = np.zeros(n)
    return {
        "t": t,
        "theta": theta,
        "omega": omega,
        "alpha": zero,
        "td": zero,
        "iq": zero,
        "iq_cmd": regs["i_cmd"] * sc["cur_a"],
        "v_cmd": zero,
        "p_est": p_before * sc["angle_rad_mech"],
        "v_est": regs["v_o"] * sc["vel_rad_s"],
        "a_est": regs["a_o"] * sc["acc_rad_s2"],
        "td_est": regs["a_dist"] * sc["td_nm"],
        "err": regs["err"] * sc["angle_rad_elec"],
    }


def settle_s(trace):
    """The start of a capture left out of the statistics: the tracking loop's start-up
    (``CAL_SETTLE_S``), at most a quarter of the capture."""
    t = np.asarray(trace["t"])
    return min(CAL_SETTLE_S, 0.25 * (t[-1] - t[0])) if t.size else 0.0


def capture_command(
    path, scenario, out_dir, mapping="", scale=1.0, overrides=(), force=False, write_example=None
):
    """``rdc-emu capture FILE [SCENARIO] --out DIR``: trace.npz, summary.json, plot.png."""
    from firmware_model.registers import STATE_NAMES
    from rdc import scenario as scn
    from rdc.io.output import check_out_dir, output_dir, write_json
    from rdc.io.plots import run_plot
    from rdc.scenario.firmware_map import compile_firmware

    if write_example is not None:
        return write_examples(write_example, force)
    if path is None:
        raise ScenarioError("capture", "", "a capture file (CSV, NPZ or WAV) or --write-example")
    sc = scn.load(scenario, overrides)
    cap = read_capture(path, parse_map(mapping), scale)
    check_out_dir(out_dir, force)
    refuse_input_inside(path, out_dir)
    compiled = compile_firmware(sc)
    trace, regs = run_capture(cap, sc, compiled)
    pp = sc["resolver"]["pole_pairs"]
    stats = angle_error_stats(trace, pp, settle_s(trace)) if "angle" in cap else None
    summary = {
        "scenario": sc,
        "capture": {
            "file": str(path),
            "samples": int(cap["t"].size),
            "rate_hz": float((cap["t"].size - 1) / (cap["t"][-1] - cap["t"][0])),
            "columns": [c for c in COLUMNS if c in cap],
        },
        "gains": compiled.gains,
        "isr_count": int(regs.size),
        "angle_error": stats,
        "faults": int(regs["faults"][-1]),
    }
    with output_dir(out_dir, "capture", force) as tmp:
        arrays = dict(trace)
        for name in STATE_NAMES:
            arrays["reg_" + name] = regs[name]
        np.savez(os.path.join(tmp, "trace.npz"), **arrays)
        write_json(os.path.join(tmp, "summary.json"), summary)
        plot_trace = dict(trace)
        if "angle" not in cap:  # nothing to compare with: plot the estimates alone
            plot_trace["theta"] = trace["p_est"]
            plot_trace["omega"] = trace["v_est"]
        run_plot(
            plot_trace, f"capture {os.path.basename(str(path))}", os.path.join(tmp, "plot.png")
        )
    print(f"rdc-emu capture -> {out_dir}/  ({regs.size} ISRs from {cap['t'].size} samples)")
    if stats is not None:
        print(
            f"  angle error (elec): rms {stats['rms_arcmin']:.3g} arcmin, 1st harmonic "
            f"{stats['h1_arcmin']:.3g}, 2nd {stats['h2_arcmin']:.3g} arcmin"
        )
    return 0
