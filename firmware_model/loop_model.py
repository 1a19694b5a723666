"""The tracking loop as implemented: its model (poles, response) and the bandwidth placement.

Pole placement for ``bandwidth_hz``
-----------------------------------
Equation (1), ``P_RD/P_RES = (K_P s + K_I) / (s^2 + K_P s + K_I)``, is placed
with both poles at ``-omega_n`` (critical damping, ``K_P = 2 omega_n``,
``K_I = omega_n^2``).  For the continuous equation (1) the -3 dB frequency is
``omega_n * sqrt(3 + sqrt(10)) = 2.4823 omega_n``; the firmware runs the loop
in forward Euler at the ISR rate, which raises the -3 dB frequency (by about
11 % at 600 Hz / 16 kHz), so ``omega_n`` is solved numerically such that the
implemented discrete loop (``tracking_response``) is exactly -3 dB at
``bandwidth_hz``.
In observer mode the third gain is ``K_IIRD = kii_fraction * omega_n * K_IRD``
(a slow integral term that removes the feed-forward offset, claim C6); the
characteristic polynomial ``s^3 + K_P s^2 + K_I s + K_II`` stays stable for
``kii_fraction < 2`` (Routh: ``K_P K_I > K_II``).  Explicit ``kp``, ``ki``,
``kii`` override the placement.
"""

import math

import numpy as np

from firmware_model.gains import GainError

TWO_PI = 2.0 * math.pi
# omega_3dB / omega_n of equation (1) at zeta = 1.
BW_PER_OMEGA_N = math.sqrt(3.0 + math.sqrt(10.0))

__all__ = [
    "BW_PER_OMEGA_N",
    "derived_gains",
    "place_many",
    "tracking_loop",
    "tracking_poles",
    "tracking_response",
]


def tracking_loop(kp, ki, kii, isr_hz):
    """``P_RD / P_RES`` of the firmware's tracking loop as implemented (forward Euler at the
    ISR rate, ``tracking.rdc_update``): numerator and denominator as polynomials in
    ``d = z - 1`` (numpy coefficient arrays, highest power first).

    The open loop is ``G = (kp' + ki' I + kii' I^2) / (z - 1)`` with ``I = z / (z - 1)``
    (``v_int += x``, the sum including this sample), ``kp' = K_P T``, ``ki' = K_I T^2``,
    ``kii' = K_II T^3``; ``H = G / (1 + G)``.  Over ``d^3``: ``num = kp' d^2 + ki' z d +
    kii' z^2`` and ``den = d^3 + num``; without the third gain a factor ``d`` cancels.
    Polynomials in ``d`` rather than ``z`` because the loop's poles and the frequencies of
    interest sit close to ``z = 1``, where the expanded polynomial in ``z`` cancels
    catastrophically.

    Parameters
    ----------
    kp, ki, kii : float
        K_PRD [1/s], K_IRD [1/s^2], K_IIRD [1/s^3] (``kii`` 0: no third gain).
    isr_hz : float > 0
        ISR rate [Hz].

    Returns
    -------
    (num, den) : tuple of numpy.ndarray
        Coefficients in ``d = z - 1``, highest power first.
    """
    T = 1.0 / isr_hz
    a, b, c = kp * T, ki * T * T, kii * T**3
    if c == 0.0:  # (a + b) d + b over d^2 + (a + b) d + b
        return np.array([a + b, b]), np.array([1.0, a + b, b])
    num = np.array([a + b + c, b + 2.0 * c, c])
    return num, np.concatenate(([1.0], num))


def tracking_response(f, kp, ki, kii, isr_hz):
    """``P_RD / P_RES`` of :func:`tracking_loop` at frequencies ``f`` [Hz] (numpy, complex).

    Parameters
    ----------
    f : array_like of float
        Frequencies [Hz].
    kp, ki, kii : float
        K_PRD [1/s], K_IRD [1/s^2], K_IIRD [1/s^3] (``kii`` 0: no third gain).
    isr_hz : float > 0
        ISR rate [Hz].
    """
    num, den = tracking_loop(kp, ki, kii, isr_hz)
    half = math.pi * np.asarray(f, float) / isr_hz
    d = 2j * np.sin(half) * np.exp(1j * half)  # z - 1 without cancellation
    return np.polyval(num, d) / np.polyval(den, d)


def tracking_poles(kp, ki, kii, isr_hz):
    """Closed-loop poles (z-plane) of :func:`tracking_loop`: 1 + the roots in ``d``.

    Parameters
    ----------
    kp, ki, kii : float
        K_PRD [1/s], K_IRD [1/s^2], K_IIRD [1/s^3] (``kii`` 0: no third gain).
    isr_hz : float > 0
        ISR rate [Hz].
    """
    key = (kp, ki, kii, isr_hz)
    poles = _POLES.get(key)
    if poles is None:
        poles = 1.0 + np.roots(tracking_loop(kp, ki, kii, isr_hz)[1])
        poles.flags.writeable = False  # shared by every caller of the same loop
        if len(_POLES) >= _POLES_MAX:
            _POLES.pop(next(iter(_POLES)))
        _POLES[key] = poles
    return poles


# Poles by (kp, ki, kii, isr_hz): compiling one config asks for the same loop's poles
# twice (the placement's check, the compiler's stability check), ~50 us each.
_POLES = {}
_POLES_MAX = 256


def _third_gain_setting(cfg):
    """(field, value) of the setting that gives K_IIRD, or (None, None) if it is off."""
    if cfg.rdc != "observer":
        return None, None
    if cfg.kii is not None:
        return ("kii", cfg.kii) if cfg.kii else (None, None)
    if cfg.kii_fraction:
        return "kii_fraction", cfg.kii_fraction
    return None, None


def _third_gain(wn, ki, cfg):
    """K_IIRD: 0 in traditional mode, the explicit kii, else kii_fraction * omega_n * K_IRD."""
    if cfg.rdc != "observer":
        return 0.0
    if cfg.kii is not None:
        return cfg.kii
    return cfg.kii_fraction * wn * ki


def _placed(wn, cfg):
    return 2.0 * wn, wn * wn, _third_gain(wn, wn * wn, cfg)


# Placements by (bandwidth_hz, isr_hz, rdc, kii, kii_fraction): a sweep compiles the same
# bandwidth for many scenarios (validation and build both compile), and a batch build
# places every scenario of a batch at once (``place_many``) before they are compiled.
_PLACED = {}
_PLACED_MAX = 65536


def _third_gain_code(rdc, kii, kii_fraction):
    """(mode, value) of the third gain in the placement: 0 none, 1 explicit K_IIRD
    ``value``, 2 ``value * omega_n * K_IRD`` (``_third_gain``)."""
    if rdc != "observer":
        return 0, 0.0
    if kii is not None:
        return (1, kii) if kii != 0.0 else (0, 0.0)
    return (2, kii_fraction) if kii_fraction != 0.0 else (0, 0.0)


def _bisect(bandwidth_hz, isr_hz, mode, third):
    """omega_n of the placement for many loops at once: 80 halvings of [0.2, 3] x the
    continuous value, each loop's -3 dB test exactly as ``tracking_response`` evaluates it
    (the same operations in the same order, elementwise, so every result is bit for bit
    that of the one-loop bisection: ``tests/test_batch_kernel.py``).

    Parameters
    ----------
    bandwidth_hz, isr_hz : numpy.ndarray of float > 0
        [Hz], one per loop.
    mode : numpy.ndarray of int in {0, 1, 2}
        The third gain (``_third_gain_code``).
    third : numpy.ndarray of float
        Explicit K_IIRD [1/s^3] (mode 1) or kii_fraction (mode 2).
    """
    target = 1.0 / math.sqrt(2.0)
    T = np.array([1.0 / x for x in isr_hz.tolist()])
    T3 = np.array([t**3 for t in T.tolist()])  # Python's float power, as tracking_loop
    half = math.pi * bandwidth_hz / isr_hz
    d = 2j * np.sin(half) * np.exp(1j * half)  # z - 1 without cancellation
    lo = 0.2 * TWO_PI * bandwidth_hz / BW_PER_OMEGA_N
    hi = 3.0 * TWO_PI * bandwidth_hz / BW_PER_OMEGA_N
    two = mode == 0
    some_two, all_two = bool(two.any()), bool(two.all())
    explicit = np.where(mode == 1, third, 0.0)
    zero = np.zeros_like(d)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        ki = mid * mid
        a, b = 2.0 * mid * T, ki * T * T
        ab = a + b
        if all_two:
            # second order: (a + b) d + b over d^2 + (a + b) d + b
            q = ((zero * d + ab) * d + b) / (((zero * d + 1.0) * d + ab) * d + b)
        else:
            c = np.where(mode == 2, third * mid * ki, explicit) * T3
            two_c = two | (c == 0.0)
            n0 = np.where(two_c, ab, ab + c)
            n1 = np.where(two_c, b, b + 2.0 * c)
            num = (zero * d + n0) * d + n1
            den = ((zero * d + 1.0) * d + n0) * d + n1
            q = (num * d + c) / (den * d + c)  # third order: one more coefficient, c
            if some_two or bool(two_c.any()):
                q = np.where(two_c, num / den, q)
        # |q| as the complex scalar's abs (hypot); numpy's vector abs rounds differently
        h = np.hypot(q.real, q.imag)
        low = h < target
        lo = np.where(low, mid, lo)
        hi = np.where(low, hi, mid)
    return 0.5 * (lo + hi)


def place_many(keys):
    """Place many loops in one vectorised pass and keep the results for ``derived_gains``
    (a batch build calls it before compiling the batch's scenarios).

    Parameters
    ----------
    keys : iterable of tuple
        ``(bandwidth_hz [Hz] > 0, isr_hz [Hz] > 0, rdc, kii [1/s^3] or None,
        kii_fraction)`` per loop, as ``FirmwareConfig`` holds them; keys already placed
        and keys that are not valid settings are skipped (their scenario's own compile
        places or refuses them).
    """
    todo = {}
    for k in keys:
        if k in _PLACED or k in todo:
            continue
        bw, isr, rdc, kii, frac = k
        try:
            ok = float(bw) > 0.0 and float(isr) > 0.0 and math.isfinite(float(bw) + float(isr))
            code = _third_gain_code(rdc, None if kii is None else float(kii), float(frac))
        except (TypeError, ValueError):
            continue
        if ok:
            todo[k] = code
    if not todo:
        return
    ks = list(todo)
    wn = _bisect(
        np.array([float(k[0]) for k in ks]),
        np.array([float(k[1]) for k in ks]),
        np.array([todo[k][0] for k in ks]),
        np.array([float(todo[k][1]) for k in ks]),
    )
    for k, w in zip(ks, wn.tolist(), strict=True):
        _remember(k, w)


def _remember(key, wn):
    if len(_PLACED) >= _PLACED_MAX:
        _PLACED.pop(next(iter(_PLACED)))
    _PLACED[key] = wn


def _placed_omega_n(bandwidth_hz, isr_hz, rdc, kii, kii_fraction):
    """omega_n of the placement (``derived_gains``): ``_bisect`` of this one loop, or the
    result ``place_many`` keeps for it."""
    key = (bandwidth_hz, isr_hz, rdc, kii, kii_fraction)
    wn = _PLACED.get(key)
    if wn is None:
        mode, third = _third_gain_code(rdc, kii, kii_fraction)
        wn = _bisect(
            np.array([float(bandwidth_hz)]),
            np.array([float(isr_hz)]),
            np.array([mode]),
            np.array([float(third)]),
        ).tolist()[0]
        _remember(key, wn)
    return wn


def derived_gains(cfg):
    """K_PRD, K_IRD, K_IIRD [1/s, 1/s^2, 1/s^3] from the config (SI, unquantised).

    Placement (module docstring): both poles of equation (1) at ``-omega_n``,
    ``omega_n`` solved (bisection) so that the implemented discrete loop, with
    ``K_IIRD`` in observer mode, is -3 dB at ``bandwidth_hz``.  Explicit ``kp``,
    ``ki``, ``kii`` override.  Raises GainError if the placed loop is unstable.

    Parameters
    ----------
    cfg : firmware_model.params.FirmwareConfig
        Reads ``rdc``, ``bandwidth_hz`` [Hz], ``isr_hz`` [Hz], ``kp``, ``ki``, ``kii``
        and ``kii_fraction``.

    Returns
    -------
    (kp, ki, kii) : tuple of float
        [1/s, 1/s^2, 1/s^3]; ``kii`` 0 in traditional mode.
    """
    if cfg.kp is not None and cfg.ki is not None:
        wn = math.sqrt(cfg.ki)
    else:
        target = 1.0 / math.sqrt(2.0)
        wn = _placed_omega_n(cfg.bandwidth_hz, cfg.isr_hz, cfg.rdc, cfg.kii, cfg.kii_fraction)
        kp, ki, kii = _placed(wn, cfg)
        ok = np.all(np.abs(tracking_poles(kp, ki, kii, cfg.isr_hz)) < 1.0)
        h = abs(tracking_response([cfg.bandwidth_hz], kp, ki, kii, cfg.isr_hz)[0])
        if not ok or abs(h - target) > 1e-6:
            field, value = _third_gain_setting(cfg)
            if kii and field is not None:
                # the placement without the third gain would work: K_II is the culprit
                raise GainError(
                    field,
                    value,
                    "a K_IIRD with which the placed loop is stable and -3 dB at bandwidth_hz "
                    "(too large a K_IIRD destabilises it; too small a one puts the third pole "
                    "on z = 1 within float precision; use 0 to switch it off)",
                )
            raise GainError(
                "bandwidth_hz",
                cfg.bandwidth_hz,
                f"a bandwidth the ISR-rate loop can realise stably at isr_hz = {cfg.isr_hz:g}",
            )
    kp = cfg.kp if cfg.kp is not None else 2.0 * wn
    ki = cfg.ki if cfg.ki is not None else wn * wn
    return kp, ki, _third_gain(wn, ki, cfg)
