"""One firmware ISR: the stages in order.

1. ``demod.demodulate``: this ISR's ADC samples -> ``sin_res``, ``cos_res``.
2. ``tracking.measure_angle``: atan2 -> ``pres`` (electrical), ``amp2``.
3. ``tracking.tracking_error``: ``err`` = wrapped ``P_RES - P_RD`` or the cross product.
4. ``tracking.rdc_update``: traditional RDC or observer -> ``v_o``, ``a_o``,
   ``a_dist``, next ``prd``, ``p_mech``.
5. ``velocity.velocity_loop``: ``v_cmd - v_o`` -> ``i_cmd``.
6. ``monitors.monitor``: latched fault flags.

Inputs per ISR: ``adc_sin[N]``, ``adc_cos[N]`` (unsigned ADC codes), ``i_fb``
(Q15 current feedback), ``v_cmd`` (vel Q16).  ``tables`` is the tuple made
by ``params.compile_params``.
"""

import numpy as np
from numba import njit

from firmware_model.demod import demodulate
from firmware_model.monitors import monitor
from firmware_model.registers import VEL_LIMIT
from firmware_model.tracking import measure_angle, rdc_update, tracking_error
from firmware_model.velocity import velocity_loop


@njit(cache=True)
def isr(s, p, adc_sin, adc_cos, i_fb, v_cmd, tables):
    """Run one ISR on state record ``s`` with parameter record ``p``.

    Scaling and overflow
    --------------------
    See the stage functions; every register keeps the width, format and
    range of ``firmware_model.registers``.  ``i_fb`` is saturated to Q15 and
    ``v_cmd`` clamped to +-VEL_LIMIT on entry.
    """
    ref, atan_table, sin_table, coefs_q31, coefs_q15 = tables
    s.i_fb = max(-32768, min(32767, np.int64(i_fb)))
    v = np.int64(v_cmd)
    s.v_cmd = max(-VEL_LIMIT, min(VEL_LIMIT, v))
    clipped = demodulate(s, p, adc_sin, adc_cos, ref)
    measure_angle(s, p, atan_table, coefs_q31, coefs_q15)
    tracking_error(s, p, sin_table)
    rdc_update(s, p)
    velocity_loop(s, p)
    monitor(s, p, clipped)
    # isr_count wraps at 2^63 (two's complement, 18 million years at 16 kHz); the C twin
    # wraps it explicitly in unsigned arithmetic.
    s.isr_count = np.int64(s.isr_count) + 1
    ph = np.int64(s.phase) + 1
    if ph >= p.n_phases:
        ph = 0
    s.phase = ph
