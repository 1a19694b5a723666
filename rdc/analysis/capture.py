"""``rdc-emu capture``: run the firmware on a capture of a resolver's SIN and COS signals.

The capture's file formats are :mod:`rdc.analysis.capture_io`'s; the firmware's ADC samples
are taken from it as :mod:`rdc.analysis.capture_resample` describes and run through the
firmware-only runner (open loop: zero current feedback and velocity command).

A clipped capture (flat tops before the ADC, ADC codes at a rail or a saturated
demodulation after the start-up) is found by :func:`clipping`, the one rule for both
``rdc-emu capture`` (which flags it: a warning and ``summary.json``'s ``clipping``) and
``rdc-emu calibrate --capture`` (which refuses it: an ellipse fit of clipped envelopes is
wrong).
"""

import numpy as np

from firmware_model.runner import run_firmware
from rdc.analysis.capture_resample import firmware_inputs
from rdc.config import CAL_SETTLE_S


def run_capture(cap, sc, compiled):
    """Run the firmware over a capture; ``(trace, regs)``: SI trace columns as
    ``rdc-emu run`` writes them (those without meaning open loop are 0, ``theta``/``omega``
    NaN without a reference angle) and every register after every ISR.

    Parameters
    ----------
    cap : dict
        The capture's columns (:func:`rdc.analysis.capture_io.read_capture`).
    sc : dict
        The resolved scenario (resolver, ADC and firmware settings).
    compiled : firmware_model.params.Compiled
        The compiled firmware.
    """
    trace, regs, _ = run_capture_checked(cap, sc, compiled)
    return trace, regs


def run_capture_checked(cap, sc, compiled):
    """:func:`run_capture` and the capture's :func:`clipping` (after the start-up,
    :func:`settle_s`): ``(trace, regs, clipping)``.

    Parameters
    ----------
    cap : dict
        The capture's columns (:func:`rdc.analysis.capture_io.read_capture`).
    sc : dict
        The resolved scenario (resolver, ADC and firmware settings).
    compiled : firmware_model.params.Compiled
        The compiled firmware.
    """
    adc_sin, adc_cos, t_first, theta = firmware_inputs(cap, sc, compiled)
    n = t_first.size
    regs, _ = run_firmware(compiled, adc_sin, adc_cos, np.zeros(n), np.zeros(n))
    trace = trace_from_registers(regs, compiled, t_first, theta)
    rows = np.asarray(trace["t"]) >= trace["t"][0] + settle_s(trace) if n else np.zeros(0, bool)
    clip = clipping(cap, compiled, adc_sin[rows], adc_cos[rows], regs[rows])
    return trace, regs, clip


#: A SIN or COS channel with more than this fraction of its samples exactly at its maximum
#: or minimum is clipped (flat tops): an unclipped signal reaches them at isolated samples
#: (its envelope peaks once per turn).
CLIPPED_FRACTION = 0.01


def flat_tops(cap):
    """The SIN and COS channels of a capture clipped before the ADC (a scope's or
    amplifier's range): flat tops at the channel's extreme values, more than
    ``CLIPPED_FRACTION`` of its samples exactly at its maximum or minimum.

    Parameters
    ----------
    cap : dict
        The capture's columns.

    Returns
    -------
    list of dict
        ``{channel, samples, flat, max, min}`` per clipped channel, with ``text`` saying so.
    """
    out = []
    for name in ("sin", "cos"):
        v = np.asarray(cap[name])
        if not v.size:
            continue
        hi, lo = float(v.max()), float(v.min())
        flat = int(np.count_nonzero(v == hi) + np.count_nonzero(v == lo))
        if flat > CLIPPED_FRACTION * v.size:
            text = (
                f"has {flat} of its {v.size} {name} samples at exactly its maximum {hi:.6g} "
                f"or minimum {lo:.6g}: the signal is clipped (flat tops)"
            )
            out.append(
                {"channel": name, "samples": int(v.size), "flat": flat, "max": hi, "min": lo}
                | {"text": text}
            )
    return out


def adc_clipping(compiled, adc_sin, adc_cos, regs):
    """ADC samples at a rail (code 0 or full scale) and demodulations that saturated, over
    the ISRs given: ``(rails, saturated)``.

    Parameters
    ----------
    compiled : firmware_model.params.Compiled
        The compiled firmware (its ADC width).
    adc_sin, adc_cos : ndarray of int
        The ADC codes, one row per ISR.
    regs : ndarray
        The register trace of the same ISRs (``sat_demod`` counts saturations).
    """
    top = (1 << compiled.config.adc_bits) - 1
    rails = int(np.count_nonzero((adc_sin <= 0) | (adc_sin >= top)))
    rails += int(np.count_nonzero((adc_cos <= 0) | (adc_cos >= top)))
    sat = int(regs["sat_demod"][-1] - regs["sat_demod"][0]) if regs.size else 0
    return rails, sat


def clipping(cap, compiled, adc_sin, adc_cos, regs):
    """Is a capture run clipped?  :func:`flat_tops` of the capture and
    :func:`adc_clipping` of the ISRs given (those after the start-up).

    Parameters
    ----------
    cap : dict
        The capture's columns.
    compiled : firmware_model.params.Compiled
        The compiled firmware.
    adc_sin, adc_cos : ndarray of int
        The ADC codes of the ISRs checked.
    regs : ndarray
        Their register trace.

    Returns
    -------
    dict
        ``{clipped, flat_tops, adc_rail_samples, saturated_demodulations, text}``:
        ``text`` says what is clipped (None when nothing is).
    """
    flat = flat_tops(cap)
    rails, sat = adc_clipping(compiled, adc_sin, adc_cos, regs)
    texts = [f["text"] for f in flat]
    if rails or sat:
        texts.append(
            f"has {rails} ADC samples at a rail and {sat} saturated demodulations after the "
            "start-up: the envelopes are clipped"
        )
    return {
        "clipped": bool(texts),
        "flat_tops": [{k: v for k, v in f.items() if k != "text"} for f in flat],
        "adc_rail_samples": rails,
        "saturated_demodulations": sat,
        "text": "; it ".join(texts) if texts else None,
    }


def trace_from_registers(regs, compiled, t, theta):
    """SI trace columns from a register trace (as the closed loop records them: ``p_est`` is
    the unwrapped mechanical estimate before each ISR, at its first sample instant).

    Parameters
    ----------
    regs : ndarray
        The register trace, one record per ISR.
    compiled : firmware_model.params.Compiled
        The compiled firmware (its scales).
    t : ndarray of float
        The first sample instant of each ISR [s].
    theta : ndarray of float
        The reference angle there [rad, mechanical] (NaN without one).
    """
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
    (``CAL_SETTLE_S``), at most a quarter of the capture.

    Parameters
    ----------
    trace : dict of ndarray
        The capture run's trace (``t`` [s]).
    """
    t = np.asarray(trace["t"])
    return min(CAL_SETTLE_S, 0.25 * (t[-1] - t[0])) if t.size else 0.0
