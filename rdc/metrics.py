"""Step-response and signal metrics from a trace (SI units)."""

import math

import numpy as np


def step_metrics(t, y, target, start_s, band=0.02, ring_band=0.05):
    """Rise time (10-90 %), overshoot [%], settling time (2 % band) and oscillation cycles.

    Parameters
    ----------
    t, y : arrays
        Time [s] and response (same unit as ``target``).
    target : float
        Commanded final value (nonzero).
    start_s : float
        Step instant [s].
    band : float > 0
        Settling band, fraction of ``|target|``.
    ring_band : float > 0
        Hysteresis for counting oscillation cycles, fraction of ``|target|``.

    Returns
    -------
    dict with ``rise_time_s``, ``overshoot_pct``, ``settling_time_s`` (None where
    not reached) and ``oscillation_cycles`` (number of crossings of the target
    after the first, with a +-ring_band hysteresis, halved: full cycles of ringing).
    """
    out = {
        "rise_time_s": None,
        "overshoot_pct": None,
        "settling_time_s": None,
        "oscillation_cycles": 0.0,
    }
    if target == 0 or len(t) < 3:
        return out
    m = t >= start_s
    tt, yy = t[m], y[m] / target
    if tt.size < 3:
        return out
    i10 = np.flatnonzero(yy >= 0.1)
    i90 = np.flatnonzero(yy >= 0.9)
    if i10.size and i90.size:
        out["rise_time_s"] = float(tt[i90[0]] - tt[i10[0]])
    out["overshoot_pct"] = float(max(0.0, (yy.max() - 1.0) * 100.0))
    outside = np.flatnonzero(np.abs(yy - 1.0) > band)
    if outside.size == 0:
        out["settling_time_s"] = 0.0
    elif outside[-1] < yy.size - 1:
        out["settling_time_s"] = float(tt[outside[-1] + 1] - start_s)
    # Ringing: crossings of the target with a hysteresis of ``ring_band`` so that
    # noise about the final value does not count as oscillation.
    dev = yy - 1.0
    s = np.sign(dev[np.abs(dev) > ring_band])
    crossings = int(np.count_nonzero(s[1:] != s[:-1]))
    out["oscillation_cycles"] = max(0, crossings - 1) / 2.0
    return out


def rms(x):
    x = np.asarray(x, float)
    return float(math.sqrt(np.mean(x * x))) if x.size else 0.0
