"""Data sheet: the maximum tracking rate, by bisection on the speed a ramp reaches and
holds with no fault flag; the run just above it says which limit binds."""

import math

from firmware_model.registers import FAULT_NAMES
from rdc.analysis.ds_common import conditions, entry, run_batch
from rdc.analysis.ds_ka import ramp_acceleration, ramp_motion
from rdc.config import STEP_START_S
from rdc.sim.pool import cores


def rate_trial(base, loop, plan, rps):
    """The job of one trial: ramp to ``rps`` (electrical) at :func:`ramp_acceleration`,
    hold ``plan.hold_s``.

    Parameters
    ----------
    base : dict
        The converter scenario.
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    plan : rdc.analysis.ds_common.Plan
        The measurement plan (``plan.hold_s``).
    rps : float > 0
        Electrical speed of the trial [rev/s].
    """
    a_e = ramp_acceleration(loop)
    dur = STEP_START_S + rps * 2 * math.pi / a_e + loop.settle_s + plan.hold_s
    return (("rate", rps), "motion", (base, ramp_motion(loop, a_e, rps), dur, None, False))


def rate_jobs(base, loop, plan):
    """The first trial of the maximum tracking rate: at the aliasing limit isr_hz / 2.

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
    return [rate_trial(base, loop, plan, loop.isr_hz / 2)]


def bisect_rate(base, loop, plan, first, processes=None):
    """Bisect (n-section, one trial per core and round) the highest speed whose trial ends
    with no fault flag; ``first``: the trial at the aliasing limit isr_hz / 2.  Returns
    (highest passing rps, the lowest failing trial's rps and result, trials).

    Parameters
    ----------
    base : dict
        The converter scenario.
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    plan : rdc.analysis.ds_common.Plan
        The measurement plan (``plan.rate_tol``).
    first : dict
        The result of the trial at isr_hz / 2.
    processes : int, optional
        Worker processes (default: one per core).
    """
    trials = {loop.isr_hz / 2: first}
    lo, hi = 0.0, loop.isr_hz / 2
    if first["faults"] == 0:
        return hi, None, None, trials
    k = max(1, processes or cores())
    while hi - lo > plan.rate_tol * loop.isr_hz / 2:
        pts = [lo + (hi - lo) * (i + 1) / (k + 1) for i in range(k)]
        res = run_batch([rate_trial(base, loop, plan, p) for p in pts], processes)
        for p in pts:
            trials[p] = res[("rate", p)]
        ok = [p for p in pts if trials[p]["faults"] == 0]
        bad = [p for p in pts if trials[p]["faults"] != 0]
        if bad:
            hi = min(bad)
        lo = max([p for p in ok if p < hi], default=lo)
    return lo, hi, trials[hi], trials


def rate_figure(base, loop, plan, lo, hi, fail, trials):
    """``max_tracking_rps`` [rps, electrical] from the bisection, with the limit that
    binds.

    Parameters
    ----------
    base : dict
        The converter scenario (:func:`rdc.analysis.ds_common.converter_scenario`).
    loop : rdc.analysis.ds_common.Loop
        Its loop.
    plan : rdc.analysis.ds_common.Plan
        Lengths and counts of the measurements.
    lo, hi : float or None
        Highest passing and lowest failing trial speed [rps].
    fail : dict or None
        The run at ``hi``.
    trials : dict
        ``{rps: run}`` of every trial.
    """
    a_rps2 = ramp_acceleration(loop) / (2 * math.pi)
    v_lim = loop.vel_limit_rps
    alias = loop.isr_hz / 2
    fw = base["firmware"]
    how = (
        f"the highest speed (electrical rps) held for {plan.hold_s * 1e3:g} ms after a ramp from "
        f"rest at {a_rps2:.4g} rps^2 (peak lag {math.degrees(loop.lag_rad):.3g} deg) with no "
        "fault flag; "
        f"bisection to {plan.rate_tol * alias:.3g} rps"
    )
    if fail is None:
        why = f"held at the aliasing limit isr_hz / 2 = {alias:g} rps (the bisection's top)"
    else:
        flags = [name for bit, name in FAULT_NAMES.items() if fail["faults"] & bit]
        lim = fw["tracking_fault_deg"]
        if fail["sat_vel"] > 0:
            binds = (
                f"the velocity register's clamp binds: VEL_LIMIT = 2^46 (Q16) = a quarter "
                f"electrical turn per ISR = isr_hz / 4 = {v_lim:g} rps; above it V_O cannot "
                f"follow, the error grows past firmware.tracking_fault_deg = {lim:g} deg"
            )
        elif "tracking" in flags:
            binds = (
                f"the error detector binds: the tracking error exceeded "
                f"firmware.tracking_fault_deg = {lim:g} deg (below the "
                f"velocity clamp at {v_lim:g} rps)"
            )
        else:
            binds = f"the amplitude monitor binds ({', '.join(flags)})"
        clamps = f"{fail['sat_vel']} velocity clamps"
        why = f"at {hi:.5g} rps: faults {', '.join(flags)}, {clamps}; {binds}"
    return {
        "max_tracking_rps": entry(
            lo,
            conditions(
                base,
                len(trials),
                f"{how}; {why}; limits: velocity clamp isr_hz / 4 = {v_lim:g} rps, aliasing and "
                f"the error detector's +-180 deg isr_hz / 2 = {alias:g} rps; the emulated "
                "resolver has no speed voltage",
            ),
            limit_rps=min(v_lim, alias),
        )
    }
