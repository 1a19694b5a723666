"""When the firmware samples: the ADC sample instants within an ISR period, and the
carrier reference the demodulator correlates those samples with.

The samples of ISR ``k`` are taken within its own period ``T = 1 / isr_hz``: sample ``j``
of ``n`` at ``(t0 + j T / n) mod T`` after the period starts (``t0`` the first sample's
instant).  :func:`sample_offsets` is the one place those instants are computed.
"""

import math

import numpy as np

TWO_PI = 2.0 * math.pi

__all__ = ["demod_reference", "sample_offset", "sample_offsets"]


def sample_offset(t0, j, n, T):
    """Instant of sample ``j`` of ``n`` within the ISR period [s]: ``(t0 + j T/n) mod T``.

    Parameters
    ----------
    t0 : float, 0 <= t0 < T
        Instant of the first sample within the period [s].
    j : int in 0..n-1
        The sample.
    n : int >= 1
        Samples per ISR.
    T : float > 0
        The ISR period [s].

    Returns
    -------
    float
        ``t0 + j * T / n``, less ``T`` when that reaches ``T`` [s] (in ``[0, T)``).
    """
    t = t0 + j * T / n
    return t - T if t >= T else t


def sample_offsets(isr_hz, samples_per_isr, sample_time_us):
    """Every ADC sample instant of an ISR within its period [s], in sample order.

    The arithmetic the parameter compiler (:func:`demod_reference`), the scenario's
    latency rule and the timeline's schedule all use: ``T = 1 / isr_hz``,
    ``t0 = sample_time_us * 1e-6``, then :func:`sample_offset` for each sample.

    Parameters
    ----------
    isr_hz : float > 0
        ISR rate [Hz].
    samples_per_isr : int in {1, 2, 4, 8, 16}
        ADC samples per ISR.
    sample_time_us : float, 0 <= t < 1e6 / isr_hz
        Instant of the first sample within the ISR period [us].

    Returns
    -------
    tuple of float
        ``samples_per_isr`` instants [s], each in ``[0, T)``; entry ``j`` is sample ``j``
        (not sorted: a wrapped sample comes before the first).
    """
    T = 1.0 / isr_hz
    t0 = sample_time_us * 1e-6
    n = samples_per_isr
    return tuple(sample_offset(t0, j, n, T) for j in range(n))


def demod_reference(cfg):
    """Q15 reference table (M phases x N samples) of the carrier at the sample instants.

    Entry ``[m, j]`` is ``sin(2 pi f_ex (m T + t_j) + phi)`` in Q15 (rounded half
    to even, saturated at 32767), ``t_j = (sample_time + j T / N) mod T``
    (:func:`sample_offsets`: the samples of ISR ``k`` are taken within its period).  In
    rectify mode only its sign is used.  ``M = round(isr_hz / excitation_hz)``
    (``compile_params`` checks that the ratio is one of ``registers.CARRIER_RATIOS``
    before calling this).

    Parameters
    ----------
    cfg : firmware_model.params.FirmwareConfig
        Reads ``isr_hz`` [Hz], ``excitation_hz`` [Hz], ``samples_per_isr``,
        ``sample_time_us`` [us] and ``carrier_phase_deg`` [deg].

    Returns
    -------
    numpy.ndarray of int16, shape (M, N)
        The reference, Q15.

    Scaling and overflow
    --------------------
    The sine is computed in float64 (``math.sin``, [-1, 1]).  Output: int16 array of
    shape ``(M, N)``, Q15 (1.0 = 32768): ``round(v * 32768)`` with Python's ``round``
    (round half to even; ``v * 32768`` is exact in float64), saturated to
    [-32768, 32767], so only ``v = 1.0`` (32768) saturates, to 32767; ``v = -1.0``
    gives -32768 exactly.  Nothing wraps.
    """
    T = 1.0 / cfg.isr_hz
    m_ph = int(round(cfg.isr_hz / cfg.excitation_hz))
    offs = sample_offsets(cfg.isr_hz, cfg.samples_per_isr, cfg.sample_time_us)
    ref = np.zeros((m_ph, len(offs)), np.int16)
    phi = math.radians(cfg.carrier_phase_deg)
    for m in range(m_ph):
        for j, tj in enumerate(offs):
            t = m * T + tj
            v = math.sin(TWO_PI * cfg.excitation_hz * t + phi)
            ref[m, j] = max(-32768, min(32767, round(v * 32768.0)))
    return ref
