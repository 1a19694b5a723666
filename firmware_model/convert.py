"""SI quantities to the firmware's input registers: the one place each is rounded and clamped.

The closed loop (``rdc.sim.timeline``), ``params.velocity_to_reg`` and the tests all convert
through these functions, so a velocity command or a current feedback gets the same
register value whichever path produced it.  (The ISR saturates both inputs again on
entry, ``isr.isr``: that is the firmware's own defence against any integer a caller
passes, part of the bit-exact model, not a conversion.)
"""

from numba import njit

from firmware_model.registers import VEL_LIMIT

I_FB_MIN = -32768
I_FB_MAX = 32767


@njit(cache=True)
def velocity_reg(omega_rad_s, vel_rad_s_per_lsb):
    """Mechanical speed [rad/s] to the vel Q16 velocity command (int64).

    Scaling and overflow
    --------------------
    Input ``omega_rad_s`` float [rad/s] (mechanical); ``vel_rad_s_per_lsb`` the vel Q16
    scale (``register_scales(cfg)["vel_rad_s"]``, > 0).  Output ``round(omega / scale)``
    (round half to even) saturated to ``[-VEL_LIMIT, VEL_LIMIT]`` = +-2^46, the range
    ``isr`` accepts for ``v_cmd``.  The quotient is clamped before rounding, which gives
    the same integer as rounding first for every finite input and never converts a float
    beyond the int64 range.  Nothing wraps.  The caller passes a finite speed (a NaN
    gives an unspecified value in range).
    """
    v = omega_rad_s / vel_rad_s_per_lsb
    v = max(-float(VEL_LIMIT), min(float(VEL_LIMIT), v))
    return round(v)


@njit(cache=True)
def current_reg(i_a, cur_a_per_lsb):
    """Current [A] to the Q15 current feedback ``i_fb`` (int64 in [-32768, 32767]).

    Scaling and overflow
    --------------------
    Input ``i_a`` float [A]; ``cur_a_per_lsb`` the Q15 scale (``I_FS / 2^15``, > 0).
    Output ``round(i / scale)`` (round half to even) saturated to the int16 range
    [-32768, 32767] of the current ADC; +-full scale and beyond saturate.  Clamped before
    rounding (the same integer as rounding first for every finite input, and no float
    beyond the int64 range is converted).  A NaN gives an unspecified value in range.
    """
    v = i_a / cur_a_per_lsb
    v = max(float(I_FB_MIN), min(float(I_FB_MAX), v))
    return round(v)
