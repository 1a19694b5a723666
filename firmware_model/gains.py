"""Gains as mantissa and shift: the one multiply every firmware gain goes through.

A real gain ``g`` (input integer units to output integer units) is stored as
an int32 mantissa ``m`` and a right shift ``s`` with ``g ~= m * 2^-s``.  The
parameter compiler picks the largest ``s`` (at most 62) that keeps
``|m| < 2^31``, so the mantissa has 31 significant bits whenever the gain
allows it.
"""

import math

import numpy as np
from numba import njit

MANTISSA_MAX = 2**31 - 1
SHIFT_MAX = 62
# A mantissa below this has lost more than 1/128 (0.8 %) of relative precision:
# the compiler refuses such a gain instead of silently running a different loop.
MANTISSA_MIN = 128


@njit(cache=True)
def gain(x, m, s):
    """Apply a mantissa/shift gain: ``round(x * m / 2^s)``.

    Scaling and overflow
    --------------------
    ``x`` int32 range (any Q format), ``m`` int32 range, ``s`` in 0..62.  The
    product ``x * m`` is exact in int64 (``|x*m| <= 2^62``); adding the
    rounding constant ``2^(s-1) <= 2^61`` stays below 2^63.  Output int64
    ``floor((x*m + 2^(s-1)) / 2^s)``: round half up; ``|out| <= 2^62``.
    No saturation: the caller saturates to its register's range.
    """
    p = np.int64(x) * np.int64(m)
    if s == 0:
        return p
    return (p + (np.int64(1) << (s - 1))) >> s


class GainError(ValueError):
    """A gain the firmware cannot represent.

    ``field`` names the setting, ``value`` its value, ``allowed`` the range
    that can be represented (in the setting's own unit).
    """

    def __init__(self, field, value, allowed):
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field} = {value!r}: cannot be represented by the firmware; {allowed}")


def quantize_gain(g, field, value, per_unit, unit):
    """Mantissa and shift for a real gain ``g`` (integer units in to out).

    Parameters
    ----------
    g : float
        The gain in integer units (register LSB out per register LSB in), any sign.
    field, value : str, float
        The setting's name and value in SI, for the error message.
    per_unit : float > 0
        ``g / value``: integer-units gain per SI unit, to state the
        representable range in SI.
    unit : str
        The SI unit of the setting, e.g. ``"[1/s]"``.

    Returns
    -------
    (m, s, g_q) : int, int, float
        Mantissa, shift and the quantised gain ``m * 2^-s`` in integer units.

    Raises
    ------
    GainError
        ``g`` is not finite, ``|g| > 2^31 - 1``, ``|g| < 128 * 2^-62`` (or the mantissa
        would fall below ``MANTISSA_MIN``), or ``g`` is 0.0 for a nonzero ``value``.

    Scaling and overflow
    --------------------
    Input ``g`` float64 (integer units in to integer units out); ``per_unit`` only
    scales the range in the error message.  Shift ``s = min(62, floor(log2((2^31 - 1) /
    |g|)))``, lowered by one if the mantissa then rounds above 2^31 - 1 (``log2``
    rounding at a power of two); ``s`` in 0..62.  Mantissa ``m = round(|g| * 2^s)`` with
    Python's ``round`` (round half to even; the product is exact in float64, as the scaling
    is by a power of two), then given the sign of ``g``: ``|m|`` in 128..2^31 - 1 (about
    2^30..2^31 - 1, 31 significant bits, whenever ``s < 62``), ``m`` never ``INT32_MIN``;
    ``g = 0.0`` with a zero ``value`` gives ``(0, 0, 0.0)``.  ``g_q = m * 2^-s`` is exact
    in float64; ``|g_q - g| <= 2^-(s+1)``.  Nothing saturates or wraps: a gain outside
    the representable range raises GainError.
    """
    lo = MANTISSA_MIN * 2.0**-SHIFT_MAX / per_unit
    hi = MANTISSA_MAX / per_unit
    allowed = f"within the representable range {lo:.4g}..{hi:.4g} {unit}"
    if not math.isfinite(g):
        raise GainError(field, value, allowed)
    if g == 0.0:
        if value:  # a nonzero setting whose integer-unit gain underflowed to 0.0
            raise GainError(field, value, allowed)
        return 0, 0, 0.0
    mag = abs(g)
    if mag < MANTISSA_MIN * 2.0**-SHIFT_MAX:  # also keeps log2 below finite for subnormals
        raise GainError(field, value, allowed)
    if mag > MANTISSA_MAX:
        raise GainError(field, value, allowed)
    s = min(SHIFT_MAX, math.floor(math.log2(MANTISSA_MAX / mag)))
    m = round(mag * 2.0**s)
    if m > MANTISSA_MAX:  # log2 rounding at the boundary
        s -= 1
        m = round(mag * 2.0**s)
    if m < MANTISSA_MIN:
        raise GainError(field, value, allowed)
    m = m if g > 0 else -m
    return int(m), int(s), m * 2.0**-s
