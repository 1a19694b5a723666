"""The resolver: excitation carrier and the SIN/COS feedback signals with their impairments.

Ideal signals, with excitation ``REF = A sin(w_ex t)``::

    SIN = r A sin(w_ex t + phi) sin(p theta)
    COS = r A sin(w_ex t + phi) cos(p theta)

Modelled impairments (the ``[resolver]`` keys of ``docs/scenario.md``), all at once::

    c(t)  = sin(psi) + harmonic * sin(3 psi),         psi = w_ex t + phi
    v_sin = r A c(t) (sin(p theta) + e_s)                        + offset_sin_v + n_sin
    v_cos = r A c(t) ((1 + amplitude_imbalance) cos(p theta + quad) + e_c) + offset_cos_v + n_cos

* ``amplitude_imbalance`` is fractional and applies to the COS channel only: its gain is
  ``1 + amplitude_imbalance`` while SIN's is 1.
* ``quadrature_deg`` (``quad``) shifts the COS winding's electrical angle: the windings are
  ``90 deg - quad`` apart instead of 90 deg.
* ``harmonic`` is the amplitude, as a fraction of the fundamental, of a 3rd carrier harmonic
  present in both feedback signals (in phase with the shifted fundamental: ``sin(3 psi)``).  The
  reference ``excitation(t, p)`` that the firmware generates stays a pure sine.
* ``e_s``, ``e_c`` (``envelope_offset_sin``, ``envelope_offset_cos``) are envelope offsets,
  fractions of the signal amplitude ``r A``: a residual null voltage in phase with the carrier
  (it survives demodulation as a constant offset of ``sin_res`` / ``cos_res``, unlike a DC
  offset, which the carrier's sign alternation turns into a carrier-rate term).
* Offsets are DC [V] added after the winding.  Noise is white Gaussian with RMS
  ``noise_v_rms`` [V] per sample, independent on the two channels; the values ``n_sin``,
  ``n_cos`` are drawn by the caller (``noise_samples`` helps), so the random-number generator
  stays with the loop.

``theta`` is the mechanical rotor angle [rad] (unwrapped is fine); in the formulas ``p`` is the
pole pairs, while the kernels' argument ``p`` is the parameter record: a numpy structured record
(``RESOLVER_DTYPE``, float64 fields, built and validated by ``resolver_params``) that numba
passes by reference.  The kernels read fields as ``rec["name"]``, which works both jitted and in
``.py_func`` (attribute access works only under numba).
"""

import math

import numpy as np
from numba import njit

DEG = math.pi / 180.0

RESOLVER_DTYPE = np.dtype(
    [
        ("pole_pairs", np.float64),  # p, integer >= 1 stored as float64
        ("excitation_hz", np.float64),  # carrier frequency f_ex [Hz]
        ("excitation_v", np.float64),  # carrier amplitude A [V]
        ("ratio", np.float64),  # transformation ratio r [-]
        ("phase_shift_deg", np.float64),  # carrier phase shift phi [deg]
        ("amplitude_imbalance", np.float64),  # COS gain = 1 + this [-]
        ("offset_sin_v", np.float64),  # DC offset of SIN [V]
        ("offset_cos_v", np.float64),  # DC offset of COS [V]
        ("quadrature_deg", np.float64),  # COS winding angle error [deg]
        ("harmonic", np.float64),  # 3rd carrier harmonic, fraction of fundamental [-]
        ("noise_v_rms", np.float64),  # white noise per sample [V rms]
        ("envelope_offset_sin", np.float64),  # e_s, fraction of r A [-]
        ("envelope_offset_cos", np.float64),  # e_c, fraction of r A [-]
    ]
)


def _num(name, value, allowed, ok):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number; allowed: {allowed}") from None
    if not (math.isfinite(v) and ok(v)):
        raise ValueError(f"{name} = {value!r} is out of range; allowed: {allowed}")
    return v


def resolver_params(
    pole_pairs=1,
    excitation_hz=8000.0,
    excitation_v=4.0,
    ratio=0.5,
    phase_shift_deg=0.0,
    amplitude_imbalance=0.0,
    offset_sin_v=0.0,
    offset_cos_v=0.0,
    quadrature_deg=0.0,
    harmonic=0.0,
    noise_v_rms=0.0,
    envelope_offset_sin=0.0,
    envelope_offset_cos=0.0,
):
    """Build a validated resolver parameter record (``RESOLVER_DTYPE``).

    Parameters
    ----------
    pole_pairs : int >= 1
        Resolver pole pairs ("speed") ``p`` [-].
    excitation_hz : float > 0
        Carrier frequency [Hz] (typical 4-10 kHz; 8 kHz default).
    excitation_v : float > 0
        Carrier amplitude ``A`` [V] (typical 4-8 V).
    ratio : float > 0
        Transformation ratio ``r`` [-].
    phase_shift_deg : float in [-360, 360]
        Carrier phase shift ``phi`` through resolver, cabling and filters [deg].
    amplitude_imbalance : float > -1
        Fractional COS-channel gain error [-]: COS gain ``1 + amplitude_imbalance``, SIN gain 1.
    offset_sin_v, offset_cos_v : float
        DC offsets [V].
    quadrature_deg : float in [-90, 90]
        COS winding's electrical angle offset [deg]: ``cos(p theta + quad)``.
    harmonic : float in [0, 1]
        3rd carrier harmonic amplitude as a fraction of the fundamental [-].
    noise_v_rms : float >= 0
        White Gaussian noise per sample [V rms].
    envelope_offset_sin, envelope_offset_cos : float
        Envelope offsets ``e_s``, ``e_c`` in phase with the carrier, fractions of ``r A`` [-].

    Returns
    -------
    numpy.void
        A record of ``RESOLVER_DTYPE``.

    Raises
    ------
    ValueError
        Naming the field, its value and the allowed range.
    """
    if isinstance(pole_pairs, bool):
        raise ValueError(f"pole_pairs = {pole_pairs!r} is out of range; allowed: integer >= 1")
    pp = _num("pole_pairs", pole_pairs, "integer >= 1", lambda v: v >= 1 and v == int(v))
    rec = np.zeros(1, RESOLVER_DTYPE)[0]
    rec["pole_pairs"] = pp
    rec["excitation_hz"] = _num("excitation_hz", excitation_hz, "finite, > 0 Hz", lambda v: v > 0)
    rec["excitation_v"] = _num("excitation_v", excitation_v, "finite, > 0 V", lambda v: v > 0)
    rec["ratio"] = _num("ratio", ratio, "finite, > 0", lambda v: v > 0)
    rec["phase_shift_deg"] = _num(
        "phase_shift_deg", phase_shift_deg, "[-360, 360] deg", lambda v: -360 <= v <= 360
    )
    rec["amplitude_imbalance"] = _num(
        "amplitude_imbalance", amplitude_imbalance, "finite, > -1", lambda v: v > -1
    )
    rec["offset_sin_v"] = _num("offset_sin_v", offset_sin_v, "finite [V]", lambda v: True)
    rec["offset_cos_v"] = _num("offset_cos_v", offset_cos_v, "finite [V]", lambda v: True)
    rec["quadrature_deg"] = _num(
        "quadrature_deg", quadrature_deg, "[-90, 90] deg", lambda v: -90 <= v <= 90
    )
    rec["harmonic"] = _num("harmonic", harmonic, "[0, 1]", lambda v: 0 <= v <= 1)
    rec["noise_v_rms"] = _num("noise_v_rms", noise_v_rms, "finite, >= 0 V", lambda v: v >= 0)
    for name, value in (
        ("envelope_offset_sin", envelope_offset_sin),
        ("envelope_offset_cos", envelope_offset_cos),
    ):
        rec[name] = _num(name, value, "finite [-]", lambda v: True)
    return rec


@njit(cache=True)
def excitation(t, p):
    """Reference carrier ``A sin(2 pi f_ex t)`` [V] at time ``t`` [s] (pure sine, no harmonic).

    Parameters
    ----------
    t : float
        Time [s].
    p : RESOLVER_DTYPE record
    """
    return p["excitation_v"] * math.sin(2.0 * math.pi * p["excitation_hz"] * t)


@njit(cache=True)
def carrier(t, p):
    """Carrier as seen at the feedback windings, normalised [-]: ``sin(psi) + h sin(3 psi)``.

    ``psi = 2 pi f_ex t + phi`` [rad], ``h = p["harmonic"]``.

    Parameters
    ----------
    t : float or ndarray of float
        Time [s].
    p : RESOLVER_DTYPE record
        The resolver's parameters.
    """
    psi = 2.0 * math.pi * p["excitation_hz"] * t + p["phase_shift_deg"] * DEG
    if p["harmonic"] == 0.0:
        return math.sin(psi)  # the same value, one sine less per sample (~15 ns)
    return math.sin(psi) + p["harmonic"] * math.sin(3.0 * psi)


@njit(cache=True)
def resolver_signals(t, theta_m, p, n_sin, n_cos):
    """SIN and COS feedback voltages at time ``t`` for mechanical angle ``theta_m``.

    Parameters
    ----------
    t : float
        Time [s] (the sample instant).
    theta_m : float
        Mechanical rotor angle [rad], unwrapped or not.
    p : RESOLVER_DTYPE record
    n_sin, n_cos : float
        Noise samples [V] to add (drawn by the caller with RMS ``p["noise_v_rms"]``; 0 for none).

    Returns
    -------
    (v_sin, v_cos) : tuple of float
        [V], see the module docstring for the formula.
    """
    return signals_at_carrier(carrier(t, p), theta_m, p, n_sin, n_cos)


@njit(cache=True)
def signals_at_carrier(c, theta_m, p, n_sin, n_cos):
    """``resolver_signals`` given the carrier value ``c = carrier(t, p)`` at the instant:
    the closed loop tabulates the carrier per sample instant, since it repeats every
    isr_hz / excitation_hz ISRs.

    Parameters
    ----------
    c : float
        The carrier value at the instant.
    theta_m : float
        Mechanical rotor angle [rad].
    p : RESOLVER_DTYPE record
        The resolver's parameters.
    n_sin, n_cos : float
        The noise on SIN and COS [V].
    """
    amp = p["ratio"] * p["excitation_v"] * c
    e = p["pole_pairs"] * theta_m
    v_sin = amp * math.sin(e) + p["offset_sin_v"] + n_sin
    v_cos = (
        amp * (1.0 + p["amplitude_imbalance"]) * math.cos(e + p["quadrature_deg"] * DEG)
        + p["offset_cos_v"]
        + n_cos
    )
    # Added only when present, so that signals without them are bit for bit as before.
    if p["envelope_offset_sin"] != 0.0:
        v_sin += amp * p["envelope_offset_sin"]
    if p["envelope_offset_cos"] != 0.0:
        v_cos += amp * p["envelope_offset_cos"]
    return v_sin, v_cos


def noise_samples(rng, p, n):
    """Draw ``n`` noise samples per channel for ``resolver_signals``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Owned by the caller.
    p : RESOLVER_DTYPE record
    n : int >= 0

    Returns
    -------
    (n_sin, n_cos) : float64 arrays of shape (n,)
        White Gaussian, RMS ``p["noise_v_rms"]`` [V] (zeros if it is 0; the generator is then not
        advanced).
    """
    sigma = float(p["noise_v_rms"])
    if sigma == 0.0:
        return np.zeros(n), np.zeros(n)
    draws = rng.standard_normal((2, n)) * sigma
    return np.ascontiguousarray(draws[0]), np.ascontiguousarray(draws[1])
