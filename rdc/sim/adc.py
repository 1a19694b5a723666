"""The ADC: bipolar voltage to unsigned offset-binary code, rounding to nearest, clipping.

Transfer function for ``bits`` in 8..16 and input range ``[-full_scale_v, +full_scale_v]``::

    LSB  = 2 * full_scale_v / 2^bits                       [V]
    mid  = 2^(bits - 1)                                     (the code of 0 V)
    code = clip(floor(v / LSB + 1/2) + mid, 0, 2^bits - 1)

Code ``k`` stands for ``(k - mid) * LSB`` volts, so code 0 is ``-full_scale_v`` and the top code
``2^bits - 1`` is ``+full_scale_v - LSB``.  Rounding is to nearest, ties upward (floor of
``x + 1/2``; the same in the jitted kernel and its ``.py_func``).  For
``-full_scale_v - LSB/2 <= v < full_scale_v - LSB/2`` the round trip
``adc_code_to_volts(adc_code(v))`` is within ``LSB/2`` of ``v``; above, the code saturates at the
top code, below at 0.  ``adc_clipped`` flags inputs outside the input range
``[-full_scale_v, +full_scale_v]``, i.e. an overdriven converter, for the caller to count.

The kernels do not validate their arguments (they run inside the closed loop); call
``check_adc(bits, full_scale_v)`` once when the configuration is built.
"""

import math

import numpy as np
from numba import njit

ADC_MIN_BITS = 8
ADC_MAX_BITS = 16


def check_adc(bits, full_scale_v):
    """Validate an ADC configuration.

    Parameters
    ----------
    bits : int in [8, 16]
        Resolution [bit].
    full_scale_v : float > 0
        Half the bipolar input span [V]: the range is ``[-full_scale_v, +full_scale_v]``.

    Returns
    -------
    (bits, full_scale_v) : (int, float)

    Raises
    ------
    ValueError
        Naming the argument, its value and the allowed range.
    """
    if (
        isinstance(bits, bool)
        or not isinstance(bits, int | np.integer)
        or not ADC_MIN_BITS <= bits <= ADC_MAX_BITS
    ):
        raise ValueError(
            f"bits = {bits!r} is out of range; allowed: integer {ADC_MIN_BITS}..{ADC_MAX_BITS}"
        )
    try:
        fs = float(full_scale_v)
    except (TypeError, ValueError):
        raise ValueError(
            f"full_scale_v = {full_scale_v!r} is not a number; allowed: finite, > 0 V"
        ) from None
    if not (math.isfinite(fs) and fs > 0.0):
        raise ValueError(f"full_scale_v = {full_scale_v!r} is out of range; allowed: finite, > 0 V")
    return int(bits), fs


@njit(cache=True)
def adc_lsb(bits, full_scale_v):
    """One LSB ``2 * full_scale_v / 2^bits`` [V] (exact: a power-of-two division).

    Parameters
    ----------
    bits : int in 8..16
        ADC resolution [bit].
    full_scale_v : float > 0
        Bipolar input range [V].
    """
    return 2.0 * full_scale_v / float(np.int64(1) << np.int64(bits))


@njit(cache=True)
def adc_code(v, bits, full_scale_v):
    """Convert a voltage to the ADC's unsigned code.

    Parameters
    ----------
    v : float
        Input [V].  NaN converts to the mid-scale code.
    bits : int in [8, 16]
    full_scale_v : float > 0
        [V]

    Returns
    -------
    int64
        Code in ``[0, 2^bits - 1]``, mid-scale ``2^(bits-1)`` at 0 V.

    Scaling and overflow
    --------------------
    Input float64 volts; output unsigned offset binary, ``bits`` wide, 1 LSB =
    ``2 * full_scale_v / 2^bits`` V, held in int64.  Rounds to nearest (ties up, floor of
    ``v/LSB + 1/2``).  Saturates at 0 and ``2^bits - 1`` (the clamp is done in floating point,
    before the conversion to integer, so any input, even infinite, is safe).
    """
    b = np.int64(bits)
    mid = np.int64(1) << (b - np.int64(1))
    q = np.floor(v / adc_lsb(bits, full_scale_v) + 0.5)  # float floor: no int overflow
    if q != q:
        q = 0.0
    hi = float(mid - np.int64(1))
    lo = -float(mid)
    if q > hi:
        q = hi
    elif q < lo:
        q = lo
    return np.int64(q) + mid


@njit(cache=True)
def adc_code_to_volts(code, bits, full_scale_v):
    """Voltage [V] that a code stands for: ``(code - 2^(bits-1)) * LSB``.

    Scaling and overflow
    --------------------
    Input an unsigned ``bits``-wide code (int); output float64 volts, exact (a small integer
    times a power-of-two fraction of ``full_scale_v``).  No rounding, no saturation.

    Parameters
    ----------
    code : int
        An unsigned ``bits``-wide code.
    bits : int in 8..16
        ADC resolution [bit].
    full_scale_v : float > 0
        Bipolar input range [V].
    """
    mid = np.int64(1) << (np.int64(bits) - np.int64(1))
    return float(np.int64(code) - mid) * adc_lsb(bits, full_scale_v)


@njit(cache=True)
def adc_clipped(v, full_scale_v):
    """True when ``v`` lies outside the input range ``[-full_scale_v, +full_scale_v]`` [V].

    Such an input saturates the code; NaN counts as clipped.

    Parameters
    ----------
    v : float
        The input [V].
    full_scale_v : float > 0
        Bipolar input range [V].
    """
    return not (-full_scale_v <= v <= full_scale_v)
