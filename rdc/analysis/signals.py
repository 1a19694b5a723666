"""The signal operations every measurement shares, one implementation each.

Angle wrap, rms, the least-squares sine fit, the log-linear interpolation of a crossing and
the angle-error statistics.  Each is written so that the figures computed before it was
shared come out bit for bit: the operations and their order are part of the definition.
"""

import math

import numpy as np

from rdc.config import ARCMIN_PER_RAD_STATS, ERROR_ORDERS

TWO_PI = 2.0 * math.pi


def wrap(x):
    """An angle wrapped to one turn about zero: ``(x + pi) mod 2 pi - pi``.

    Parameters
    ----------
    x : float or array of float
        [rad]

    Returns
    -------
    float or array of float
        [rad], in ``[-pi, pi)`` (float rounding may give ``pi`` for ``x`` just below it).
    """
    return (x + math.pi) % TWO_PI - math.pi


def rms(x):
    """Root mean square ``sqrt(mean(x^2))`` of the samples (0 for none).

    Parameters
    ----------
    x : array_like of float
        Samples [any unit].

    Returns
    -------
    float
        [the unit of ``x``]
    """
    x = np.asarray(x, float)
    return float(math.sqrt(np.mean(x * x))) if x.size else 0.0


def fit_sine(t, y, f, offset_first=True):
    """Least-squares fit ``y ~ c + a sin(w t) + b cos(w t)``, ``w = 2 pi f``.

    Parameters
    ----------
    t : array of float
        Sample instants [s].
    y : array of float
        Samples [any unit].
    f : float > 0
        Frequency [Hz].
    offset_first : bool
        Order of the design matrix's columns: ``(1, sin, cos)`` (the sine dwell) or
        ``(sin, cos, 1)`` (the capture's carrier); the least-squares solution is the same
        up to float rounding, each caller keeps the order its figures were computed in.

    Returns
    -------
    (a, b, c) : tuple of float
        Sine and cosine amplitudes and the offset [the unit of ``y``].
    """
    w = 2.0 * math.pi * f
    one, s, c = np.ones_like(t), np.sin(w * t), np.cos(w * t)
    cols = (one, s, c) if offset_first else (s, c, one)
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), y, rcond=None)
    if offset_first:
        return coef[1], coef[2], coef[0]
    return coef[0], coef[1], coef[2]


def fit_phasor(t, y, f):
    """Least-squares phasor of ``y`` at ``f``: complex ``b + j a`` of :func:`fit_sine` (so
    ``A sin(w t + phi)`` gives ``A e^{j phi}``).

    Parameters
    ----------
    t : array of float
        Sample instants [s].
    y : array of float
        Samples [any unit].
    f : float > 0
        Frequency [Hz].

    Returns
    -------
    complex
        [the unit of ``y``]
    """
    a, b, _ = fit_sine(t, y, f)
    return complex(a, b)


def first_below(y, level):
    """Index ``i`` such that ``y[i + 1]`` is the first sample below ``level`` (so
    ``y[i] >= level``), or None when no sample is below it or the first one is.

    Parameters
    ----------
    y : array of float
        Samples (e.g. [dB] or [deg]).
    level : float
        [the unit of ``y``]

    Returns
    -------
    int or None
    """
    below = np.flatnonzero(np.asarray(y) < level)
    if below.size == 0 or below[0] == 0:
        return None
    return int(below[0]) - 1


def crossing(f, y, i, level):
    """Where ``y`` crosses ``level`` between samples ``i`` and ``i + 1``: linear in ``y``,
    log-linear in ``f``.

    ``u = (y[i] - level) / (y[i] - y[i + 1])`` and
    ``f_c = exp(log f[i] + u (log f[i + 1] - log f[i]))``.

    Parameters
    ----------
    f : array of float > 0
        Frequencies [Hz].
    y : array of float
        Samples at ``f`` (e.g. [dB] or [deg]).
    i : int
        ``0 <= i < len(f) - 1``.
    level : float
        [the unit of ``y``]

    Returns
    -------
    (f_c, u) : (float, float)
        The crossing frequency [Hz] and its fraction of the interval ``[0, 1]``.
    """
    u = (y[i] - level) / (y[i] - y[i + 1])
    return float(np.exp(np.log(f[i]) + u * (np.log(f[i + 1]) - np.log(f[i])))), u


def remove_mean_angle(e):
    """Angle errors with their circular mean removed, wrapped (:func:`wrap`): an offset of
    the reference (an encoder zero half a turn from the resolver's) must not split the
    errors across the wrap, as subtracting the arithmetic mean of wrapped values would.

    Parameters
    ----------
    e : array of float
        Angle errors [rad].

    Returns
    -------
    array of float
        [rad], in ``[-pi, pi)``.
    """
    e = np.asarray(e, float)
    if e.size == 0:
        return e
    c = np.angle(np.mean(np.exp(1j * e)))
    return wrap(e - c)


def error_harmonics(theta_e, err, orders=(1, 2)):
    """Amplitudes of the electrical harmonics of an angle error, by least squares.

    The definition of the accuracy harmonics of the data sheet: ``err`` is fitted by
    ``c0 + sum_k (a_k cos(k theta_e) + b_k sin(k theta_e))`` over ``orders``; the
    amplitude of order ``k`` is ``hypot(a_k, b_k)``.  Over whole turns of uniformly
    sampled angle it equals the projection of :func:`angle_error_stats` up to float
    rounding and the leakage of orders not fitted.

    Parameters
    ----------
    theta_e : array of float
        Electrical angle of each sample [rad].
    err : array of float
        Angle error at each sample [rad].
    orders : sequence of int >= 1
        Electrical orders fitted.

    Returns
    -------
    tuple of float
        Amplitude of each order [rad].
    """
    cols = [np.ones_like(theta_e)]
    for k in orders:
        cols += [np.cos(k * theta_e), np.sin(k * theta_e)]
    c, *_ = np.linalg.lstsq(np.column_stack(cols), err, rcond=None)
    return tuple(math.hypot(c[2 * j + 1], c[2 * j + 2]) for j in range(len(orders)))


def angle_error_stats(trace, pole_pairs, skip_s=0.0):
    """Statistics of the electrical angle error ``pp (p_est - theta)`` of a trace.

    Over the rows where the reference angle is known (finite ``theta``) and
    ``t >= t[0] + skip_s``: the error with its circular mean removed
    (:func:`remove_mean_angle`), its rms (:func:`rms`), its largest magnitude, and the
    amplitude of each electrical order ``k`` of ``ERROR_ORDERS`` (1..10) as the projection
    ``2 |mean(e exp(-j k pp theta))|``; all in arcmin (``ARCMIN_PER_RAD_STATS``).  The
    calibration's and the capture's figure.

    Parameters
    ----------
    trace : mapping of arrays
        ``t`` [s], ``theta`` and ``p_est`` [rad, mechanical].
    pole_pairs : int >= 1
        Electrical turns per mechanical turn.
    skip_s : float >= 0
        Start of the trace left out [s].

    Returns
    -------
    dict
        ``rms_arcmin``, ``max_arcmin``, ``h1_arcmin``, ``h2_arcmin``,
        ``harmonics_arcmin`` (orders 1..10) and ``rows`` (rows used).
    """
    t = np.asarray(trace["t"])
    th = np.asarray(trace["theta"])
    ok = np.isfinite(th) & (t >= t[0] + skip_s)
    e = remove_mean_angle(pole_pairs * (np.asarray(trace["p_est"])[ok] - th[ok]))
    ang = pole_pairs * th[ok]
    h = [2.0 * abs(np.mean(e * np.exp(-1j * k * ang))) * ARCMIN_PER_RAD_STATS for k in ERROR_ORDERS]
    return {
        "rms_arcmin": float(rms(e) * ARCMIN_PER_RAD_STATS),
        "max_arcmin": float(np.max(np.abs(e)) * ARCMIN_PER_RAD_STATS),
        "h1_arcmin": float(h[0]),
        "h2_arcmin": float(h[1]),
        "harmonics_arcmin": [float(x) for x in h],  # electrical orders 1..10
        "rows": int(ok.sum()),
    }
