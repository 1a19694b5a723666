"""Pure-Python big-int oracles for firmware_model.qmath (slow, obviously correct)."""

I16_MIN, I16_MAX = -(2**15), 2**15 - 1
I32_MIN, I32_MAX = -(2**31), 2**31 - 1


def clamp(x, lo, hi):
    return max(lo, min(hi, x))


def sat16(x):
    return clamp(int(x), I16_MIN, I16_MAX)


def sat32(x):
    return clamp(int(x), I32_MIN, I32_MAX)


def wrap32(x):
    return ((int(x) + 2**31) % 2**32) - 2**31


def add_q15(a, b):
    return sat16(a + b)


def sub_q15(a, b):
    return sat16(a - b)


def add_q31(a, b):
    return sat32(a + b)


def sub_q31(a, b):
    return sat32(a - b)


def neg_q31(a):
    return sat32(-a)


def abs_q31(a):
    return sat32(abs(a))


def mul_q15(a, b):
    # Python's >> on ints is floor division by a power of two.
    return sat16((a * b) >> 15)


def mul_q31(a, b):
    return clamp((a * b) >> 32, -(2**30), 2**30 - 1) * 2


def rmul_q31(a, b):
    return sat32((a * b + 2**30) >> 31)


def shr_round(x, n):
    if n == 0:
        return x
    # floor((x + 2^(n-1)) / 2^n) with exact rational arithmetic
    import math
    from fractions import Fraction

    return math.floor(Fraction(x, 2**n) + Fraction(1, 2))


def shr_floor(x, n):
    import math
    from fractions import Fraction

    return math.floor(Fraction(x, 2**n))


def shl_sat32(x, n):
    return sat32(x * 2**n)


def shl_sat16(x, n):
    return sat16(x * 2**n)


def to_q(x, frac_bits, lo, hi):
    import math
    from fractions import Fraction

    if math.isinf(x):
        return hi if x > 0 else lo
    return clamp(math.floor(Fraction(x) * 2**frac_bits + Fraction(1, 2)), lo, hi)


def angle_diff(a, b):
    return wrap32(a - b)
