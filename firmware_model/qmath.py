"""Q15/Q31 fixed-point primitives: saturation, wrap, add, multiply, shifts, conversions.

Conventions for every function in this module
---------------------------------------------
* Arguments are integers holding a value in the range of the stated format
  (Q15: int16 range, Q31 and binary angles: int32 range).  Inside, every
  value is widened to int64 first, so the numba-compiled function and its
  ``.py_func`` (which sees numpy scalars that would otherwise wrap silently)
  compute the same thing.
* Results are returned as int64 holding a value inside the stated output
  range, so storing them into an int16/int32 register is exact.
* Nothing here relies on signed int64 overflow (undefined in LLVM): every
  intermediate is bounded well inside int64 by the input ranges.
* Rounding rules are in the name: ``mul_*`` floor (arithmetic right shift),
  ``rmul_*`` round half up, ``shr_round`` round half up.

Which multiply the firmware uses where: every loop gain goes through
``firmware_model.gains.gain`` (an int32 mantissa and a right shift, rounded
half up: the rounding error is at most half an output LSB); the signal
products -- ``sin^2 + cos^2`` of the amplitude monitor and the cross-product
error detector ``sin(P_RES)cos(P_RD) - cos(P_RES)sin(P_RD)`` -- use
``mul_q31`` (floor, bit-exact with CMSIS-DSP ``arm_mult_q31``) and the
saturating ``add_q31`` / ``sub_q31``.  ``rmul_q31`` and ``mul_q15`` are
provided (and proven) for firmware variants and users' own code; the ISR does
not call them.
"""

import math

import numpy as np
from numba import njit

INT16_MIN = -(2**15)
INT16_MAX = 2**15 - 1
INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1


@njit(cache=True)
def sat16(x):
    """Saturate an integer to the int16 range.

    Scaling and overflow
    --------------------
    Input any int64; output in [-32768, 32767], same scale as the input.
    Saturates (clamps); no rounding.
    """
    x = np.int64(x)
    if x > INT16_MAX:
        return np.int64(INT16_MAX)
    if x < INT16_MIN:
        return np.int64(INT16_MIN)
    return x


@njit(cache=True)
def sat32(x):
    """Saturate an integer to the int32 range.

    Scaling and overflow
    --------------------
    Input any int64; output in [-2^31, 2^31 - 1], same scale as the input.
    Saturates (clamps); no rounding.
    """
    x = np.int64(x)
    if x > INT32_MAX:
        return np.int64(INT32_MAX)
    if x < INT32_MIN:
        return np.int64(INT32_MIN)
    return x


@njit(cache=True)
def wrap32(x):
    """Two's-complement wrap of an integer to int32 (what a C cast does).

    Scaling and overflow
    --------------------
    Input any int64; output in [-2^31, 2^31 - 1] congruent to the input
    modulo 2^32.  Wraps; never saturates.  Implemented with a mask, so no
    signed overflow occurs on the way.
    """
    y = np.int64(x) & np.int64(0xFFFFFFFF)
    if y >= np.int64(0x80000000):
        y -= np.int64(0x100000000)
    return y


@njit(cache=True)
def add_q15(a, b):
    """Saturating Q15 addition, bit-exact with ``arm_add_q15``.

    Scaling and overflow
    --------------------
    Inputs Q15 (int16 range); sum formed in int64, output Q15 saturated to
    [-32768, 32767].  No rounding (exact sum).
    """
    return sat16(np.int64(a) + np.int64(b))


@njit(cache=True)
def sub_q15(a, b):
    """Saturating Q15 subtraction ``a - b``, bit-exact with ``arm_sub_q15``.

    Scaling and overflow
    --------------------
    Inputs Q15; difference in int64, output Q15 saturated.  No rounding.
    """
    return sat16(np.int64(a) - np.int64(b))


@njit(cache=True)
def add_q31(a, b):
    """Saturating Q31 addition, bit-exact with ``arm_add_q31``.

    Scaling and overflow
    --------------------
    Inputs Q31 (int32 range); sum in int64, output Q31 saturated to
    [-2^31, 2^31 - 1].  No rounding.
    """
    return sat32(np.int64(a) + np.int64(b))


@njit(cache=True)
def sub_q31(a, b):
    """Saturating Q31 subtraction ``a - b``, bit-exact with ``arm_sub_q31``.

    Scaling and overflow
    --------------------
    Inputs Q31; difference in int64, output Q31 saturated.  No rounding.
    """
    return sat32(np.int64(a) - np.int64(b))


@njit(cache=True)
def neg_q31(a):
    """Saturating Q31 negation, bit-exact with ``arm_negate_q31``.

    Scaling and overflow
    --------------------
    Input Q31; output Q31.  ``-INT32_MIN`` saturates to ``INT32_MAX``;
    every other value is negated exactly.
    """
    return sat32(-np.int64(a))


@njit(cache=True)
def abs_q31(a):
    """Saturating Q31 absolute value, bit-exact with ``arm_abs_q31``.

    Scaling and overflow
    --------------------
    Input Q31; output Q31 in [0, 2^31 - 1].  ``abs(INT32_MIN)`` saturates to
    ``INT32_MAX``.
    """
    a = np.int64(a)
    if a < 0:
        return sat32(-a)
    return a


@njit(cache=True)
def mul_q15(a, b):
    """Q15 x Q15 -> Q15 multiply, bit-exact with ``arm_mult_q15``.

    Scaling and overflow
    --------------------
    Inputs Q15; 32-bit product (held in int64) shifted right by 15 with an
    arithmetic shift (floor), then saturated to Q15.  Only
    ``-1.0 * -1.0`` saturates (to 32767).
    """
    return sat16((np.int64(a) * np.int64(b)) >> 15)


@njit(cache=True)
def mul_q31(a, b):
    """Q31 x Q31 -> Q31 multiply, bit-exact with ``arm_mult_q31``.

    Scaling and overflow
    --------------------
    Inputs Q31; 64-bit product shifted right by 32 (floor), saturated to
    31 bits ([-2^30, 2^30 - 1]), then shifted left by one.  The result is
    always even (the LSB is lost: floor to 2 LSB).  Only ``-1.0 * -1.0``
    saturates (to 2^31 - 2).
    """
    p = (np.int64(a) * np.int64(b)) >> 32
    if p > (2**30 - 1):
        p = np.int64(2**30 - 1)
    elif p < -(2**30):
        p = np.int64(-(2**30))
    return p << 1


@njit(cache=True)
def rmul_q31(a, b):
    """Q31 x Q31 -> Q31 multiply with rounding and saturation.

    Scaling and overflow
    --------------------
    Inputs Q31; 64-bit product plus 2^30, shifted right by 31 (round half
    up, i.e. towards +inf on ties), saturated to Q31.  The sum
    ``a*b + 2^30`` is at most 2^62 + 2^30, well inside int64.  Only
    ``-1.0 * -1.0`` saturates.
    """
    return sat32((np.int64(a) * np.int64(b) + np.int64(2**30)) >> 31)


@njit(cache=True)
def shr_round(x, n):
    """Arithmetic right shift by ``n`` with round half up.

    Scaling and overflow
    --------------------
    Input any int64 value with ``|x| < 2^62``; ``n`` in 0..62.  Output
    ``floor((x + 2^(n-1)) / 2^n)`` (``x`` itself for ``n == 0``): rounds to
    nearest, ties towards +inf.  No saturation; the caller saturates if the
    result must fit a register.  ``n`` outside 0..62 raises ValueError
    (x86 would take the count modulo 64).
    """
    n = np.int64(n)
    if n < 0 or n > 62:
        raise ValueError("shr_round: shift count n must be in 0..62")
    x = np.int64(x)
    if n == 0:
        return x
    return (x + (np.int64(1) << (n - 1))) >> n


@njit(cache=True)
def shr_floor(x, n):
    """Arithmetic right shift by ``n`` (floor division by 2^n, as C's ``>>`` on
    two's-complement targets).

    Scaling and overflow
    --------------------
    Input any int64; ``n`` in 0..63, otherwise ValueError.  Rounds towards
    -inf (floor).  Cannot overflow.
    """
    n = np.int64(n)
    if n < 0 or n > 63:
        raise ValueError("shr_floor: shift count n must be in 0..63")
    return np.int64(x) >> n


@njit(cache=True)
def shl_sat32(x, n):
    """Saturating left shift of an int32-range value by ``n``.

    Scaling and overflow
    --------------------
    Input int32 range; ``n`` in 0..31, otherwise ValueError.  Output
    ``x * 2^n`` saturated to Q31 range.  The product is formed in int64
    (at most 2^62), so it is exact before saturation.
    """
    n = np.int64(n)
    if n < 0 or n > 31:
        raise ValueError("shl_sat32: shift count n must be in 0..31")
    return sat32(np.int64(x) << n)


@njit(cache=True)
def shl_sat16(x, n):
    """Saturating left shift of an int16-range value by ``n``.

    Scaling and overflow
    --------------------
    Input int16 range; ``n`` in 0..15, otherwise ValueError.  Output
    ``x * 2^n`` saturated to Q15 range.  Exact in int64 before saturation.
    """
    n = np.int64(n)
    if n < 0 or n > 15:
        raise ValueError("shl_sat16: shift count n must be in 0..15")
    return sat16(np.int64(x) << n)


@njit(cache=True)
def to_q15(x):
    """Float to Q15: round to nearest (ties towards +inf), then saturate.

    Scaling and overflow
    --------------------
    Input a float (1.0 = 2^15 LSB); output ``floor(x * 2^15 + 0.5)``
    saturated to [-32768, 32767].  ``x >= 1.0`` saturates to 32767.  NaN
    raises ValueError; +-inf saturate.
    """
    if math.isnan(x):
        raise ValueError("to_q15: input is NaN")
    # Compare in float before converting: floor(inf) has no integer value.
    y = x * 32768.0 + 0.5
    if y >= INT16_MAX:
        return np.int64(INT16_MAX)
    if y <= INT16_MIN:
        return np.int64(INT16_MIN)
    return np.int64(math.floor(y))


@njit(cache=True)
def to_q31(x):
    """Float to Q31: round to nearest (ties towards +inf), then saturate.

    Scaling and overflow
    --------------------
    Input a float (1.0 = 2^31 LSB); output ``floor(x * 2^31 + 0.5)``
    saturated to [-2^31, 2^31 - 1].  The comparison is done in float before
    the integer conversion, so large inputs cannot overflow int64.  NaN
    raises ValueError; +-inf saturate.  (Float64 has 53 bits, so inputs
    close to 1.0 are exact.)
    """
    if math.isnan(x):
        raise ValueError("to_q31: input is NaN")
    # Compare in float before converting: floor(inf) has no integer value.
    y = x * 2147483648.0 + 0.5
    if y >= INT32_MAX:
        return np.int64(INT32_MAX)
    if y <= INT32_MIN:
        return np.int64(INT32_MIN)
    return np.int64(math.floor(y))


@njit(cache=True)
def from_q15(x):
    """Q15 to float: ``x / 2^15``.

    Scaling and overflow
    --------------------
    Input Q15; output float64 in [-1, 1 - 2^-15].  Exact.
    """
    return np.float64(x) / 32768.0


@njit(cache=True)
def from_q31(x):
    """Q31 to float: ``x / 2^31``.

    Scaling and overflow
    --------------------
    Input Q31; output float64 in [-1, 1 - 2^-31].  Exact (31 bits < 53).
    """
    return np.float64(x) / 2147483648.0


@njit(cache=True)
def angle_diff(a, b):
    """Wrapped signed difference of two binary angles, ``a - b``.

    Scaling and overflow
    --------------------
    Inputs binary angles (int32 storage, 2^32 counts per turn, so 1 LSB =
    2*pi/2^32 rad); output the difference wrapped to [-2^31, 2^31 - 1],
    i.e. [-pi, pi) rad.  Wraps (by design: angles are modulo one turn).
    """
    return wrap32(np.int64(a) - np.int64(b))


@njit(cache=True)
def angle_add(a, b):
    """Wrapped sum of a binary angle and a binary-angle increment.

    Scaling and overflow
    --------------------
    Inputs binary angles (2^32 per turn); output wrapped to int32.  Wraps.
    """
    return wrap32(np.int64(a) + np.int64(b))


@njit(cache=True)
def rad_to_angle(x):
    """Radians to a binary angle (2^32 counts per turn), wrapped.

    Scaling and overflow
    --------------------
    Input float radians (any finite value); output
    ``round(x * 2^32 / (2*pi))`` wrapped to int32 (ties towards +inf).
    The angle is reduced modulo one turn in float before rounding, so large
    inputs do not overflow.  NaN raises ValueError.
    """
    if math.isnan(x) or math.isinf(x):
        raise ValueError("rad_to_angle: input is not finite")
    turns = x / (2.0 * math.pi)
    turns = turns - math.floor(turns)  # [0, 1)
    return wrap32(np.int64(math.floor(turns * 4294967296.0 + 0.5)))


@njit(cache=True)
def angle_to_rad(a):
    """Binary angle (2^32 per turn) to radians in [-pi, pi).

    Scaling and overflow
    --------------------
    Input int32 binary angle; output float64 ``a * 2*pi / 2^32``.  Exact
    up to float64 rounding of the product.
    """
    return np.float64(a) * (2.0 * math.pi / 4294967296.0)
