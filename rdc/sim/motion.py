"""Prescribed ("dynamometer") motion of the rotor, for runs with the control loop off.

Kinds (integer codes, so the jitted loop can select one)::

    MOTION_CONSTANT  theta = W t
    MOTION_SINE      theta = W t + A sin(2 pi f t)
    MOTION_CHIRP     theta = W t + A sin(phi(t)),  phi(t) = pi f t^2 / T   for 0 <= t <= T
                     (linear chirp: instantaneous frequency phi'/(2 pi) = f t / T, 0 Hz at t = 0
                     up to f at t = T); after T the frequency stays at f (phi and phi'
                     continuous); before 0 the oscillation is off (phi = 0)
    MOTION_RAMP      theta = W t                                       for t < s
                     theta = W t + a u^2 / 2,  u = t - s                for 0 <= u <= u_m
                     theta = W t + a u_m^2 / 2 + (W_m - W)(u - u_m)    after (constant W_m)
                     (constant acceleration a from W at s until the speed reaches W_m at
                     u_m = (W_m - W) / a; W_m not finite or a = 0: the ramp never ends)
    MOTION_STEP      theta = W t + A H(t - s)   (a position step of A at s, H(0) = 1)

with ``W = speed_rad_s``, ``A = amplitude_rad``, ``f = frequency_hz``, ``T = duration_s``,
``a = acceleration_rad_s2``, ``W_m = max_speed_rad_s``, ``s = start_s``.
``omega`` and ``alpha`` are the exact first and second time derivatives.  The chirp's
``theta`` and ``omega`` are continuous everywhere; its ``alpha`` steps where the sweep starts and
stops (``phi''`` jumps from 0 to ``2 pi f / T`` at ``t = 0`` and back to 0 at ``t = T``): by
``+A 2 pi f / T`` at 0 and by ``-A cos(phi(T)) 2 pi f / T`` at ``T``.  The ramp's ``theta`` and
``omega`` are continuous, its ``alpha`` steps from 0 to ``a`` at ``s`` and back to 0 at
``s + u_m``.  The step's ``theta`` jumps at ``s`` (the resolver signals jump; the RDC must
re-acquire); its ``omega`` and ``alpha`` are those of the constant speed (the impulse of the
step is not represented).  A ramp whose ``W_m`` lies behind ``W`` (``u_m < 0``, which the
schema refuses) runs at ``W_m`` from ``s`` on (``u_m`` taken as 0: the position stays
continuous).  The angle is the mechanical angle [rad], unwrapped.  The profile's parameters
are validated by the scenario schema (``[motion]``); the kernel itself checks nothing.
"""

import math

from numba import njit

MOTION_CONSTANT = 0
MOTION_SINE = 1
MOTION_CHIRP = 2
MOTION_RAMP = 3
MOTION_STEP = 4
MOTION_NAMES = {
    "constant": MOTION_CONSTANT,
    "sine": MOTION_SINE,
    "chirp": MOTION_CHIRP,
    "ramp": MOTION_RAMP,
    "step": MOTION_STEP,
}


@njit(cache=True)
def motion_state(
    kind,
    t,
    speed_rad_s,
    amplitude_rad,
    frequency_hz,
    duration_s,
    acceleration_rad_s2=0.0,
    max_speed_rad_s=math.inf,
    start_s=0.0,
):
    """Angle, speed and acceleration of the prescribed motion at time ``t``.

    Parameters
    ----------
    kind : int
        ``MOTION_CONSTANT``, ``MOTION_SINE``, ``MOTION_CHIRP``, ``MOTION_RAMP`` or
        ``MOTION_STEP``; any other code gives NaNs.
    t : float
        Time [s].
    speed_rad_s : float
        [rad/s]
    amplitude_rad : float
        [rad]
    frequency_hz : float >= 0
        [Hz]
    duration_s : float > 0 (chirp)
        [s]
    acceleration_rad_s2 : float (ramp)
        [rad/s^2]
    max_speed_rad_s : float (ramp)
        [rad/s]; not finite: no limit.
    start_s : float (ramp, step)
        [s]

    Returns
    -------
    (theta, omega, alpha) : tuple of float
        [rad], [rad/s], [rad/s^2].
    """
    theta = speed_rad_s * t
    omega = speed_rad_s
    alpha = 0.0
    if kind == MOTION_CONSTANT:
        return theta, omega, alpha
    if kind == MOTION_SINE:
        w = 2.0 * math.pi * frequency_hz
        s = math.sin(w * t)
        c = math.cos(w * t)
        return (
            theta + amplitude_rad * s,
            omega + amplitude_rad * w * c,
            -amplitude_rad * w * w * s,
        )
    if kind == MOTION_CHIRP:
        if t <= 0.0:
            return theta, omega, alpha
        w1 = 2.0 * math.pi * frequency_hz  # final angular frequency [rad/s]
        if t <= duration_s:
            k = w1 / duration_s  # sweep rate [rad/s^2]
            ph = 0.5 * k * t * t
            d1 = k * t
            d2 = k
        else:
            ph = 0.5 * w1 * duration_s + w1 * (t - duration_s)
            d1 = w1
            d2 = 0.0
        s = math.sin(ph)
        c = math.cos(ph)
        return (
            theta + amplitude_rad * s,
            omega + amplitude_rad * c * d1,
            amplitude_rad * (c * d2 - s * d1 * d1),
        )
    if kind == MOTION_RAMP:
        if t < start_s:
            return theta, omega, alpha
        a = acceleration_rad_s2
        u = t - start_s
        u_m = math.inf
        if a != 0.0 and math.isfinite(max_speed_rad_s):
            u_m = max(0.0, (max_speed_rad_s - speed_rad_s) / a)
        if u <= u_m:
            return theta + 0.5 * a * u * u, omega + a * u, a
        dw = max_speed_rad_s - speed_rad_s
        return theta + 0.5 * a * u_m * u_m + dw * (u - u_m), max_speed_rad_s, 0.0
    if kind == MOTION_STEP:
        if t >= start_s:
            theta += amplitude_rad
        return theta, omega, alpha
    return math.nan, math.nan, math.nan
