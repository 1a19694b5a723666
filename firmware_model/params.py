"""The parameter compiler: SI settings to parameter registers, and back.

``compile_params(cfg)`` turns a ``FirmwareConfig`` (engineering units) into
the integer parameter record the ISR reads, the tables it needs, and a report
of the gains the firmware really uses (after quantisation) in SI units.

One job a module: the tracking-loop model and the bandwidth placement are in
:mod:`firmware_model.loop_model`, the sample instants and the demodulation reference in
:mod:`firmware_model.sampling`, the register-to-SI factors in :mod:`firmware_model.scales`;
their names are importable from here too (the C twin's tools, the benches and the tests
use ``firmware_model.params``).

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

import math
from dataclasses import dataclass

import numpy as np

from firmware_model import registers as R
from firmware_model.cmsis import ATAN2_COEFS_Q15, ATAN2_COEFS_Q31
from firmware_model.comp_params import compensation_on, compensation_registers
from firmware_model.comp_params import need as _need
from firmware_model.cordic import ATAN_TABLE
from firmware_model.gains import GAIN_MIN, GainError, quantize_gain
from firmware_model.loop_model import (
    BW_PER_OMEGA_N,
    TWO_PI,
    derived_gains,
    tracking_loop,
    tracking_poles,
    tracking_response,
)
from firmware_model.sampling import demod_reference, sample_offset, sample_offsets
from firmware_model.scales import register_scales, velocity_to_reg
from firmware_model.trig import SIN_TABLE

__all__ = [
    "ANGLE_MODES",
    "BW_PER_OMEGA_N",
    "ERROR_MODES",
    "INT_LIMITS",
    "RDC_MODES",
    "TWO_PI",
    "Compiled",
    "FirmwareConfig",
    "GainError",
    "compensation_on",
    "compile_params",
    "demod_reference",
    "derived_gains",
    "register_scales",
    "sample_offset",
    "sample_offsets",
    "tracking_loop",
    "tracking_poles",
    "tracking_response",
    "velocity_to_reg",
]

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
    (``rdc.scenario.schema``) declares the defaults and ``rdc.scenario.firmware_map``
    builds this record.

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


def compile_params(cfg):
    """Compile ``cfg`` to registers.  Raises GainError naming the FirmwareConfig field.

    Five steps: ``_validate`` (settings the firmware cannot use), ``_modes`` (mode and
    size registers), ``_gains`` (loop placement, stability and every mantissa/shift gain),
    ``_limits`` (current limit and fault thresholds) and ``compensation_registers`` (the resolver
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

    Parameters
    ----------
    cfg : FirmwareConfig
        The settings in engineering units.

    Returns
    -------
    Compiled
        Registers, tables, quantised gains (SI), ideal gains and scales.

    Raises
    ------
    GainError
        Naming the FirmwareConfig field the firmware cannot represent.
    """
    _validate(cfg)
    p = R.new_params()
    _modes(cfg, p)
    ideal, gains = _gains(cfg, p)
    _limits(cfg, p)
    comp_ideal, comp_si = compensation_registers(cfg, p)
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
