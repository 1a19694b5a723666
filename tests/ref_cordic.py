"""Pure-Python big-int oracles for firmware_model.cordic and firmware_model.trig.

Slow and obviously correct: Python ints never overflow, ``//`` and ``>>`` on
them floor, and the constants (pi, atan(2^-i), the sine table, 1/K_n) are
computed here from series in 256-bit fixed point, independently of the float
expressions the firmware modules use to build their tables.
"""

import math

W = 256  # fraction bits of the exact fixed-point constants below
I32_MIN, I32_MAX = -(2**31), 2**31 - 1
I16_MIN, I16_MAX = -(2**15), 2**15 - 1


def sat(v, lo, hi):
    return max(lo, min(hi, v))


def wrap32(v):
    return ((v + 2**31) % 2**32) - 2**31


def round_div(num, den):
    """round(num / den), ties towards +inf, for den > 0 (exact)."""
    return (2 * num + den) // (2 * den)


def _atan_inv_fixed(m, w):
    """atan(1/m) * 2^w (error a few units of 2^-w), integer m >= 2, by its series."""
    total = 0
    power = (1 << w) // m  # (1/m)^(2k+1) * 2^w
    k = 0
    m2 = m * m
    while power:
        term = power // (2 * k + 1)
        total += -term if k % 2 else term
        power //= m2
        k += 1
    return total


def pi_fixed(w=W):
    """pi * 2^w by Machin's formula pi/4 = 4 atan(1/5) - atan(1/239), with 16 guard bits."""
    g = w + 16
    return (4 * (4 * _atan_inv_fixed(5, g) - _atan_inv_fixed(239, g))) >> 16


def atan_pow2_fixed(i, w=W):
    """atan(2^-i) * 2^w."""
    if i == 0:
        return pi_fixed(w) // 4
    g = w + 16
    return _atan_inv_fixed(2**i, g) >> 16


def atan_table(n=30):
    """[round(atan(2^-i) * 2^32 / (2 pi)) for i < n], exactly."""
    p = pi_fixed()
    return [round_div(atan_pow2_fixed(i) * 2**31, p) for i in range(n)]


def sin_fixed(x, w=W):
    """sin(x / 2^w) * 2^w for a fixed-point x (|x| up to ~8), Taylor series, 32 guard bits."""
    g = w + 32
    x = x << 32
    one = 1 << g
    term = x
    total = 0
    j = 1
    while term:
        total += term
        # next term: -term * x^2 / ((j + 1)(j + 2))
        term = -((term * x) >> g) * x // one // ((j + 1) * (j + 2))
        j += 2
    return total >> 32


def sin_table(bits=10):
    """[round(sin((k + 1/2) * 2 pi / 2^bits) * 2^31)], exactly."""
    n = 1 << bits
    p = pi_fixed()
    out = []
    for k in range(n):
        x = (2 * k + 1) * p // n  # (k + 1/2) * 2 pi / n, fixed point
        out.append((sin_fixed(x) * 2**31 + 2 ** (W - 1)) >> W)
    return out


def pi_q29():
    return round_div(pi_fixed() * 2**29, 2**W)


def inv_gain_q31(n):
    """round(2^31 / K_n), K_n = prod_{i<n} sqrt(1 + 4^-i), via a fixed-point square root."""
    # K_n^2 = prod (4^i + 1) / 4^i; 1/K_n = sqrt(prod 4^i / (4^i + 1)).
    num = 1
    den = 1
    for i in range(n):
        num *= 4**i
        den *= 4**i + 1
    # isqrt(floor(2^(2W) * num / den)) = floor(2^W / K_n); then round to Q31.
    inv = math.isqrt((num << (2 * W)) // den)
    return (inv * 2**31 + 2 ** (W - 1)) >> W


def gain(n):
    """K_n as a float (only for bounds in the tests)."""
    k = 1.0
    for i in range(n):
        k *= math.sqrt(1.0 + 4.0**-i)
    return k


_ATAN = atan_table()


def atan2_cordic(y, x, iterations):
    """Oracle of firmware_model.cordic.atan2_cordic: (angle, magnitude), step by step."""
    y = int(y)
    x = int(x)
    n = int(iterations)
    if not 1 <= n <= 30:
        raise ValueError(f"iterations must be in 1..30, got {n}")
    assert I32_MIN <= y <= I32_MAX and I32_MIN <= x <= I32_MAX
    if x == 0 and y == 0:
        return 0, 0
    # 1. Into the right half plane by a quarter-turn multiple (multiply by -i or +i).
    if x >= 0:
        z = 0
    elif y >= 0:  # (x + iy) * (-i) = y - ix
        x, y, z = y, -x, 2**30
    else:  # (x + iy) * (+i) = -y + ix
        x, y, z = -y, x, -(2**30)
    assert x >= 0 and max(x, abs(y)) <= 2**31
    # 2. Normalise: the largest s with max(|x|, |y|) * 2^s <= 2^31.
    m = max(x, abs(y))
    s = 31 - (m - 1).bit_length()
    assert m * 2**s <= 2**31 and (s == 31 or m * 2 ** (s + 1) > 2**31)
    x *= 2**s
    y *= 2**s
    # 3. Micro-rotations; floor division by 2^i is the arithmetic shift.
    for i in range(n):
        if y >= 0:
            x, y, z = x + y // 2**i, y - x // 2**i, z + _ATAN[i]
        else:
            x, y, z = x - y // 2**i, y + x // 2**i, z - _ATAN[i]
        assert abs(x) < 2**33 and abs(y) < 2**33
    # 4. Wrap the angle; de-normalise the magnitude, rounding half up.
    mag = x if s == 0 else (x + 2 ** (s - 1)) // 2**s
    return wrap32(z), mag


def normalise_shift(y, x):
    """The normalisation shift s the algorithm uses for (y, x) != (0, 0)."""
    m = max(abs(int(y)), abs(int(x)))
    return 31 - (m - 1).bit_length()


_SIN = sin_table()
_PI_Q29 = pi_q29()
_ONE_SIXTH_Q32 = round_div(2**32, 6)


def sin_cos_q31(angle):
    """Oracle of firmware_model.trig.sin_cos_q31, step by step."""
    u = int(angle) % 2**32
    k = u // 2**22
    r = u % 2**22 - 2**21
    s_k = _SIN[k]
    c_k = _SIN[(k + 256) % 1024]
    sd0 = (r * _PI_Q29) // 2**21
    d2 = (sd0 * sd0) // 2**39
    d3 = (d2 * sd0) // 2**39
    sd = sd0 - (d3 * _ONE_SIXTH_Q32) // 2**32
    cm = (sd0 * sd0) // 2**31
    corr_s = c_k * sd - (s_k * cm) // 2**9
    corr_c = -(s_k * sd) - (c_k * cm) // 2**9
    s = sat(s_k + (corr_s + 2**38) // 2**39, I32_MIN, I32_MAX)
    c = sat(c_k + (corr_c + 2**38) // 2**39, I32_MIN, I32_MAX)
    return s, c


def sin_cos_q15(angle):
    """Oracle of firmware_model.trig.sin_cos_q15."""
    s, c = sin_cos_q31(angle)
    return sat((s + 2**15) // 2**16, I16_MIN, I16_MAX), sat((c + 2**15) // 2**16, I16_MIN, I16_MAX)
