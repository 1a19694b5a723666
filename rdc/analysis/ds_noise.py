"""Data sheet: the velocity noise, rms of ``V_O - omega`` at standstill and at 1000 rpm."""

import numpy as np

from rdc.analysis.ds_common import conditions, entry, seeds_of, spread_note
from rdc.analysis.signals import rms
from rdc.config import NOISE_SPEED_RPM, rad_s_to_rpm

NOISE_SPEEDS = (("standstill", 0.0), ("1000_rpm", NOISE_SPEED_RPM))


def noise_jobs(base, loop, plan):
    """The constant-speed runs of the velocity noise (standstill and NOISE_SPEED_RPM),
    one per seed.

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
    dur = loop.settle_s + plan.window_s
    return [
        (("vnoise", name, s), "motion", (base, {"kind": "constant", "speed_rpm": rpm}, dur, s))
        for name, rpm in NOISE_SPEEDS
        for s in seeds_of(base, plan)
    ]


def noise_figures(base, loop, plan, res):
    """``velocity_noise_rpm_rms``: rms of ``V_O - omega`` [rpm, mechanical] at each
    speed, the mean over the seeds.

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
    value, spreads, n = {}, [], 0
    for name, rpm in NOISE_SPEEDS:
        vals = []
        for k in sorted(k for k in res if k[:2] == ("vnoise", name)):
            r = res[k]
            m = r["t"] >= loop.settle_s
            omega = r["omega"][m] + r["alpha"][m] * loop.sample_delay_s
            vals.append(rms(rad_s_to_rpm(r["v_est"][m] - omega)))
        n += len(vals)
        value[name] = float(np.mean(vals))
        spreads.append(f"{rpm:g} rpm{spread_note(vals)}" if len(vals) > 1 else "")
    spread = "; ".join(s for s in spreads if s)
    return {
        "velocity_noise_rpm_rms": entry(
            value,
            conditions(
                base,
                n,
                f"rms of V_O - omega [rpm, mechanical] over {plan.window_s * 1e3:g} ms after "
                f"{loop.settle_s * 1e3:.3g} ms, at standstill and at {NOISE_SPEED_RPM:g} rpm"
                + (f"; {spread}" if spread else "")
                + (
                    "; noise-free: the figure is the ADC quantisation's"
                    if base["resolver"]["noise_v_rms"] == 0
                    else ""
                ),
            ),
        )
    }
