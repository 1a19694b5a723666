"""The parameter compiler: SI settings to parameter registers, and back.

``compile_params(cfg)`` turns a ``FirmwareConfig`` (engineering units) into
the integer parameter record the ISR reads, the tables it needs, and a report
of the gains the firmware really uses (after quantisation) in SI units.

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

Register scale factors (T = 1/isr_hz, pp = pole pairs, I_FS = current scale)
---------------------------------------------------------------------------
* ``kp``:  angle LSB -> vel Q16:   ``K_P * T * 2^16``
* ``ki``:  angle LSB -> acc Q16:   ``K_I * T^2 * 2^16``
* ``kii``: angle LSB -> acc Q16 (per ISR):  ``K_II * T^3 * 2^16``
* ``kff``: cur Q15 -> acc Q16:  ``(K_T/J)_est * ff * pp * T^2 * 2^32/(2 pi) * 2^16 * I_FS/2^15``
* ``kvp``: v_err (angle LSB/ISR) -> cur Q15: ``KVP * 2 pi f_isr / (2^32 pp) * 2^15 / I_FS``
* ``kvi``: v_err -> i_int (Q31 current): ``kvp * KVI * T_vel * 2^16`` (T_vel = vel_div T)
* ``kdec``: (a_dist_f >> 8) -> cur Q15:
  ``2^-8 * 2 pi/2^32 * f_isr^2 / pp / (K_T/J)_est * 2^15/I_FS``
* ``kx``: cross product (Q31 amplitude) -> angle LSB: ``1 / (pi * amp_nominal)``
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from firmware_model import registers as R
from firmware_model.cmsis import ATAN2_COEFS_Q15, ATAN2_COEFS_Q31
from firmware_model.convert import velocity_reg
from firmware_model.cordic import ATAN_TABLE
from firmware_model.gains import GAIN_MIN, GainError, quantize_gain
from firmware_model.trig import SIN_TABLE

TWO_PI = 2.0 * math.pi
# omega_3dB / omega_n of equation (1) at zeta = 1.
BW_PER_OMEGA_N = math.sqrt(3.0 + math.sqrt(10.0))

RDC_MODES = {"traditional": R.RDC_TRADITIONAL, "observer": R.RDC_OBSERVER}
ANGLE_MODES = {
    "cordic": R.ANGLE_CORDIC,
    "cmsis_q31": R.ANGLE_CMSIS_Q31,
    "cmsis_q15": R.ANGLE_CMSIS_Q15,
}
ERROR_MODES = {"atan2": R.ERROR_ATAN2, "cross": R.ERROR_CROSS}

#: What the compiler accepts for its integer settings: (lo, hi) or a tuple of choices.
INT_LIMITS = {
    "cordic_iterations": (1, 30),
    "pole_pairs": (1, 32),
    "adc_bits": (8, 16),
    "samples_per_isr": (1, 2, 4, 8, 16),
    "dc_shift": (1, 20),
    "velocity_divider": (1, 16),
}


@dataclass
class FirmwareConfig:
    """Firmware settings in engineering units.  No field has a default: the scenario
    (``rdc.scenario.schema``) declares the defaults and ``rdc.scenario.firmware_map`` builds this record.

    Parameters
    ----------
    isr_hz : float > 0
        ISR rate [Hz].
    rdc : {"traditional", "observer"}
    angle : {"cordic", "cmsis_q31", "cmsis_q15"}
    cordic_iterations : int in 1..30
    error : {"atan2", "cross"}
    bandwidth_hz : float > 0
        -3 dB bandwidth of the implemented tracking loop [Hz], used when kp/ki are None.
    kp, ki, kii : float or None
        Explicit K_PRD [1/s], K_IRD [1/s^2], K_IIRD [1/s^3].
    kii_fraction : float >= 0
        K_IIRD = kii_fraction * omega_n * K_IRD when derived (observer only).
    feedforward : float >= 0
        Scale on (K_T/J)_est in the observer's feed-forward.
    kt_over_j_est : float > 0
        (K_T/J)_est [rad/s^2 per A], mechanical.
    kt_nm_per_a : float > 0
        K_T [Nm/A], only to report the observed disturbance in Nm.
    decoupling : bool
    decoupling_filter_hz : float, 0 < f < isr_hz / 2
        Corner of the first-order low-pass on T_DO before decoupling [Hz].
    velocity_divider : int in 1..16
        The velocity loop (and the decoupling) runs every velocity_divider-th ISR.
    velocity_kvp : float > 0
        [A s/rad] (mechanical rad).
    velocity_kvi : float >= 0
        [1/s]; the PI is ``KVP (e + KVI * integral e)``.
    current_limit_a : float > 0
        Current command limit [A], at most ``current_scale_a``.
    current_scale_a : float > 0
        I_FS: the current that Q15 full scale stands for [A].
    pole_pairs : int in 1..32
    adc_bits : int in 8..16
    samples_per_isr : int in {1, 2, 4, 8, 16}
    excitation_hz : float > 0
        Carrier frequency [Hz]; isr_hz / excitation_hz must be one of
        ``registers.CARRIER_RATIOS`` (1 or 2).
    sample_time_us : float
        Instant of the first ADC sample within the ISR period [us].
    carrier_phase_deg : float
        The carrier phase the firmware assumes at its samples (calibration of
        the resolver's phase shift) [deg].
    amp_nominal : float > 0
        Expected demodulated amplitude, fraction of ADC full scale (scales the
        cross-product detector).
    dc_offset_removal : bool
    dc_shift : int in 1..20
        DC estimator time constant, 2^dc_shift samples.
    tracking_fault_deg : float, 0 < deg < 180
        Electrical degrees.
    amp_low_fraction, amp_high_fraction : float
        Amplitude fault thresholds, fractions of ADC full scale.
    comp_offset_sin, comp_offset_cos : float in [-1, 1)
        Envelope offsets the compensation subtracts from ``sin_res`` / ``cos_res``,
        fractions of ADC full scale.
    comp_gain_cos : float > 0
        Gain on the (offset-corrected) COS envelope (1 / (1 + amplitude imbalance)).
    comp_quadrature_deg : float, |deg| < 90
        Quadrature error the compensation removes (``cos(theta + q)`` in, ``cos(theta)``
        out) [deg, electrical].  The stage is on (``comp_mode`` 1) unless all four are
        neutral (0, 0, 1, 0).
    """

    isr_hz: float
    rdc: str
    angle: str
    cordic_iterations: int
    error: str
    bandwidth_hz: float
    kp: float | None
    ki: float | None
    kii: float | None
    kii_fraction: float
    feedforward: float
    kt_over_j_est: float
    kt_nm_per_a: float
    decoupling: bool
    decoupling_filter_hz: float
    velocity_divider: int
    velocity_kvp: float
    velocity_kvi: float
    current_limit_a: float
    current_scale_a: float
    pole_pairs: int
    adc_bits: int
    samples_per_isr: int
    excitation_hz: float
    sample_time_us: float
    carrier_phase_deg: float
    amp_nominal: float
    dc_offset_removal: bool
    dc_shift: int
    tracking_fault_deg: float
    amp_low_fraction: float
    amp_high_fraction: float
    comp_offset_sin: float
    comp_offset_cos: float
    comp_gain_cos: float
    comp_quadrature_deg: float


@dataclass
class Compiled:
    """The result of ``compile_params``.

    ``params`` is the PARAM_DTYPE record; ``tables`` the tuple the ISR takes
    (demodulation reference, CORDIC angles, sine table, CMSIS Q31 and Q15
    polynomial coefficients); ``gains`` the quantised gains in SI;
    ``ideal`` the unquantised integer-unit gains (for the float twin);
    ``scales`` register-to-SI factors.
    """

    params: np.void
    tables: tuple
    gains: dict
    ideal: dict
    scales: dict
    config: FirmwareConfig


def _need(cond, field, value, allowed, lo=None, hi=None):
    if not cond:
        raise GainError(field, value, allowed, lo, hi)


# --------------------------------------------------------------------------------------
# The tracking loop as implemented: one model (response, poles, placement use it)
# --------------------------------------------------------------------------------------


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
    """
    T = 1.0 / isr_hz
    a, b, c = kp * T, ki * T * T, kii * T**3
    if c == 0.0:  # (a + b) d + b over d^2 + (a + b) d + b
        return np.array([a + b, b]), np.array([1.0, a + b, b])
    num = np.array([a + b + c, b + 2.0 * c, c])
    return num, np.concatenate(([1.0], num))


def tracking_response(f, kp, ki, kii, isr_hz):
    """``P_RD / P_RES`` of :func:`tracking_loop` at frequencies ``f`` [Hz] (numpy, complex)."""
    num, den = tracking_loop(kp, ki, kii, isr_hz)
    half = math.pi * np.asarray(f, float) / isr_hz
    d = 2j * np.sin(half) * np.exp(1j * half)  # z - 1 without cancellation
    return np.polyval(num, d) / np.polyval(den, d)


def tracking_poles(kp, ki, kii, isr_hz):
    """Closed-loop poles (z-plane) of :func:`tracking_loop`: 1 + the roots in ``d``."""
    return 1.0 + np.roots(tracking_loop(kp, ki, kii, isr_hz)[1])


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


@functools.lru_cache(maxsize=4096)
def _placed_omega_n(bandwidth_hz, isr_hz, rdc, kii, kii_fraction):
    """omega_n of the placement (``derived_gains``), by bisection: 80 halvings of
    [0.2, 3] x the continuous value.  Cached: a sweep compiles the same bandwidth for many
    scenarios, and the bisection (~2 ms) is most of a compile."""
    cfg = _ThirdGainKeys(rdc, kii, kii_fraction)
    target = 1.0 / math.sqrt(2.0)
    lo = 0.2 * TWO_PI * bandwidth_hz / BW_PER_OMEGA_N
    hi = 3.0 * TWO_PI * bandwidth_hz / BW_PER_OMEGA_N
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        h = abs(tracking_response([bandwidth_hz], *_placed(mid, cfg), isr_hz)[0])
        if h < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class _ThirdGainKeys:
    """The settings ``_third_gain`` reads (so the placement can be cached on them)."""

    rdc: str
    kii: float | None
    kii_fraction: float


def derived_gains(cfg):
    """K_PRD, K_IRD, K_IIRD [1/s, 1/s^2, 1/s^3] from the config (SI, unquantised).

    Placement (module docstring): both poles of equation (1) at ``-omega_n``,
    ``omega_n`` solved (bisection) so that the implemented discrete loop, with
    ``K_IIRD`` in observer mode, is -3 dB at ``bandwidth_hz``.  Explicit ``kp``,
    ``ki``, ``kii`` override.  Raises GainError if the placed loop is unstable.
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


def sample_offset(t0, j, n, T):
    """Instant of sample ``j`` of ``n`` within the ISR period [s]: ``(t0 + j T/n) mod T``."""
    t = t0 + j * T / n
    return t - T if t >= T else t


def demod_reference(cfg):
    """Q15 reference table (M phases x N samples) of the carrier at the sample instants.

    Entry ``[m, j]`` is ``sin(2 pi f_ex (m T + t_j) + phi)`` in Q15 (rounded half
    to even, saturated at 32767), ``t_j = (sample_time + j T / N) mod T`` (the
    samples of ISR ``k`` are taken within its period).  In rectify mode only its
    sign is used.  ``M = round(isr_hz / excitation_hz)`` (``compile_params`` checks
    that the ratio is one of ``registers.CARRIER_RATIOS`` before calling this).

    Scaling and overflow
    --------------------
    The sine is computed in float64 (``math.sin``, [-1, 1]).  Output: int16 array of
    shape ``(M, N)``, Q15 (1.0 = 32768): ``round(v * 32768)`` with Python's ``round``
    (round half to even; ``v * 32768`` is exact in float64), saturated to
    [-32768, 32767], so only ``v = 1.0`` (32768) saturates, to 32767; ``v = -1.0``
    gives -32768 exactly.  Nothing wraps.
    """
    T = 1.0 / cfg.isr_hz
    m_ph = int(round(cfg.isr_hz / cfg.excitation_hz))
    n = cfg.samples_per_isr
    ref = np.zeros((m_ph, n), np.int16)
    phi = math.radians(cfg.carrier_phase_deg)
    for m in range(m_ph):
        for j in range(n):
            t = m * T + sample_offset(cfg.sample_time_us * 1e-6, j, n, T)
            v = math.sin(TWO_PI * cfg.excitation_hz * t + phi)
            ref[m, j] = max(-32768, min(32767, round(v * 32768.0)))
    return ref


# --------------------------------------------------------------------------------------
# The compiler: validation, modes, loop gains, other gains, limits
# --------------------------------------------------------------------------------------


def _is_int(x):
    return isinstance(x, int | np.integer) and not isinstance(x, bool)


def _validate(cfg):
    """Refuse settings the firmware cannot use, before any register is written (GainError
    naming the FirmwareConfig field)."""
    _need(cfg.rdc in RDC_MODES, "rdc", cfg.rdc, f"one of {sorted(RDC_MODES)}")
    _need(cfg.angle in ANGLE_MODES, "angle", cfg.angle, f"one of {sorted(ANGLE_MODES)}")
    _need(cfg.error in ERROR_MODES, "error", cfg.error, f"one of {sorted(ERROR_MODES)}")
    for name, lim in INT_LIMITS.items():
        v = getattr(cfg, name)
        if len(lim) == 2:
            text = f"an integer {lim[0]}..{lim[1]}"
            _need(_is_int(v) and lim[0] <= v <= lim[1], name, v, text, lim[0], lim[1])
        else:
            text = "one of " + ", ".join(map(str, lim))
            _need(_is_int(v) and v in lim, name, v, text)
    ratio = cfg.isr_hz / cfg.excitation_hz
    m_ph = int(round(ratio))
    ratios = " or ".join(map(str, R.CARRIER_RATIOS))
    _need(
        abs(ratio - m_ph) < 1e-9 and m_ph in R.CARRIER_RATIOS,
        "excitation_hz",
        cfg.excitation_hz,
        f"isr_hz / excitation_hz of {ratios}: every ISR must see a carrier peak (one "
        "sample) or half a carrier period (several samples)",
    )
    _need(
        not (m_ph == 1 and cfg.samples_per_isr == 2),
        "samples_per_isr",
        cfg.samples_per_isr,
        "1, 4, 8 or 16 when isr_hz == excitation_hz (two samples a whole carrier period "
        "apart are not an orthogonal set: sum sin^2 depends on the phase)",
    )
    ifs = cfg.current_scale_a
    _need(
        0 < cfg.current_limit_a <= ifs,
        "current_limit_a",
        cfg.current_limit_a,
        f"0 < limit <= the current scale current_scale_a = {ifs} A",
        0.0,
        ifs,
    )
    _need(cfg.kt_over_j_est > 0, "kt_over_j_est", cfg.kt_over_j_est, "> 0", 0.0)
    _need(cfg.feedforward >= 0, "feedforward", cfg.feedforward, ">= 0", 0.0)
    _need(cfg.amp_nominal > 0, "amp_nominal", cfg.amp_nominal, "> 0 (fraction of ADC FS)", 0.0)
    _need(cfg.velocity_kvi >= 0, "velocity_kvi", cfg.velocity_kvi, ">= 0 [1/s]", 0.0)
    _need(cfg.velocity_kvp > 0, "velocity_kvp", cfg.velocity_kvp, "> 0 [A s/rad]", 0.0)
    _need(
        0 < cfg.decoupling_filter_hz < cfg.isr_hz / 2,
        "decoupling_filter_hz",
        cfg.decoupling_filter_hz,
        f"0 < f < isr_hz / 2 = {cfg.isr_hz / 2:g} Hz",
        0.0,
        cfg.isr_hz / 2,
    )


def _modes(cfg, p):
    """The mode and size registers (validated settings, so plain lookups)."""
    n = cfg.samples_per_isr
    p["rdc_mode"] = RDC_MODES[cfg.rdc]
    p["angle_mode"] = ANGLE_MODES[cfg.angle]
    p["cordic_iter"] = cfg.cordic_iterations
    p["error_mode"] = ERROR_MODES[cfg.error]
    p["demod_mode"] = R.DEMOD_RECTIFY if n == 1 else R.DEMOD_CORRELATE
    p["n_samples"] = n
    p["log2_n"] = int(round(math.log2(n)))
    p["n_phases"] = int(round(cfg.isr_hz / cfg.excitation_hz))
    p["adc_bits"] = cfg.adc_bits
    p["dc_removal"] = int(bool(cfg.dc_offset_removal))
    p["dc_shift"] = cfg.dc_shift
    p["pole_pairs"] = cfg.pole_pairs
    p["decoupling"] = int(bool(cfg.decoupling))
    p["vel_div"] = cfg.velocity_divider


def _loop_gains(cfg):
    """K_PRD, K_IRD, K_IIRD (SI) of a stable loop with K_P T < 2, else GainError naming the
    setting the user gave (the explicit gain, else the bandwidth)."""
    kp, ki, kii = derived_gains(cfg)
    # A per-ISR proportional gain K_P T >= 2 cannot give a stable loop; bounding it also
    # bounds K_P e below 2^48 (vel Q16), so the T_DO difference stays far inside int64.
    kp_field, kp_value = ("kp", kp) if cfg.kp is not None else ("bandwidth_hz", cfg.bandwidth_hz)
    _need(
        kp / cfg.isr_hz < 2.0,
        kp_field,
        kp_value,
        f"K_P < 2 * isr_hz = {2 * cfg.isr_hz:g} [1/s] (K_P T below 2; K_P = {kp:.4g})",
        hi=2 * cfg.isr_hz if cfg.kp is not None else None,
    )
    kii_used = kii if cfg.rdc == "observer" else 0.0
    if all(math.isfinite(g) for g in (kp, ki, kii_used)):
        poles = tracking_poles(kp, ki, kii_used, cfg.isr_hz)
    else:  # e.g. a huge explicit K_I makes the derived K_II overflow
        poles = np.array([math.inf])
    if not np.all(np.abs(poles) < 1.0):
        field, value = "bandwidth_hz", cfg.bandwidth_hz
        for name in ("kii", "ki", "kp"):
            if getattr(cfg, name) is not None:
                field, value = name, getattr(cfg, name)
                break
        raise GainError(
            field,
            value,
            f"gains K_P = {kp:.4g}, K_I = {ki:.4g}, K_II = {kii:.4g} that give a "
            f"stable tracking loop at isr_hz = {cfg.isr_hz:g} (largest pole "
            f"|z| = {np.abs(poles).max():.4f})",
        )
    return kp, ki, kii


def _gains(cfg, p):
    """Every mantissa/shift register; returns (ideal integer-unit gains, quantised SI)."""
    T = 1.0 / cfg.isr_hz
    pp, ifs = cfg.pole_pairs, cfg.current_scale_a
    t_vel = cfg.velocity_divider * T  # the velocity loop's period
    observer = cfg.rdc == "observer"
    kp, ki, kii = _loop_gains(cfg)
    kii = kii if observer else 0.0
    angle_per_rad = 2.0**32 / TWO_PI
    # The setting each loop gain comes from: explicit, else the bandwidth (or kii_fraction).
    kp_src = ("kp", kp, 1.0) if cfg.kp is not None else ("bandwidth_hz", cfg.bandwidth_hz, None)
    ki_src = ("ki", ki, 1.0) if cfg.ki is not None else ("bandwidth_hz", cfg.bandwidth_hz, None)
    if cfg.kii is not None or not observer or not cfg.kii_fraction:
        kii_src = ("kii", kii, 1.0)
    else:  # kii = kii_fraction * (omega_n K_IRD)
        kii_src = ("kii_fraction", cfg.kii_fraction, kii / cfg.kii_fraction)
    kff_value = cfg.kt_over_j_est * cfg.feedforward if observer else 0.0
    # (register, SI gain, integer units per SI unit, source (field, value, gain per value),
    #  unit of the field)
    specs = [
        ("kp", kp, T * 2.0**16, kp_src, "[1/s]"),
        ("ki", ki, T**2 * 2.0**16, ki_src, "[1/s^2]"),
        ("kii", kii, T**3 * 2.0**16, kii_src, "[1/s^3]"),
        (
            "kff",
            kff_value,
            pp * T**2 * angle_per_rad * 2.0**16 * ifs / 2.0**15,
            ("kt_over_j_est * feedforward", kff_value, 1.0),
            "[rad/s^2/A]",
        ),
        (
            "kvp",
            cfg.velocity_kvp,
            TWO_PI * cfg.isr_hz / (2.0**32 * pp) * 2.0**15 / ifs,
            ("velocity_kvp", cfg.velocity_kvp, 1.0),
            "[A s/rad]",
        ),
    ]
    ideal, gains = {}, {}
    for reg, value, per_unit, (field, src_value, per_src), unit in specs:
        g = value * per_unit
        per = per_unit * per_src if per_src is not None else None
        m, s, gq = quantize_gain(g, field, src_value, per, unit if per_src == 1.0 else "")
        p[reg + "_m"], p[reg + "_s"] = m, s
        ideal[reg] = g
        gains[reg] = gq / per_unit
    # Cross product (Q31 amplitude) -> angle LSB: 1 / (pi * amp_nominal).
    g = 1.0 / (math.pi * cfg.amp_nominal)
    m, s, gq = quantize_gain(
        g, "amp_nominal", cfg.amp_nominal, 1.0 / math.pi, "[fraction of ADC FS]", inverse=True
    )
    p["kx_m"], p["kx_s"] = m, s
    ideal["kx"] = g
    gains["kx"] = 1.0 / (math.pi * gq)
    # KVI acts on the integrator in Q31 current: kvp * KVI * T * 2^16.
    g = ideal["kvp"] * cfg.velocity_kvi * t_vel * 2.0**16
    per = ideal["kvp"] * t_vel * 2.0**16
    m, s, gq = quantize_gain(g, "velocity_kvi", cfg.velocity_kvi, per, "[1/s]")
    p["kvi_m"], p["kvi_s"] = m, s
    ideal["kvi"] = g
    gains["kvi"] = gq / per
    # Decoupling: (a_dist >> 8) in Q8 acc -> Q15 current.
    per = 2.0**-8 / angle_per_rad * cfg.isr_hz**2 / pp * 2.0**15 / ifs
    g = per / cfg.kt_over_j_est if cfg.decoupling else 0.0
    value = cfg.kt_over_j_est if cfg.decoupling else 0.0
    m, s, gq = quantize_gain(g, "kt_over_j_est", value, per, "[rad/s^2/A]", inverse=True)
    p["kdec_m"], p["kdec_s"] = m, s
    ideal["kdec"] = g
    # Decoupling filter: alpha * 2^8, alpha = 1 - exp(-2 pi f T_vel).
    alpha = 1.0 - math.exp(-TWO_PI * cfg.decoupling_filter_hz * t_vel)
    g = alpha * 2.0**8 if cfg.decoupling else 0.0
    # alpha is computed as 1 - exp(-x): below x = 2^-50 it is 0 or a few ulp of 1.
    f_lo = max(-math.log1p(-GAIN_MIN / 2.0**8), 2.0**-50) / (TWO_PI * t_vel)
    m, s, gq = quantize_gain(
        g,
        "decoupling_filter_hz",
        cfg.decoupling_filter_hz if cfg.decoupling else 0.0,
        None,
        "[Hz]",
        bounds=(f_lo, None),
    )
    p["kdf_m"], p["kdf_s"] = m, s
    ideal["kdf"] = g
    return ideal, gains


def _limits(cfg, p):
    """The current limit, amplitude and tracking fault thresholds."""
    ifs = cfg.current_scale_a
    i_lim = round(cfg.current_limit_a / ifs * 2**15)
    _need(
        1 <= i_lim <= 32768,  # the full scale itself is allowed and held at 32767
        "current_limit_a",
        cfg.current_limit_a,
        f"{ifs / 2**15:.3g}..{ifs:.3g} A",
        ifs / 2**15,
        ifs,
    )
    p["i_lim"] = min(i_lim, 32767)
    p["amp2_low"] = min(2**31 - 1, round(cfg.amp_low_fraction**2 * 2**31))
    p["amp2_high"] = min(2**31 - 1, round(cfg.amp_high_fraction**2 * 2**31))
    trk = round(cfg.tracking_fault_deg / 360.0 * 2**32)
    _need(
        1 <= trk <= 2**31 - 1,
        "tracking_fault_deg",
        cfg.tracking_fault_deg,
        "0 < deg < 180",
        360.0 / 2**32,
        180.0 - 360.0 / 2**32,
    )
    p["track_lim"] = trk


def compensation_on(cfg):
    """Whether the compensation stage runs: any of its four settings is not neutral."""
    return (
        cfg.comp_offset_sin,
        cfg.comp_offset_cos,
        cfg.comp_gain_cos,
        cfg.comp_quadrature_deg,
    ) != (
        0.0,
        0.0,
        1.0,
        0.0,
    )


def _offset_q31(name, f):
    """An offset (fraction of ADC full scale) in Q31, rounded half to even; GainError
    naming ``name`` unless it is finite and in [-1, 1 - 2^-31]."""
    ok = math.isfinite(f) and -1.0 <= f and round(f * 2.0**31) <= 2**31 - 1
    _need(ok, name, f, "-1 <= offset < 1 (fraction of ADC full scale, Q31)", -1.0, 1.0 - 2.0**-31)
    return int(round(f * 2.0**31))


def _compensation(cfg, p):
    """The compensation registers (``firmware_model.compensation``); returns (ideal
    integer-unit values, quantised SI).  Neutral settings leave ``comp_mode`` 0 and every
    compensation register 0: the registers of a run without compensation are unchanged."""
    if not compensation_on(cfg):
        return {"comp_off_sin": 0.0, "comp_off_cos": 0.0, "comp_kc": 1.0, "comp_kq": 0.0}, {
            "comp_offset_sin": 0.0,
            "comp_offset_cos": 0.0,
            "comp_gain_cos": 1.0,
            "comp_quadrature_deg": 0.0,
        }
    q_deg, g = cfg.comp_quadrature_deg, cfg.comp_gain_cos
    _need(
        math.isfinite(q_deg) and abs(q_deg) < 90.0,
        "comp_quadrature_deg",
        q_deg,
        "|deg| < 90 (electrical)",
        -90.0,
        90.0,
    )
    _need(math.isfinite(g) and g > 0.0, "comp_gain_cos", g, "> 0", 0.0)
    p["comp_mode"] = R.COMP_ON
    p["comp_off_sin"] = _offset_q31("comp_offset_sin", cfg.comp_offset_sin)
    p["comp_off_cos"] = _offset_q31("comp_offset_cos", cfg.comp_offset_cos)
    q = math.radians(q_deg)
    kc = g / math.cos(q)
    m, s, kc_q = quantize_gain(kc, "comp_gain_cos", g, 1.0 / math.cos(q), "")
    p["comp_kc_m"], p["comp_kc_s"] = m, s
    kq = math.tan(q)
    q_lo = math.degrees(math.atan(GAIN_MIN))
    m, s, kq_q = quantize_gain(kq, "comp_quadrature_deg", q_deg, None, "[deg]", bounds=(q_lo, 90))
    p["comp_kq_m"], p["comp_kq_s"] = m, s
    q_q = math.atan(kq_q)
    ideal = {
        "comp_off_sin": cfg.comp_offset_sin * 2.0**31,
        "comp_off_cos": cfg.comp_offset_cos * 2.0**31,
        "comp_kc": kc,
        "comp_kq": kq,
    }
    si = {
        "comp_offset_sin": int(p["comp_off_sin"]) / 2.0**31,
        "comp_offset_cos": int(p["comp_off_cos"]) / 2.0**31,
        "comp_gain_cos": kc_q * math.cos(q_q),
        "comp_quadrature_deg": math.degrees(q_q),
    }
    return ideal, si


def compile_params(cfg):
    """Compile ``cfg`` to registers.  Raises GainError naming the FirmwareConfig field.

    Five steps: ``_validate`` (settings the firmware cannot use), ``_modes`` (mode and
    size registers), ``_gains`` (loop placement, stability and every mantissa/shift gain),
    ``_limits`` (current limit and fault thresholds) and ``_compensation`` (the resolver
    compensation: ``comp_off_* = round(f * 2^31)`` Q31, checked in [-1, 1 - 2^-31];
    ``comp_kc = comp_gain_cos / cos(q)`` and ``comp_kq = tan(q)`` as mantissa/shift gains,
    ``quantize_gain``; all 0 when the settings are neutral).

    Scaling and overflow
    --------------------
    Input: SI settings (float64).  Gain registers ``*_m`` / ``*_s``: int32 mantissa and
    shift 0..62 from ``gains.quantize_gain`` (mantissa rounded half to even, out-of-range
    gains raise GainError, never saturate).  The other integer registers are rounded with
    Python's ``round`` (round half to even): ``i_lim = round(I_lim / I_FS * 2^15)`` (Q15
    current), checked 1..32768 (GainError outside) and then held at 32767 at most (full
    scale saturates to 32767); ``amp2_low`` / ``amp2_high = round(fraction^2 * 2^31)``
    (Q31 of FS^2), clamped to 2^31 - 1 at the top; ``track_lim = round(deg / 360 * 2^32)``
    (angle LSB), checked 1..2^31 - 1 (GainError outside).  ``log2_n`` (of a power of two)
    and ``n_phases`` (a ratio checked to be within 1e-9 of an integer) are rounded to those
    integers.  The demodulation reference: ``demod_reference``.
    """
    _validate(cfg)
    p = R.new_params()
    _modes(cfg, p)
    ideal, gains = _gains(cfg, p)
    _limits(cfg, p)
    comp_ideal, comp_si = _compensation(cfg, p)
    ideal.update(comp_ideal)
    ifs = cfg.current_scale_a
    gains_si = {
        "kp": gains["kp"],
        "ki": gains["ki"],
        "kii": gains["kii"],
        "kt_over_j": gains["kff"] / cfg.feedforward if cfg.feedforward else 0.0,
        "kt_over_j_ff": gains["kff"],
        "velocity_kvp": gains["kvp"],
        "velocity_kvi": gains["kvi"],
        "current_limit_a": p["i_lim"] * ifs / 2**15,
        "amp_nominal": gains["kx"],
        **comp_si,
    }
    if cfg.rdc != "observer":
        gains_si["kt_over_j"] = 0.0
    tables = (demod_reference(cfg), ATAN_TABLE, SIN_TABLE, ATAN2_COEFS_Q31, ATAN2_COEFS_Q15)
    return Compiled(p, tables, gains_si, ideal, register_scales(cfg), cfg)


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
