"""Sine and cosine of a binary angle (2^32 counts per turn), in Q31 and Q15.

These feed the cross-product error detector
``sin(a) cos(b) - cos(a) sin(b)`` (see ``firmware_model.tracking``), so sine
and cosine come from the same table and the same arithmetic.

Method: table plus angle-addition correction
--------------------------------------------
A 1024-entry sine table sampled at the *centres* of 1024 equal sectors,
``SIN_TABLE[k] = round(sin((k + 1/2) * 2*pi / 1024) * 2^31)`` (int32, 4 KiB).
Sampling at sector centres means no entry is +-1.0 (the largest is
``cos(pi/1024)``, 2147473542), so every entry fits int32, and the remainder is
centred.  The cosine of a centre is the sine of the centre a quarter turn on:
``C_k = SIN_TABLE[(k + 256) mod 1024]``.

For an angle ``u`` (as uint32): ``k = u >> 22`` (top 10 bits), remainder
``r = (u & (2^22 - 1)) - 2^21`` in [-2^21, 2^21), so ``u = (k + 1/2) 2^22 + r``
and ``d = r * 2*pi / 2^32`` rad, ``|d| <= pi/1024``.  Then

    sin(a) = S_k cos(d) + C_k sin(d),      cos(a) = C_k cos(d) - S_k sin(d)

with ``sin(d) ~ d - d^3/6`` and ``1 - cos(d) ~ d^2/2`` (the next terms are
below 0.00002 and 0.008 Q31 LSB).  In integers:

* ``sd0 = (r * PI_Q29) >> 21``: ``d`` in Q39 (``PI_Q29 = round(pi * 2^29)``);
* ``d2 = (sd0 * sd0) >> 39`` (d^2, Q39); ``d3 = (d2 * sd0) >> 39`` (Q39);
  ``sd = sd0 - ((d3 * ONE_SIXTH_Q32) >> 32)``: ``sin(d)`` in Q39;
* ``cm = (sd0 * sd0) >> 31``: ``1 - cos(d) = d^2/2`` in Q48;
* ``sin = sat32(S + shr_round(C*sd - ((S*cm) >> 9), 39))``,
  ``cos = sat32(C + shr_round(-S*sd - ((C*cm) >> 9), 39))``.

The corrections are formed in Q70 (|C*sd| < 2^61.7) and rounded once (half
up); all other shifts are arithmetic (floor).  This is second-order
(derivative-exact) interpolation: much better than linear interpolation,
which would need ~150 000 entries for Q31 accuracy.

Accuracy (error budget in Q31 LSB, and measured)
------------------------------------------------
Table rounding 0.5 (times ``cos d``) + 0.5 * ``|sin d|`` (the cosine entry's
rounding, <= 0.0016) + final rounding 0.5 + ``sin(d)`` approximation
(Q39 floors, ``PI_Q29`` rounding, omitted d^5/120) <= 0.012 + ``1 - cos d``
approximation (omitted d^4/24 = 0.008, floors) <= 0.009, total
**<= 1.03 LSB** (``TRIG_Q31_BOUND_LSB``).  Measured worst case against
``math.sin`` / ``math.cos`` over 2^24 random angles, every sector edge and
centre with their neighbours, the edge corpus and a dense sweep around
90 deg: 1.0036 LSB (sine) and 1.0053 LSB (cosine).

Q15 is the Q31 result rounded: ``sat16((v + 2^15) >> 16)`` (round half up).
Its error is at most 0.5 + 1.03 / 2^16 = 0.50002 LSB (Q15); measured
0.500013 LSB outside the saturation zone, 1.0 LSB inside it (at 90 deg).

Saturation
----------
+1.0 is not representable.  At exactly 90 deg (``angle = 2^30``) the Q31
sine computes to 2^31 and saturates to 2^31 - 1 (error 1 LSB); likewise the
cosine at 0.  -1.0 (-2^31) is representable and is returned at 270 deg /
180 deg.  In Q15, wherever the exact value exceeds 32767.5 / 32768 (within
about 0.32 deg of 90 deg for the sine, of 0 deg for the cosine) the result
saturates to 32767, an error of up to 1 LSB (Q15).
"""

import math

import numpy as np
from numba import njit

from firmware_model.qmath import sat16, sat32, shr_round

# log2 of the table length and the table length (sectors per turn).
SIN_TABLE_BITS = 10
SIN_TABLE_SIZE = 1 << SIN_TABLE_BITS

# Sine table at sector centres: SIN_TABLE[k] = round(sin((k + 1/2) * 2*pi / 1024) * 2^31),
# k = 0..1023, Q31 (int32, read-only).  No entry is +-1.0.  float64 is accurate to
# ~2^-21 LSB here and the closest value is 2^-12 LSB from a rounding tie (checked
# against a big-int computation in tests/ref_cordic.py).
SIN_TABLE = np.array(
    [
        math.floor(math.sin((k + 0.5) * 2.0 * math.pi / SIN_TABLE_SIZE) * 2.0**31 + 0.5)
        for k in range(SIN_TABLE_SIZE)
    ],
    dtype=np.int32,
)
SIN_TABLE.flags.writeable = False

# pi in Q29: round(pi * 2^29) = 1686629713 (radians per half-turn, for r -> d).
PI_Q29 = 1686629713
# 1/6 in Q32: round(2^32 / 6) = 715827883 (for d^3 / 6).
ONE_SIXTH_Q32 = 715827883

# Derived worst-case error bound of sin_cos_q31 in Q31 LSB (see module docstring).
TRIG_Q31_BOUND_LSB = 1.03
# Worst-case error bound of sin_cos_q15 in Q15 LSB outside the saturation zone.
TRIG_Q15_BOUND_LSB = 0.5 + TRIG_Q31_BOUND_LSB / 65536.0


@njit(cache=True)
def _sin_cos_q31_kernel(angle, sin_table):
    """Sine and cosine of a binary angle in Q31 (the jitted kernel).

    ``sin_table`` is ``SIN_TABLE`` (1024 entries).  Method in the module
    docstring.  Returns ``(s, c)``.

    Scaling and overflow
    --------------------
    Input: binary angle, 2^32 counts per turn (int32 range; any integer is
    taken modulo 2^32).  Outputs: Q31 sine and cosine in [-2^31, 2^31 - 1];
    +1.0 saturates to 2^31 - 1 (at 90 deg for the sine, 0 deg for the
    cosine).  Accumulators int64: corrections in Q70 below 2^62, rounded
    once to Q31 (round half up); the other shifts floor.  Error <= 1.03 LSB.
    """
    u = np.int64(angle) & np.int64(0xFFFFFFFF)
    k = u >> 22
    r = (u & np.int64(0x3FFFFF)) - np.int64(1 << 21)
    s_k = np.int64(sin_table[k])
    c_k = np.int64(sin_table[(k + 256) & 1023])

    sd0 = (r * np.int64(PI_Q29)) >> 21  # d, Q39
    d2 = (sd0 * sd0) >> 39  # d^2, Q39
    d3 = (d2 * sd0) >> 39  # d^3, Q39
    sd = sd0 - ((d3 * np.int64(ONE_SIXTH_Q32)) >> 32)  # sin(d), Q39
    cm = (sd0 * sd0) >> 31  # 1 - cos(d) = d^2 / 2, Q48

    corr_s = c_k * sd - ((s_k * cm) >> 9)  # Q70
    corr_c = -(s_k * sd) - ((c_k * cm) >> 9)  # Q70
    s = sat32(s_k + shr_round(corr_s, 39))
    c = sat32(c_k + shr_round(corr_c, 39))
    return s, c


@njit(cache=True)
def _sin_cos_q15_kernel(angle, sin_table):
    """Sine and cosine of a binary angle in Q15 (the jitted kernel).

    The Q31 results of ``_sin_cos_q31_kernel`` rounded to Q15.

    Scaling and overflow
    --------------------
    Input: binary angle, 2^32 per turn (taken modulo 2^32).  Outputs Q15 in
    [-32768, 32767]: ``sat16((v31 + 2^15) >> 16)``, round half up, saturated
    (+1.0 and values above 32767.5 / 32768 give 32767).  Error <= 0.50002
    LSB outside the saturation zone, <= 1 LSB inside it.
    """
    s, c = _sin_cos_q31_kernel(angle, sin_table)
    return sat16((s + np.int64(1 << 15)) >> 16), sat16((c + np.int64(1 << 15)) >> 16)


def _check_angle(angle):
    try:
        a = int(angle)
    except (TypeError, ValueError):
        raise ValueError(f"angle must be an integer binary angle, got {angle!r}") from None
    if a != angle:
        raise ValueError(f"angle must be an integer binary angle, got {angle!r}")
    return a


def sin_cos_q31(angle):
    """Sine and cosine of a binary angle, Q31.

    Parameters
    ----------
    angle : int
        Binary angle, 2^32 counts per turn (int32 range; other integers are
        taken modulo 2^32).

    Returns
    -------
    s, c : int
        ``sin`` and ``cos`` in Q31, within 1.03 LSB of the exact values;
        +1.0 saturates to 2^31 - 1.

    Scaling and overflow
    --------------------
    As ``_sin_cos_q31_kernel``: angle 2^32 per turn (modular), outputs Q31
    int32 range, int64 accumulators, one round-half-up rounding, saturating
    at +1.0.
    """
    return _sin_cos_q31_kernel(_check_angle(angle), SIN_TABLE)


def sin_cos_q15(angle):
    """Sine and cosine of a binary angle, Q15.

    Parameters
    ----------
    angle : int
        Binary angle, 2^32 counts per turn (int32 range; other integers are
        taken modulo 2^32).

    Returns
    -------
    s, c : int
        ``sin`` and ``cos`` in Q15, within 0.50002 LSB of the exact values
        (1 LSB where the exact value exceeds 32767.5 / 32768 and the result
        saturates to 32767).

    Scaling and overflow
    --------------------
    As ``_sin_cos_q15_kernel``: the Q31 result rounded half up to Q15 and
    saturated to int16.
    """
    return _sin_cos_q15_kernel(_check_angle(angle), SIN_TABLE)
