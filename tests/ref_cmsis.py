"""Pure-Python big-int oracle for firmware_model.cmsis (slow, obviously correct).

Written directly from the C of CMSIS-DSP 1.16.2 (arm_atan2_q31.c, arm_atan2_q15.c,
arm_divide_q31.c, arm_divide_q15.c, none.h) with every C type emulated explicitly:
Python ints never overflow, so each place where the C would overflow a signed type
(undefined behaviour) is *asserted* not to happen instead of silently wrapped.
"""

from fractions import Fraction

I16_MIN, I16_MAX = -(2**15), 2**15 - 1
I32_MIN, I32_MAX = -(2**31), 2**31 - 1
I64_MIN, I64_MAX = -(2**63), 2**63 - 1

PIHALF_Q29, PI_Q29 = 0x3243F6A9, 0x6487ED51
PIHALF_Q13, PI_Q13 = 0x3244, 0x6488

# The C tables, as the 32-bit / 16-bit patterns written in the source.
_COEFS_Q31_HEX = [
    0x00000000,
    0x7FFFFFFE,
    0x000001B6,
    0xD555158E,
    0x00036463,
    0x1985F617,
    0x001992AE,
    0xEED53A7F,
    0xF8F15245,
    0x2215A3A4,
    0xE0FAB004,
    0x0CDD4825,
    0xFDDBC054,
]
_COEFS_Q15_HEX = [0x0000, 0x7FFF, 0xFFFF, 0xD567, 0xFF70, 0x1BAD, 0xFD58, 0xE9A9, 0x1129, 0xFBDB]

# pi to 80 digits, for the exact converter references.
PI = Fraction(
    "3.1415926535897932384626433832795028841971693993751058209749445923078164062862089986"
)


def cast(v, bits):
    """C conversion to a signed ``bits``-bit type (modulo, as GCC defines it)."""
    m = 1 << bits
    return ((v + (m >> 1)) % m) - (m >> 1)


COEFS_Q31 = [cast(c, 32) for c in _COEFS_Q31_HEX]
COEFS_Q15 = [cast(c, 16) for c in _COEFS_Q15_HEX]


def chk(v, lo, hi, what):
    """Assert a signed C result is representable (no undefined overflow)."""
    assert lo <= v <= hi, f"C signed overflow in {what}: {v}"
    return v


def ssat(v, bits):
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return max(lo, min(hi, v))


def clz32(v):
    v &= 0xFFFFFFFF
    return 32 - v.bit_length()


def c_div(a, b):
    """C integer division: truncates toward zero."""
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


def asr(v, n):
    """Arithmetic shift right (what GCC does for signed >>): floor."""
    return v >> n


def neg_sat(v, bits):
    """``__QSUB(0, v)`` / ``__QSUB16(0, v)``: saturating negation."""
    return ssat(-v, bits)


def arm_divide_q31(num, den):
    sign = (num < 0) != (den < 0)
    if den == 0:
        return (I32_MIN if sign else I32_MAX), 0
    num = ssat(abs(num), 32)  # arm_abs_q31
    den = ssat(abs(den), 32)
    temp = chk(c_div(chk(num << 31, I64_MIN, I64_MAX, "num<<31"), den), I64_MIN, I64_MAX, "div")
    s = 32 - clz32(cast(asr(temp, 31), 64) & 0xFFFFFFFF)  # (uint32_t)(temp >> 31)
    s = cast(s, 16)
    shift = 0
    if s > 0:
        shift = s
        temp = asr(temp, s)
    if sign:
        temp = -temp
    return cast(temp, 32), shift


def arm_divide_q15(num, den):
    sign = (num < 0) != (den < 0)
    if den == 0:
        return (I16_MIN if sign else I16_MAX), 0
    num = ssat(abs(num), 16)  # arm_abs_q15
    den = ssat(abs(den), 16)
    temp = chk(c_div(chk(num << 15, I32_MIN, I32_MAX, "num<<15"), den), I32_MIN, I32_MAX, "div")
    s = cast(17 - clz32(temp), 16)
    shift = 0
    if s > 0:
        shift = s
        temp = asr(temp, s)
    if sign:
        temp = -temp
    return cast(temp, 16), shift


def atan_limited_q31(x):
    res = COEFS_Q31[-1]
    for i in range(1, len(COEFS_Q31)):
        res = asr(chk(x * res, I64_MIN, I64_MAX, "q63 x*res"), 31)
        res = chk(res + COEFS_Q31[-1 - i], I64_MIN, I64_MAX, "q63 res+c")
    return ssat(asr(res, 2), 32)  # clip_q63_to_q31


def atan_limited_q15(x):
    res = COEFS_Q15[-1]
    for i in range(1, len(COEFS_Q15)):
        res = asr(chk(x * res, I32_MIN, I32_MAX, "q31 x*res"), 15)
        res = chk(res + COEFS_Q15[-1 - i], I32_MIN, I32_MAX, "q31 res+c")
    return cast(ssat(asr(res, 2), 16), 16)


def _renorm(ratio, shift, bits):
    if shift >= 0:
        return ssat(ratio << shift, bits)
    return asr(ratio, -shift)


def atan_q31(y, x):
    sign = 0
    if y < 0:
        y = neg_sat(y, 32)
        sign = 1 - sign
    if x < 0:
        sign = 1 - sign
        x = neg_sat(x, 32)
    if y > x:
        ratio, shift = arm_divide_q31(x, y)
        res = chk(PIHALF_Q29 - atan_limited_q31(_renorm(ratio, shift, 32)), I32_MIN, I32_MAX, "-")
    else:
        ratio, shift = arm_divide_q31(y, x)
        res = atan_limited_q31(_renorm(ratio, shift, 32))
    if sign:
        res = neg_sat(res, 32)
    return res


def atan_q15(y, x):
    sign = 0
    if y < 0:
        y = neg_sat(y, 16)
        sign = 1 - sign
    if x < 0:
        sign = 1 - sign
        x = neg_sat(x, 16)
    if y > x:
        ratio, shift = arm_divide_q15(x, y)
        res = cast(PIHALF_Q13 - atan_limited_q15(_renorm(ratio, shift, 16)), 16)
    else:
        ratio, shift = arm_divide_q15(y, x)
        res = atan_limited_q15(_renorm(ratio, shift, 16))
    if sign:
        res = neg_sat(res, 16)
    return res


def atan2_q31(y, x):
    """Oracle for arm_atan2_q31; (0, 0) -> 0 (CMSIS: undefined)."""
    assert I32_MIN <= y <= I32_MAX and I32_MIN <= x <= I32_MAX
    if x > 0:
        return atan_q31(y, x)
    if x < 0:
        if y > 0:
            return chk(atan_q31(y, x) + PI_Q29, I32_MIN, I32_MAX, "+pi")
        if y < 0:
            return chk(atan_q31(y, x) - PI_Q29, I32_MIN, I32_MAX, "-pi")
        return PI_Q29
    if y > 0:
        return PIHALF_Q29
    if y < 0:
        return -PIHALF_Q29
    return 0


def atan2_q15(y, x):
    """Oracle for arm_atan2_q15; (0, 0) -> 0 (CMSIS: undefined)."""
    assert I16_MIN <= y <= I16_MAX and I16_MIN <= x <= I16_MAX
    if x > 0:
        return atan_q15(y, x)
    if x < 0:
        if y > 0:
            return cast(atan_q15(y, x) + PI_Q13, 16)
        if y < 0:
            return cast(atan_q15(y, x) - PI_Q13, 16)
        return PI_Q13
    if y > 0:
        return PIHALF_Q13
    if y < 0:
        return -PIHALF_Q13
    return 0


def exact_angle(v, frac_bits):
    """Exact binary angle (2^32 per turn) of ``v * 2^-frac_bits`` rad, as a Fraction
    (unwrapped; pi taken to 80 digits, far below any tolerance used)."""
    return Fraction(v * 2**32, 2**frac_bits) / (2 * PI)


def angle_error(got, v, frac_bits):
    """``got - exact`` reduced modulo 2^32 into [-2^31, 2^31), in LSB, as a Fraction."""
    d = Fraction(got) - exact_angle(v, frac_bits)
    turns = (d + 2**31) // 2**32
    return d - turns * 2**32
