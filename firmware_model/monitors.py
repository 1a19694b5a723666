"""Fault monitors with latched flags: signal amplitude and tracking error.

* ``FAULT_AMP_LOW``: ``sin^2 + cos^2 < amp2_low`` (loss of signal, broken wire).
* ``FAULT_AMP_HIGH``: ``sin^2 + cos^2 > amp2_high`` or an ADC sample at a rail
  (saturated input).
* ``FAULT_TRACKING``: ``|P_RES - P_RD| > track_lim`` (default 5 deg electrical).

Flags latch: the ISR sets them and never clears them (a reset does).  The
emulated firmware reports faults; it does not disable the current (a drive
would; the emulator lets users see what happens next).
"""

import numpy as np
from numba import njit

from firmware_model.registers import FAULT_AMP_HIGH, FAULT_AMP_LOW, FAULT_TRACKING


@njit(cache=True)
def monitor(s, p, clipped):
    """Update ``s.faults`` from ``amp2``, ``err`` and this ISR's clipped-sample count.

    Scaling and overflow
    --------------------
    ``amp2`` and thresholds Q31 of FS^2; ``err`` and ``track_lim`` angle LSB,
    ``|err|`` formed in int64 (so ``|INT32_MIN|`` is exact).  No arithmetic
    that can overflow; flags are OR-ed into an int32 bit field.
    """
    f = np.int64(s.faults)
    a2 = np.int64(s.amp2)
    if a2 < np.int64(p.amp2_low):
        f |= FAULT_AMP_LOW
    if a2 > np.int64(p.amp2_high) or clipped > 0:
        f |= FAULT_AMP_HIGH
    e = np.int64(s.err)
    if e < 0:
        e = -e
    if e > np.int64(p.track_lim):
        f |= FAULT_TRACKING
    s.faults = f
