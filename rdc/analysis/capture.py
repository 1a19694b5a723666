"""``rdc-emu capture``: run the firmware on a capture of a resolver's SIN and COS signals.

The capture's file formats are :mod:`rdc.analysis.capture_io`'s; the firmware's ADC samples
are taken from it as :mod:`rdc.analysis.capture_resample` describes and run through the
firmware-only runner (open loop: zero current feedback and velocity command).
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
    adc_sin, adc_cos, t_first, theta = firmware_inputs(cap, sc, compiled)
    n = t_first.size
    regs, _ = run_firmware(compiled, adc_sin, adc_cos, np.zeros(n), np.zeros(n))
    return trace_from_registers(regs, compiled, t_first, theta), regs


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
