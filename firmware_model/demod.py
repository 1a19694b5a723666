"""Demodulation: ADC samples of SIN and COS to sin(P_RES) and cos(P_RES).

Two modes (``params.demod_mode``):

* rectify (one sample per ISR per channel): the sample is taken at a carrier
  peak or trough; its sign is flipped where the reference carrier at the
  sample instant is negative (peak/trough sign rectification).
* correlate (N = 2..16 samples per ISR): synchronous correlation with the
  Q15 reference carrier at the sample instants, normalised by 2/N, which
  is exact when the N samples of an ISR are spread evenly over half a carrier
  period or a whole one (the compiler only allows that).

Optional DC-offset removal: a first-order estimator per channel,
``dc += ((x << 16) - dc) >> dc_shift`` on the raw samples (in Q31), which
converges to the offset because the carrier averages to zero over its period.
"""

import numpy as np
from numba import njit

from firmware_model.qmath import sat16, sat32


@njit(cache=True)
def adc_to_q15(code, bits):
    """Unsigned ADC code to a signed Q15 sample with mid-scale removed.

    Scaling and overflow
    --------------------
    Input ``code`` in 0..2^bits-1 (``bits`` 8..16), mid-scale 2^(bits-1) is
    zero volts.  Output ``(code - 2^(bits-1)) << (16 - bits)``: Q15 fraction
    of the ADC full scale, exact (no rounding), saturated to int16 (only
    reachable by an out-of-range code).
    """
    c = np.int64(code) - (np.int64(1) << (bits - 1))
    return sat16(c << (16 - bits))


@njit(cache=True)
def _dc_track(dc, x_q15, shift):
    """One step of the DC estimator: ``dc + (((x << 16) - dc) >> shift)``.

    Scaling and overflow
    --------------------
    ``dc`` Q31, ``x_q15`` Q15; difference in int64 (33 bits), arithmetic
    right shift (floor), result saturated to Q31 (cannot saturate for a
    Q15 input: it stays between dc and x).
    """
    return sat32(dc + (((np.int64(x_q15) << 16) - dc) >> shift))


@njit(cache=True)
def demodulate(s, p, adc_sin, adc_cos, ref):
    """Demodulate one ISR's samples into ``s.sin_res`` / ``s.cos_res``.

    Updates ``adc_sin``, ``adc_cos`` (last sample), ``dc_*``, ``sin_res``,
    ``cos_res`` and the ``sat_adc`` / ``sat_demod`` counters.  Returns the
    number of ADC samples at a rail in this ISR.

    Scaling and overflow
    --------------------
    Samples Q15; DC-corrected sample ``(x << 16) - dc`` in Q31 (int64,
    saturated to Q31).  Rectify: ``sin_res = +-x_q31`` saturated (only
    ``-INT32_MIN`` saturates).  Correlate: ``acc = sum x_q31 * ref`` with a
    Q15 reference, Q46 in int64 (``|acc| <= 16 * 2^46 = 2^50``); output
    ``acc * 2 / N`` to Q31, i.e. ``acc >> (14 + log2 N)`` rounded half up,
    saturated to Q31.
    """
    n = p.n_samples
    bits = p.adc_bits
    top = (np.int64(1) << bits) - 1
    phase = s.phase
    clipped = 0
    acc_s = np.int64(0)
    acc_c = np.int64(0)
    for j in range(n):
        cs = np.int64(adc_sin[j])
        cc = np.int64(adc_cos[j])
        if cs <= 0 or cs >= top:
            clipped += 1
        if cc <= 0 or cc >= top:
            clipped += 1
        xs = adc_to_q15(cs, bits)
        xc = adc_to_q15(cc, bits)
        s.adc_sin = xs
        s.adc_cos = xc
        if p.dc_removal != 0:
            s.dc_sin = _dc_track(np.int64(s.dc_sin), xs, p.dc_shift)
            s.dc_cos = _dc_track(np.int64(s.dc_cos), xc, p.dc_shift)
            qs = sat32((xs << 16) - np.int64(s.dc_sin))
            qc = sat32((xc << 16) - np.int64(s.dc_cos))
        else:
            qs = xs << 16
            qc = xc << 16
        r = np.int64(ref[phase, j])
        if p.demod_mode == 0:
            if r < 0:
                qs = -qs
                qc = -qc
            acc_s = qs
            acc_c = qc
        else:
            acc_s += qs * r
            acc_c += qc * r
    if p.demod_mode == 0:
        out_s = acc_s
        out_c = acc_c
    else:
        sh = 14 + p.log2_n
        rnd = np.int64(1) << (sh - 1)
        out_s = (acc_s + rnd) >> sh
        out_c = (acc_c + rnd) >> sh
    vs = sat32(out_s)
    vc = sat32(out_c)
    if vs != out_s or vc != out_c:
        s.sat_demod = sat32(np.int64(s.sat_demod) + 1)
    s.sin_res = vs
    s.cos_res = vc
    if clipped > 0:
        s.sat_adc = sat32(np.int64(s.sat_adc) + clipped)
    return clipped
