"""Data sheet: resolution and accuracy over one slow turn (the peak of ``P_RD - theta``
and its 1st and 2nd electrical harmonics)."""

import math

import numpy as np

from firmware_model.registers import STATE_FIELDS
from rdc.analysis.ds_common import conditions, entry, instant_note, seeds_of, spread_note
from rdc.analysis.signals import error_harmonics, wrap
from rdc.config import ARCMIN_PER_RAD, ERROR_ORDERS, rad_s_to_rpm
from rdc.scenario.schema import FIELDS
from rdc.sim.driver import build


def resolution(base):
    """Bits of the angle output and the velocity register's LSB (register formats).

    Parameters
    ----------
    base : dict
        The converter scenario.
    """
    fields = {f[0]: f for f in STATE_FIELDS}
    bits = np.dtype(fields["p_mech"][1]).itemsize * 8
    frac = 16  # the vel format: Q16 angle LSB per ISR (registers.py)
    c = build(base).compiled
    lsb_rpm = rad_s_to_rpm(c.scales["vel_rad_s"])
    return {
        "resolution_bits": entry(
            bits,
            f"p_mech: binary angle, 2^{bits} LSB per mechanical turn "
            f"(P_RD: 2^{bits} per electrical turn plus {frac} fractional bits); how many are "
            "meaningful is the accuracy below",
        ),
        "velocity_lsb_rpm": entry(
            lsb_rpm,
            f"V_O: Q{frac} angle LSB per ISR at {base['run']['isr_hz']:g} Hz "
            f"(2 pi / 2^{bits + frac} rad per ISR), mechanical rpm",
        ),
    }


def accuracy_jobs(base, loop, plan):
    """The runs of the accuracy: one slow turn per seed.

    Parameters
    ----------
    base : dict
        The converter scenario (:func:`rdc.analysis.ds_common.converter_scenario`).
    loop : rdc.analysis.ds_common.Loop
        Its loop.
    plan : rdc.analysis.ds_common.Plan
        Lengths and counts of the measurements.

    Returns
    -------
    list of tuple
        Jobs ``(key, "motion" | "dwell", args)`` for :func:`rdc.analysis.ds_common.run_batch`.
    """
    rpm = 60.0 / plan.turn_s
    motion = {"kind": "constant", "speed_rpm": rpm}
    dur = loop.settle_s + plan.turn_s
    return [(("acc", s), "motion", (base, motion, dur, s)) for s in seeds_of(base, plan)]


def accuracy_error(r, loop, turn_s):
    """Electrical angle and the output's error ``P_RD - theta`` [rad] over the last turn.

    Parameters
    ----------
    r : rdc.sim.driver.Result
        The constant-speed run.
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    turn_s : float > 0
        Duration of one turn [s].
    """
    m = r["t"] >= r["t"][-1] - turn_s
    th_e = loop.angle(r)[m]
    return th_e, wrap(loop.pole_pairs * r["p_est"][m] - th_e)


def harmonics(theta_e, err):
    """Amplitudes [rad] of the 1st and 2nd electrical harmonics of ``err`` [rad] at the
    electrical angles ``theta_e`` [rad]: the first two of
    :func:`rdc.analysis.signals.error_harmonics` (orders 1..10 fitted together, as the
    calibration and the capture do: the same figure for the same error, over the last
    samples that cover whole turns); ``(None, None)`` when they cover less than one
    electrical turn (never for a whole mechanical turn).

    Parameters
    ----------
    theta_e : ndarray of float
        Electrical angles [rad].
    err : ndarray of float
        The angle error there [rad].
    """
    h = error_harmonics(theta_e, err, ERROR_ORDERS)
    return (None, None) if h is None else h[:2]


_NOT_ERRORS = ("pole_pairs", "excitation_hz", "excitation_v", "ratio", "noise_v_rms")


def resolver_errors(base):
    """The scenario's resolver non-idealities: every other [resolver] key not at its default
    (``"none (ideal)"`` if there are none).

    Parameters
    ----------
    base : dict
        The converter scenario.
    """
    rs = base["resolver"]
    got = [
        f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
        for k, v in rs.items()
        if k not in _NOT_ERRORS and v != FIELDS["resolver"][k].default
    ]
    return ", ".join(got) if got else "none (ideal)"


def _harmonic_entry(hs, nth, n):
    """The figure of one harmonic over the runs (None if no run covered a whole turn)."""
    if len(hs) < n:  # a run's last turn covered less than one electrical turn
        return entry(None, f"{nth} electrical harmonic: needs one whole electrical turn")
    return entry(
        float(np.mean(hs)),
        f"{nth} electrical harmonic of the same error{spread_note(hs)}; {n} run(s)",
    )


def accuracy_figures(base, loop, plan, res):
    """``accuracy_arcmin`` and its 1st and 2nd harmonics (``accuracy_h1_arcmin``,
    ``accuracy_h2_arcmin``) [arcmin]; and the error curves.

    Parameters
    ----------
    base : dict
        The converter scenario (:func:`rdc.analysis.ds_common.converter_scenario`).
    loop : rdc.analysis.ds_common.Loop
        Its loop.
    plan : rdc.analysis.ds_common.Plan
        Lengths and counts of the measurements.
    res : dict
        ``{key: result}`` of :func:`rdc.analysis.ds_common.run_batch` (these jobs' and others).
    """
    keys = sorted(k for k in res if k[0] == "acc")
    peaks, h1s, h2s, curves = [], [], [], []
    for k in keys:
        th, e = accuracy_error(res[k], loop, plan.turn_s)
        h1, h2 = harmonics(th, e)
        peaks.append(float(np.max(np.abs(e))) * ARCMIN_PER_RAD)
        if h1 is not None:
            h1s.append(h1 * ARCMIN_PER_RAD)
            h2s.append(h2 * ARCMIN_PER_RAD)
        curves.append((th, e * ARCMIN_PER_RAD))
    rpm = 60.0 / plan.turn_s
    errs = resolver_errors(base)
    cond = conditions(
        base,
        len(keys),
        f"one mechanical turn at {rpm:g} rpm after {loop.settle_s * 1e3:.3g} ms of settling, "
        f"peak |P_RD - theta| (electrical arcmin){instant_note(loop)}; resolver errors: {errs}",
    )
    n = len(keys)
    meaningful = math.log2(360 * 60 / (2 * max(peaks))) if max(peaks) > 0 else None
    bits = f"; about {meaningful:.1f} meaningful bits of angle" if meaningful else ""
    return {
        "accuracy_arcmin": entry(float(np.mean(peaks)), cond + spread_note(peaks) + bits),
        "accuracy_h1_arcmin": _harmonic_entry(h1s, "1st", n),
        "accuracy_h2_arcmin": _harmonic_entry(h2s, "2nd", n),
    }, curves
