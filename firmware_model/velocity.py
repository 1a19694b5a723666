"""The velocity loop: PI on V_cmd - V_fb, current limit with anti-windup, and
disturbance decoupling (Figure 8).

``i_cmd = clamp(KVP * e + i_int - i_dec, +-i_lim)`` with ``e = V_cmd - V_O``
(``V_O`` is ``V_RD`` in traditional mode: the same register) and
``i_int += KVP * KVI * T * e``.  Anti-windup by conditional integration: the
integrator keeps its old value when the output is at the limit and the error
would drive it further; it is also clamped to +-i_lim on its own.
The loop runs every ``vel_div``-th ISR (``vel_phase`` counts; the gains KVI and the
decoupling filter are compiled for that period), as drives run their velocity loop at a
sub-multiple of the current loop; the current command holds in between.
Decoupling: ``i_dec = T_DO / K_T = a_dist_f / (K_T/J)_est`` in current units,
subtracted before the limit, where ``a_dist_f`` is ``a_dist`` through a
first-order low-pass (``firmware.decoupling_filter_hz``, forward Euler,
``a_dist_f += alpha (a_dist - a_dist_f)``, ``alpha = 1 - exp(-2 pi f_c T)``).
"""

import numpy as np
from numba import njit

from firmware_model.gains import gain
from firmware_model.qmath import sat32


@njit(cache=True)
def velocity_loop(s, p):
    """One step of the velocity PI; writes ``v_err``, ``i_p``, ``i_int``, ``i_dec``,
    ``i_cmd`` and counts ``sat_cur``.

    Scaling and overflow
    --------------------
    ``v_cmd`` and ``v_o`` vel Q16 (int64, +-2^46): difference exact in int64,
    then ``>> 16`` (floor) and saturated to int32: ``v_err`` in angle LSB
    per ISR.  ``i_p = gain(v_err, kvp)`` (round half up) saturated to int32,
    Q15 current.  ``i_int`` Q31 current (Q15 with 16 more fractional bits,
    int64): ``i_int += gain(v_err, kvi)`` (round half up), clamped to
    ``+-i_lim << 16``, and kept at its old value (conditional integration)
    when the output is beyond ``+-i_lim`` and ``v_err`` drives it further.
    ``i_dec = gain(sat32(a_dist_f >> 8), kdec)`` (floor shift, then round half
    up), saturated to int32, Q15.  ``i_cmd`` Q15 clamped to ``+-i_lim``; the
    integrator's contribution is ``i_int >> 16`` (floor).  Filter:
    ``(a_dist - a_dist_f) >> 8`` (floor) saturated to int32 (Q8 acc), times
    ``alpha * 2^8`` (round half up) back in Q16, added to ``a_dist_f`` (int64;
    bounded by the a_dist range).  ``sat_cur`` counts the ISRs at the limit,
    saturating at 2^31 - 1.
    """
    # The velocity loop runs every vel_div-th ISR (vel_phase 0); in between the current
    # command and every velocity-loop register hold their values.
    ph = np.int64(s.vel_phase)
    nxt = ph + 1
    if nxt >= np.int64(p.vel_div):
        nxt = np.int64(0)
    s.vel_phase = nxt
    if ph != 0:
        return
    e = sat32((np.int64(s.v_cmd) - np.int64(s.v_o)) >> 16)
    s.v_err = e
    i_p = sat32(gain(e, p.kvp_m, p.kvp_s))
    s.i_p = i_p
    if p.decoupling != 0:
        # first-order low-pass on T_DO (its K_P s part carries the angle noise)
        d = sat32((np.int64(s.a_dist) - np.int64(s.a_dist_f)) >> 8)
        s.a_dist_f = np.int64(s.a_dist_f) + gain(d, p.kdf_m, p.kdf_s)
        i_dec = sat32(gain(sat32(np.int64(s.a_dist_f) >> 8), p.kdec_m, p.kdec_s))
    else:
        i_dec = np.int64(0)
    s.i_dec = i_dec
    lim = np.int64(p.i_lim)
    ilim31 = lim << 16
    i_int_old = np.int64(s.i_int)
    i_int = i_int_old + gain(e, p.kvi_m, p.kvi_s)
    if i_int > ilim31:
        i_int = ilim31
    elif i_int < -ilim31:
        i_int = -ilim31
    u = i_p + (i_int >> 16) - i_dec
    if (u > lim and e > 0) or (u < -lim and e < 0):
        i_int = i_int_old  # conditional integration: do not wind up
        u = i_p + (i_int >> 16) - i_dec
    s.i_int = i_int
    if u > lim:
        u = lim
        s.sat_cur = sat32(np.int64(s.sat_cur) + 1)
    elif u < -lim:
        u = -lim
        s.sat_cur = sat32(np.int64(s.sat_cur) + 1)
    s.i_cmd = u
