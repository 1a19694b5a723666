"""Figures of a measured frequency response: gain and phase, the -3 dB point, the
stability margins of an open loop, and the reliable range of a checked measurement.

Crossings are interpolated between the measured points, linear in the response and
log-linear in frequency (:func:`rdc.analysis.signals.crossing`).
"""

import numpy as np

from rdc.analysis.signals import crossing, first_below
from rdc.config import BANDWIDTH_DB


def reliable_end(ok):
    """Index one past the reliable range: the first of two consecutive unreliable points
    (a lone outlier is skipped over), or len(ok).

    Parameters
    ----------
    ok : array of bool
        Reliability of each measured point (``measure(..., check=True)["reliable"]``).

    Returns
    -------
    int
    """
    ok = np.asarray(ok, bool)
    for i in range(1, len(ok)):
        if not ok[i] and (i + 1 == len(ok) or not ok[i + 1]):
            return i
    return len(ok)


def minus_3db_hz(f, h):
    """First frequency where |h| falls below -3 dB (``BANDWIDTH_DB``), log-linear
    interpolation (:func:`rdc.analysis.signals.crossing`), or None.

    Parameters
    ----------
    f : array of float > 0
        Frequencies, increasing [Hz].
    h : array of complex
        The response at ``f``.

    Returns
    -------
    float or None
        [Hz]; None when no point is below -3 dB or the first one is.
    """
    mag = db(h)
    i = first_below(mag, BANDWIDTH_DB)
    if i is None:
        return None
    return crossing(f, mag, i, BANDWIDTH_DB)[0]


def db(h):
    """Gain ``20 log10 |h|`` of a response.

    Parameters
    ----------
    h : array of complex
        The response.

    Returns
    -------
    array of float
        [dB]
    """
    return 20.0 * np.log10(np.abs(h))


def phase_deg(h):
    """Phase of a response, unwrapped along the array.

    Parameters
    ----------
    h : array of complex
        The response.

    Returns
    -------
    array of float
        [deg]
    """
    return np.degrees(np.unwrap(np.angle(h)))


def margins(f, h, reliable=None):
    """Crossover frequency [Hz], phase margin [deg] and gain margin [dB] of an open loop
    sampled at ``f`` (log-linear interpolation between samples); None where absent.
    With ``reliable`` (mask) only the points before the first two unreliable ones in a row
    are used (``reliable_end``).

    Parameters
    ----------
    f : array of float > 0
        Frequencies, increasing [Hz].
    h : array of complex
        The open loop at ``f``.
    reliable : array of bool or None
        Reliability of each point.

    Returns
    -------
    (fc, pm, gm) : float or None each
        Crossover [Hz] (first fall through 0 dB), phase margin there [deg], gain margin
        at the first fall through -180 deg [dB].
    """
    if reliable is not None:
        end = reliable_end(reliable)
        f, h = np.asarray(f)[:end], np.asarray(h)[:end]
    mag = db(h)
    ph = phase_deg(h)
    fc = pm = gm = None
    idx = np.flatnonzero((mag[:-1] >= 0) & (mag[1:] < 0))
    if idx.size:
        i = idx[0]
        fc, u = crossing(f, mag, i, 0.0)
        pm = float(180.0 + ph[i] + u * (ph[i + 1] - ph[i]))
    idx = np.flatnonzero((ph[:-1] > -180) & (ph[1:] <= -180))
    if idx.size:
        i = idx[0]
        _, u = crossing(f, ph, i, -180.0)
        gm = float(-(mag[i] + u * (mag[i + 1] - mag[i])))
    return fc, pm, gm


def margin_marks(f, h, reliable=None):
    """What a Bode figure of an open loop marks: :func:`margins` and the frequencies they
    are read at.

    Parameters
    ----------
    f : array of float > 0
        Frequencies, increasing [Hz].
    h : array of complex
        The open loop at ``f``.
    reliable : array of bool or None
        Reliability of each point (as :func:`margins`).

    Returns
    -------
    dict
        ``crossover_hz``, ``phase_margin_deg``, ``gain_margin_db`` (:func:`margins`),
        ``phase_crossover_hz`` (first fall through -180 deg [Hz]) and ``measured_to_hz``
        (the highest frequency the margins are read from [Hz]); None where absent.
    """
    f, h = np.asarray(f, float), np.asarray(h)
    end = len(f) if reliable is None else reliable_end(reliable)
    fc, pm, gm = margins(f, h, reliable)
    ph = phase_deg(h[:end])
    idx = np.flatnonzero((ph[:-1] > -180) & (ph[1:] <= -180))
    f180 = crossing(f[:end], ph, idx[0], -180.0)[0] if idx.size else None
    return {
        "crossover_hz": fc,
        "phase_margin_deg": pm,
        "gain_margin_db": gm,
        "phase_crossover_hz": f180,
        "measured_to_hz": float(f[end - 1]) if end else None,
    }
