"""Data sheet: settling after a 179 deg and a 1 deg position step at standstill, to
1 LSB of a 16-bit angle and to 0.1 deg of the settled output, against the closed-form
step response of the implemented loop."""

import math

import numpy as np

from rdc.analysis.ds_common import conditions, entry, seeds_of, spread_note
from rdc.config import (
    ARCMIN_PER_RAD,
    BAND_DEG,
    LARGE_STEP_DEG,
    LSB16_RAD,
    SMALL_STEP_DEG,
    STEP_START_S,
)


def step_start_s(loop):
    """The step comes after the loop has settled on the angle at rest.

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    """
    return max(STEP_START_S, loop.settle_s)


def step_duration(loop, step_deg):
    """Run length for a step: 3x the closed-form 1-LSB settling of the step, at least
    3 settling times of the slowest pole and 30 ms.

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    step_deg : float > 0
        Step height [deg].
    """
    n = int(loop.settle_s * loop.isr_hz * 6) + 64
    y = loop.step(n, math.radians(step_deg))
    cf = _settle_index(y, y[-1], LSB16_RAD) / loop.isr_hz
    return step_start_s(loop) + max(0.03, 3 * cf, 3 * loop.settle_s)


def settling_jobs(base, loop, plan):
    """The step runs (179 deg and 1 deg, electrical), one per seed and size.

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
    jobs = []
    t0 = step_start_s(loop)
    for deg in (LARGE_STEP_DEG, SMALL_STEP_DEG):
        motion = {"kind": "step", "amplitude_deg": deg / loop.pole_pairs, "start_s": t0}
        dur = step_duration(loop, deg)
        jobs += [(("step", deg, s), "motion", (base, motion, dur, s)) for s in seeds_of(base, plan)]
    return jobs


def _settle_index(y, y_final, band):
    """Index of the first sample after which ``|y - y_final| <= band`` for good (0 if never
    outside)."""
    out = np.flatnonzero(np.abs(y - y_final) > band)
    return 0 if out.size == 0 else int(out[-1]) + 1


def settle_times(t, y, start_s, bands):
    """Settling times [s] of ``y`` after a step at ``start_s`` (counted from the first sample
    at or after it) into each of ``bands`` around the settled value (the mean of the last
    10 %); None for a band the last 10 % itself leaves (noise larger than the band).
    Returns (times, settled value, index of the first sample of the step).

    Parameters
    ----------
    t : ndarray of float
        Times [s].
    y : ndarray of float
        The response at ``t``.
    start_s : float
        Instant of the step [s].
    bands : sequence of float > 0
        Half-widths of the settling bands (the unit of ``y``).
    """
    k0 = int(np.searchsorted(t, start_s))
    tail = y[-max(1, y.size // 10) :]
    y_f = float(np.mean(tail))
    out = []
    for band in bands:
        if np.any(np.abs(tail - y_f) > band):
            out.append(None)
            continue
        k = _settle_index(y[k0:], y_f, band)
        out.append(float(t[k0 + k] - t[k0]))
    return out, y_f, k0


BANDS = (LSB16_RAD, math.radians(BAND_DEG))


BAND_KEYS = ("1_lsb16", "0.1_deg")


def _ms(x):
    return None if x is None else x * 1e3


def settling_figures(base, loop, plan, res):
    """``settling_179_ms`` and ``settling_1deg_ms`` (each {"1_lsb16", "0.1_deg"} [ms]),
    with the closed-form times of the implemented loop; and the curves.

    Parameters
    ----------
    base : dict
        The converter scenario.
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    plan : rdc.analysis.ds_common.Plan
        The measurement plan.
    res : dict
        The batch's results by job key (:func:`rdc.analysis.ds_common.run_batch`).
    """
    figs, curves = {}, {}
    t0 = step_start_s(loop)
    for deg, key in ((LARGE_STEP_DEG, "settling_179_ms"), (SMALL_STEP_DEG, "settling_1deg_ms")):
        runs = sorted(k for k in res if k[:2] == ("step", deg))
        meas, cfs = [], []
        for k in runs:
            r = res[k]
            y = loop.pole_pairs * r["p_est"]
            times, y_f, k0 = settle_times(r["t"], y, t0, BANDS)
            y0 = float(y[k0 - 1])
            cf = y0 + loop.step(y.size - k0, y_f - y0)
            cf_times, _, _ = settle_times(r["t"][k0:], cf, t0, BANDS)
            meas.append(times)
            cfs.append(cf_times)
            curves.setdefault(deg, (r["t"], y, np.concatenate([np.full(k0, y0), cf]), y_f))
        value = {}
        for i, name in enumerate(BAND_KEYS):
            got = [m[i] for m in meas]
            value[name] = None if None in got else _ms(float(np.mean(got)))
        cf0 = {name: _ms(cfs[0][i]) for i, name in enumerate(BAND_KEYS)}
        if base["firmware"]["error"] == "atan2":
            linear = "the atan2 detector is linear over +-180 deg, so the closed form applies"
        else:
            dev = 1.0 - math.sin(math.radians(deg)) / math.radians(deg)
            linear = (
                f"the cross-product detector's sin(e) falls {dev * 100:.2g} % short of e at "
                f"{deg:g} deg" + (": not linear at this size" if dev > 0.01 else "")
            )
        cf_txt = ", ".join(f"{v:.4g}" if v is not None else "-" for v in cf0.values())
        noisy = (
            "; None: the output's noise at rest exceeds that band" if None in value.values() else ""
        )
        figs[key] = entry(
            value,
            conditions(
                base,
                len(runs),
                f"position step of {deg:g} deg (electrical) at rest at {t0 * 1e3:.3g} ms, "
                f"counted from the first sample after it, into 1 LSB of 16 bits "
                f"({LSB16_RAD * ARCMIN_PER_RAD:.3g} arcmin) and into {BAND_DEG:g} deg of the "
                f"settled output; closed form (implemented loop, quantised gains, the same step): "
                f"{cf_txt} ms ({linear}){noisy}",
            )
            + spread_note([m[0] for m in meas]),
            closed_form=cf0,
        )
    return figs, curves
