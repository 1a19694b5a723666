"""Step-response and signal metrics (SI units): accumulated in the loop, and offline.

The summary's metrics come from ``accumulate``, called by the jitted loop for every ISR
whatever is recorded (``run.decimate``, ``run.record``), so they are the same for every
recording and cost no memory.  ``step_metrics`` and ``rdc.analysis.signals.rms`` compute
the same figures from a full-rate trace: the documented definition, and the oracle the
accumulator is tested against (``tests/test_metrics.py``).
"""

import math

import numpy as np
from numba import njit

# The in-loop accumulator: its settings (set by ``new_metrics``) and running state.
METRICS_DTYPE = np.dtype(
    [
        # settings
        ("step", np.int64),  # 1: accumulate the step metrics
        ("target", np.float64),  # commanded final value [rad/s] (0: no step metrics)
        ("start_s", np.float64),  # step instant
        ("stop_s", np.float64),  # samples at or after this are not part of the step
        ("half_s", np.float64),  # err / ripple rms over t >= half_s
        ("band", np.float64),  # settling band, fraction of |target|
        ("ring_band", np.float64),  # hysteresis of the ringing count, fraction
        # state
        ("n_step", np.int64),  # samples before stop_s
        ("n_win", np.int64),  # ... of them at or after start_s
        ("t10", np.float64),  # first instant y / target >= 0.1 (NaN: not yet)
        ("t90", np.float64),  # first instant y / target >= 0.9
        ("y_max", np.float64),  # max of y / target
        ("outside", np.int64),  # 1: some sample was outside the band
        ("last_outside", np.int64),  # 1: the latest sample was outside the band
        ("t_settled", np.float64),  # instant of the sample after the last one outside
        ("ring_sign", np.int64),  # sign of the last deviation beyond ring_band (0: none)
        ("crossings", np.int64),  # sign changes of those deviations
        ("n_half", np.int64),  # samples at or after half_s
        ("sum_err2", np.float64),  # sum of err^2 over them
        ("sum_ripple2", np.float64),  # sum of (v_est - omega)^2 over them
    ]
)


def new_metrics(target, start_s, stop_s, half_s, step=True, band=0.02, ring_band=0.05):
    """A reset accumulator (0-d METRICS_DTYPE record).  ``step``: accumulate the step
    metrics of a step to ``target`` at ``start_s``, up to ``stop_s``; ``half_s``: the
    start of the run's second half (err and ripple rms).

    Parameters
    ----------
    target : float
        The step's final value [rad/s].
    start_s : float
        Instant of the step [s].
    stop_s : float
        End of the step metrics' window [s].
    half_s : float
        Start of the run's second half [s].
    step : bool
        Accumulate the step metrics.
    band : float > 0
        Settling band (fraction of the step).
    ring_band : float > 0
        Ringing band (fraction of the step).
    """
    m = np.zeros(1, METRICS_DTYPE)[0]
    m["step"] = bool(step)
    m["target"] = target
    m["start_s"] = start_s
    m["stop_s"] = stop_s
    m["half_s"] = half_s
    m["band"] = band
    m["ring_band"] = ring_band
    m["t10"] = math.nan
    m["t90"] = math.nan
    m["y_max"] = -math.inf
    return m


@njit(cache=True)
def accumulate(m, t, y, v_est, err):
    """Add one full-rate sample: instant ``t`` [s], response ``y`` (true speed), the
    velocity estimate and the tracking error.  The same tests, in the same float
    operations, as ``step_metrics`` on the array of every sample.

    Parameters
    ----------
    m : METRICS_DTYPE record
        The accumulator.
    t : float
        The instant [s].
    y : float
        The true speed [rad/s].
    v_est : float
        The velocity estimate [rad/s].
    err : float
        The tracking error [rad].
    """
    if m.step != 0 and m.target != 0.0 and t < m.stop_s:
        m.n_step += 1
        if t >= m.start_s:
            m.n_win += 1
            yy = y / m.target
            if yy >= 0.1 and math.isnan(m.t10):
                m.t10 = t
            if yy >= 0.9 and math.isnan(m.t90):
                m.t90 = t
            if yy > m.y_max:
                m.y_max = yy
            if abs(yy - 1.0) > m.band:
                m.outside = 1
                m.last_outside = 1
            elif m.last_outside != 0:
                m.last_outside = 0
                m.t_settled = t
            dev = yy - 1.0
            if abs(dev) > m.ring_band:
                s = 1 if dev > 0.0 else -1
                if m.ring_sign != 0 and s != m.ring_sign:
                    m.crossings += 1
                m.ring_sign = s
    if t >= m.half_s:
        m.n_half += 1
        m.sum_err2 += err * err
        r = v_est - y
        m.sum_ripple2 += r * r


def finish(m):
    """The metrics of an accumulator, as ``step_metrics`` (if ``step``) plus ``err_rms``
    and ``v_ripple_rms``, ``rms`` of the second half.

    Parameters
    ----------
    m : METRICS_DTYPE record
        The accumulator.
    """
    out = {}
    if m["step"]:
        out = {
            "rise_time_s": None,
            "overshoot_pct": None,
            "settling_time_s": None,
            "oscillation_cycles": 0.0,
        }
        if m["n_step"] >= 3 and m["n_win"] >= 3:
            if not (math.isnan(m["t10"]) or math.isnan(m["t90"])):
                out["rise_time_s"] = float(m["t90"] - m["t10"])
            out["overshoot_pct"] = float(max(0.0, (m["y_max"] - 1.0) * 100.0))
            if not m["outside"]:
                out["settling_time_s"] = 0.0
            elif not m["last_outside"]:
                out["settling_time_s"] = float(m["t_settled"] - m["start_s"])
            out["oscillation_cycles"] = max(0, int(m["crossings"]) - 1) / 2.0
    n = int(m["n_half"])
    out["err_rms"] = math.sqrt(m["sum_err2"] / n) if n else 0.0
    out["v_ripple_rms"] = math.sqrt(m["sum_ripple2"] / n) if n else 0.0
    return out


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
