"""Data sheet: the -3 dB bandwidth and the peaking of ``P_RD / theta`` by sine dwell, with
the implemented loop's analytic figures."""

import numpy as np

from firmware_model.params import tracking_response
from rdc.analysis import freqresp as fr
from rdc.analysis import margins as mg
from rdc.analysis.ds_common import conditions, entry


def analytic_bandwidth(loop):
    """-3 dB frequency [Hz] and peaking [dB] of the implemented loop (quantised gains).

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop (quantised gains).
    """
    f = np.geomspace(0.1, 0.499 * loop.isr_hz, 8000)
    h = tracking_response(f, loop.kp, loop.ki, loop.kii, loop.isr_hz)
    return mg.minus_3db_hz(f, h), float(np.max(mg.db(h)))


def bode_freqs(loop, plan):
    """The dwell frequencies [Hz]: log spaced from a fifth to 2.5 times the analytic
    -3 dB frequency (at most 0.45 isr_hz).

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    plan : rdc.analysis.ds_common.Plan
        ``bode_points`` frequencies.
    """
    f3, _ = analytic_bandwidth(loop)
    f3 = f3 or 0.2 * loop.isr_hz  # (a loop that never falls to -3 dB below Nyquist)
    return np.geomspace(f3 / 5.0, min(2.5 * f3, 0.45 * loop.isr_hz), plan.bode_points)


def bandwidth_jobs(base, loop, plan):
    """The sine dwells of the bandwidth, one per :func:`bode_freqs` frequency.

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
    return [(("bode", float(f)), "dwell", (base, float(f))) for f in bode_freqs(loop, plan)]


def bandwidth_figures(base, loop, plan, res):
    """``bandwidth_hz`` [Hz] and ``peaking_db`` [dB] of the dwells, with the analytic
    figures; and the measured response ``(f, h)``.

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
    f = np.array(sorted(k[1] for k in res if k[0] == "bode"))
    h = np.array([res[("bode", x)] for x in f])
    f3 = mg.minus_3db_hz(f, h)
    peak = float(np.max(mg.db(h)))
    f3a, peak_a = analytic_bandwidth(loop)
    amp = fr.DEFAULT_AMPLITUDE["sensor-position"]
    how = (
        f"sine dwell of {amp:g} deg mechanical at {f.size} frequencies {f[0]:.4g}..{f[-1]:.4g} Hz "
        f"(log spaced), P_RD / theta fitted over whole periods (bode --response sensor-position)"
    )
    f3_txt = "; the measured response does not fall to -3 dB in the range" if f3 is None else ""
    return {
        "bandwidth_hz": entry(
            f3,
            conditions(
                base,
                f.size,
                f"{how}; analytic (implemented loop, quantised gains): {f3a:.4g} Hz{f3_txt}"
                if f3a is not None
                else f"{how}{f3_txt}",
            ),
            analytic=f3a,
        ),
        "peaking_db": entry(
            peak,
            f"largest |P_RD / theta| at the same dwells; analytic {peak_a:.3g} dB",
            analytic=peak_a,
        ),
    }, (f, h)
