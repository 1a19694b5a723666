"""Register scale factors: register LSB to SI, and SI speed to the velocity register.

``register_scales`` gives the factor from one LSB of each state register to SI (the
traces, the reports); ``velocity_to_reg`` the inverse for the velocity command.  The gain
registers' scales are the compiler's (:mod:`firmware_model.params`).
"""

import math

from firmware_model.convert import velocity_reg

TWO_PI = 2.0 * math.pi

__all__ = ["register_scales", "velocity_to_reg"]


def register_scales(cfg):
    """Factors from register LSB to SI (mechanical where it says so).

    ``angle_rad_elec`` per LSB of an electrical angle register (``pres``, ``prd``,
    ``err``: 2^32 LSB per electrical turn); ``angle_rad_mech`` per LSB of the
    mechanical angle register ``p_mech`` (2^32 LSB per mechanical turn: the firmware
    has already divided by the pole pairs, so the factor is the same, not a further
    ``/ pp``); ``vel_rad_s`` per vel Q16 LSB (electrical LSB per ISR, given as
    mechanical rad/s); ``acc_rad_s2`` per acc Q16 LSB (mechanical); ``cur_a`` per
    Q15 current LSB; ``td_nm`` per acc Q16 LSB of ``a_dist`` (J_est times the
    mechanical acceleration).

    Parameters
    ----------
    cfg : firmware_model.params.FirmwareConfig
        Reads ``isr_hz`` [Hz], ``pole_pairs``, ``current_scale_a`` [A], ``kt_nm_per_a``
        [Nm/A] and ``kt_over_j_est`` [rad/s^2 per A].

    Returns
    -------
    dict of str to float
        SI units per register LSB, keyed as above.
    """
    angle = TWO_PI / 2.0**32
    pp = cfg.pole_pairs
    vel = angle * cfg.isr_hz * 2.0**-16 / pp
    acc = angle * cfg.isr_hz**2 * 2.0**-16 / pp
    j_est = cfg.kt_nm_per_a / cfg.kt_over_j_est
    return {
        "angle_rad_elec": angle,
        "angle_rad_mech": angle,
        "vel_rad_s": vel,
        "acc_rad_s2": acc,
        "cur_a": cfg.current_scale_a / 2.0**15,
        "td_nm": acc * j_est,
    }


def velocity_to_reg(omega_rad_s, cfg):
    """Mechanical speed [rad/s] to the vel Q16 register value (int, rounded, clamped).

    Parameters
    ----------
    omega_rad_s : float, finite
        Mechanical speed [rad/s].
    cfg : firmware_model.params.FirmwareConfig
        As :func:`register_scales`.

    Scaling and overflow
    --------------------
    Input ``omega_rad_s`` float [rad/s] (mechanical).  Output a Python int in vel Q16
    (electrical angle LSB per ISR, 16 fractional bits, ``register_scales(cfg)["vel_rad_s"]``
    rad/s per LSB): ``round(omega / vel_rad_s)`` with Python's ``round`` (round half to
    even), then clamped (saturated) to ``[-VEL_LIMIT, VEL_LIMIT]`` = +-2^46, the range
    ``isr`` accepts for ``v_cmd``, by ``convert.velocity_reg`` (the one conversion the
    closed loop uses too).  Nothing wraps.  A NaN or infinite speed raises ValueError.
    """
    if not math.isfinite(omega_rad_s):  # the jitted conversion cannot raise
        raise ValueError(f"velocity_to_reg: omega_rad_s = {omega_rad_s!r}: must be finite")
    return int(velocity_reg(omega_rad_s, register_scales(cfg)["vel_rad_s"]))
