"""The signal operations every measurement shares, one implementation each.

Angle wrap, rms, the least-squares sine fit, the log-linear interpolation of a crossing,
the angle-error statistics and the one estimator of the angle-error harmonics.  The
operations and their order are part of each definition: every caller gets the same bits.
"""

import math

import numpy as np

from rdc.config import ARCMIN_PER_RAD, ERROR_ORDERS

TWO_PI = 2.0 * math.pi
#: Rows of the design matrix :func:`error_harmonics` factors at a time (bounds its memory
#: on long captures: 2^16 rows of 22 columns, 11.5 MB).
_LSQ_BLOCK = 65536
#: Relative float tolerance of a whole number of turns (:func:`whole_turn_rows`).
_TURN_TOL = 1e-9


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


def turns_covered(theta_e):
    """Turns of angle ``n`` samples cover: the range of the unwrapped angle (``np.unwrap``:
    the angle must move less than half a turn from one sample to the next) times ``n /
    (n - 1)``, i.e. each sample stands for the angle up to the next one, so that ``n``
    samples a step ``2 pi / n`` apart cover one turn and ``n`` samples over a time ``T``
    at a constant speed at least ``T`` of motion.

    Parameters
    ----------
    theta_e : array of float
        Angle of each sample [rad] (wrapped or not).

    Returns
    -------
    float
        [turns] (0 for fewer than two samples).
    """
    u = np.unwrap(np.asarray(theta_e, float))
    if u.size < 2:
        return 0.0
    return float((u.max() - u.min()) / TWO_PI * u.size / (u.size - 1))


def whole_turn_rows(theta_e):
    """The samples the harmonics are fitted over: the last ones that cover the largest
    whole number ``N = floor(turns_covered(theta_e))`` of turns (the latest first sample
    whose suffix covers ``N`` turns, :func:`turns_covered`; both to a relative 1e-9, the
    float rounding of a sample grid that covers exactly ``N`` turns).

    Parameters
    ----------
    theta_e : array of float
        Angle of each sample [rad] (wrapped or not).

    Returns
    -------
    (start, turns) : (int or None, float)
        Index of the first sample fitted (``theta_e[start:]``; None when the samples cover
        less than one whole turn) and ``turns_covered(theta_e)``.
    """
    u = np.unwrap(np.asarray(theta_e, float))
    turns = turns_covered(u)
    whole = math.floor(turns * (1 + _TURN_TOL))
    if whole < 1:
        return None, turns
    n = np.arange(u.size, 0, -1)[:-1]  # samples in each suffix u[j:], j < size - 1
    hi = np.maximum.accumulate(u[::-1])[::-1][:-1]
    lo = np.minimum.accumulate(u[::-1])[::-1][:-1]
    cover = (hi - lo) / TWO_PI * n / (n - 1)
    return int(np.nonzero(cover * (1 + _TURN_TOL) >= whole)[0][-1]), turns


def error_harmonics(theta_e, err, orders=ERROR_ORDERS):
    """Amplitudes of the electrical harmonics of an angle error: the one estimator (the
    data sheet's ``accuracy_h1/h2_arcmin``, the calibration's and the capture's
    ``h1_arcmin``, ``h2_arcmin``, ``harmonics_arcmin``).

    Definition, over the samples given (which samples is the caller's: the data sheet's
    last mechanical turn, the calibration's and the capture's rows after the tracking
    loop's start-up where the reference angle is known):

    0. the fit is over whole turns: the last samples that cover the largest whole number
       of turns the samples cover (:func:`whole_turn_rows`, :func:`turns_covered`); when
       they cover less than one whole turn there are no figures (None): the amplitudes of
       orders 1..10 are not identifiable from part of a turn (below);
    1. the error is centred on its circular mean and wrapped, ``e = wrap(err -
       arg(mean(exp(j err))))`` (:func:`remove_mean_angle`), so that an offset near half a
       turn does not split it across the wrap;
    2. ``e_i ~ c_0 + sum_k (a_k cos(k theta_i) + b_k sin(k theta_i))``, ``k`` over
       ``orders``, is fitted by linear least squares (every sample weighted alike: the
       coefficients minimise ``sum_i`` of the squared residuals; Householder QR of the
       design matrix in blocks of ``_LSQ_BLOCK`` rows, then the minimum-norm solution of
       the triangular system);
    3. the amplitude of order ``k`` is ``hypot(a_k, b_k)``: the peak of the fitted
       sinusoid of period ``2 pi / k`` in the electrical angle, in the unit of ``err``
       (rad of electrical angle here; the reports multiply by ``ARCMIN_PER_RAD``).

    Least squares rather than the projection ``2 |mean(e exp(-j k theta))|``: the
    projection is exact only when the angles cover whole turns uniformly (the sampled
    exponentials are then orthogonal); at a varying speed or with a duplicated end sample
    it leaks between orders and from the mean.  Least squares is exact, up to float
    rounding, for any coverage that determines the model: an error made of orders in
    ``orders`` is recovered whatever the angles.  What it cannot separate: orders not
    fitted (above the last of ``orders``) leak into the fitted ones unless the coverage is
    whole uniform turns (hence step 0), and over less than about one turn the columns
    become nearly dependent (the design's condition number is ``sqrt 2`` for whole
    uniform turns, about 250 over 0.8 of a turn and 2e7 over half a turn for orders
    1..10), so noise in ``err`` would be amplified by up to that factor (hence the None).

    Parameters
    ----------
    theta_e : array of float
        Electrical angle of each sample [rad] (wrapped or not; it must move less than half
        a turn between samples).
    err : array of float
        Angle error at each sample [rad] (any multiple of a turn: it is wrapped).
    orders : sequence of int >= 1
        Electrical orders fitted (all of them are fitted together; the default is
        ``ERROR_ORDERS``, 1..10, which every report uses, so that they agree bit for bit).

    Returns
    -------
    tuple of float or None
        Amplitude of each order of ``orders`` [the unit of ``err``]; None when the samples
        cover less than one whole turn (:func:`turns_covered` says how much they cover).
    """
    start, _ = whole_turn_rows(theta_e)
    if start is None:
        return None
    theta_e = np.asarray(theta_e, float)[start:]
    e = remove_mean_angle(np.asarray(err, float)[start:])
    m = 1 + 2 * len(orders)
    r = np.zeros((0, m + 1))
    for i in range(0, e.size, _LSQ_BLOCK):
        th = theta_e[i : i + _LSQ_BLOCK]
        cols = [np.ones_like(th)]
        for k in orders:
            cols += [np.cos(k * th), np.sin(k * th)]
        cols.append(e[i : i + _LSQ_BLOCK])
        r = np.linalg.qr(np.vstack([r, np.column_stack(cols)]), mode="r")
    c, *_ = np.linalg.lstsq(r[:m, :m], r[:m, m], rcond=None)
    return tuple(math.hypot(c[2 * j + 1], c[2 * j + 2]) for j in range(len(orders)))


def harmonics_text(stats, what="the data"):
    """The printed 1st and 2nd harmonics of :func:`angle_error_stats` (``capture``,
    ``calibrate``, ``calibration.png``): ``"1st harmonic 1.2, 2nd 0.3 arcmin"``, or why
    there are none: ``"harmonics need one whole turn (WHAT covers 0.8)"``.

    Parameters
    ----------
    stats : dict
        :func:`angle_error_stats`.
    what : str
        What covers the angle, for the message.
    """
    if stats["h1_arcmin"] is None:
        return f"harmonics need one whole electrical turn ({what} covers {stats['turns']:.2g})"
    return f"1st harmonic {stats['h1_arcmin']:.3g}, 2nd {stats['h2_arcmin']:.3g} arcmin"


def angle_error(trace, pole_pairs, skip_s=0.0):
    """The electrical angle and angle error of a trace with a reference angle, over the
    rows where the reference is known (finite ``theta``) and ``t >= t[0] + skip_s``.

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
    (theta_e, err) : (array of float, array of float)
        ``pp theta`` and ``pp (p_est - theta)`` [rad, electrical] at those rows (``err`` not
        wrapped: :func:`remove_mean_angle` and :func:`error_harmonics` wrap it).
    """
    t = np.asarray(trace["t"])
    th = np.asarray(trace["theta"])
    ok = np.isfinite(th) & (t >= t[0] + skip_s)
    return pole_pairs * th[ok], pole_pairs * (np.asarray(trace["p_est"])[ok] - th[ok])


def angle_error_stats(trace, pole_pairs, skip_s=0.0):
    """Statistics of the electrical angle error ``pp (p_est - theta)`` of a trace: the
    calibration's and the capture's figures.

    Over the rows of :func:`angle_error`: the error with its circular mean removed
    (:func:`remove_mean_angle`), its rms (:func:`rms`), its largest magnitude, and the
    amplitude of each electrical order of ``ERROR_ORDERS`` (1..10) by
    :func:`error_harmonics` (the estimator the data sheet uses too; over the last rows
    that cover whole turns, None over less than one turn); all in arcmin
    (``ARCMIN_PER_RAD``).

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
        ``harmonics_arcmin`` (orders 1..10; each None when the rows cover less than one
        whole electrical turn), ``turns`` (electrical turns the rows cover,
        :func:`turns_covered`) and ``rows`` (rows used).
    """
    theta_e, err = angle_error(trace, pole_pairs, skip_s)
    e = remove_mean_angle(err)
    h = error_harmonics(theta_e, err, ERROR_ORDERS)
    h = None if h is None else [float(x * ARCMIN_PER_RAD) for x in h]
    return {
        "rms_arcmin": float(rms(e) * ARCMIN_PER_RAD),
        "max_arcmin": float(np.max(np.abs(e)) * ARCMIN_PER_RAD),
        "h1_arcmin": None if h is None else h[0],
        "h2_arcmin": None if h is None else h[1],
        "harmonics_arcmin": h,  # electrical orders 1..10
        "turns": turns_covered(theta_e),
        "rows": int(e.size),
    }
