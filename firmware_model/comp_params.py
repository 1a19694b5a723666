"""The parameter compiler's resolver-compensation registers (the stage itself is
:mod:`firmware_model.compensation`)."""

import math

from firmware_model import registers as R
from firmware_model.gains import GAIN_MIN, GainError, quantize_gain

__all__ = ["compensation_on", "compensation_registers"]


def need(cond, field, value, allowed, lo=None, hi=None):
    """Raise ``GainError(field, value, allowed, lo, hi)`` unless ``cond``.

    Parameters
    ----------
    cond : bool
        The condition that must hold.
    field : str
        The FirmwareConfig field named in the error.
    value : object
        Its value.
    allowed : str
        What is allowed.
    lo, hi : float or None
        The range's ends, if it has them.
    """
    if not cond:
        raise GainError(field, value, allowed, lo, hi)


def compensation_on(cfg):
    """Whether the compensation stage runs: any of its four settings is not neutral.

    Parameters
    ----------
    cfg : firmware_model.params.FirmwareConfig
        Reads ``comp_offset_sin``, ``comp_offset_cos``, ``comp_gain_cos`` and
        ``comp_quadrature_deg``.
    """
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
    need(ok, name, f, "-1 <= offset < 1 (fraction of ADC full scale, Q31)", -1.0, 1.0 - 2.0**-31)
    return int(round(f * 2.0**31))


def compensation_registers(cfg, p):
    """Write the compensation registers (``firmware_model.compensation``) into ``p``.

    Neutral settings leave ``comp_mode`` 0 and every compensation register 0: the
    registers of a run without compensation are unchanged.

    Parameters
    ----------
    cfg : firmware_model.params.FirmwareConfig
        Reads ``comp_offset_sin``, ``comp_offset_cos`` (fractions of ADC full scale),
        ``comp_gain_cos`` and ``comp_quadrature_deg`` [deg, electrical].
    p : numpy.void
        The parameter record (``registers.PARAM_DTYPE``), written in place.

    Returns
    -------
    (ideal, si) : tuple of dict
        The unquantised integer-unit values and the quantised settings in SI.

    Raises
    ------
    GainError
        Naming the FirmwareConfig field that cannot be represented.

    Scaling and overflow
    --------------------
    ``comp_off_* = round(f * 2^31)`` (Q31, round half to even), checked in
    [-1, 1 - 2^-31] (GainError outside, never saturated); ``comp_kc = comp_gain_cos /
    cos(q)`` and ``comp_kq = tan(q)`` as mantissa/shift gains (``gains.quantize_gain``:
    int32 mantissa rounded half to even, out-of-range gains raise GainError).
    """
    if not compensation_on(cfg):
        return {"comp_off_sin": 0.0, "comp_off_cos": 0.0, "comp_kc": 1.0, "comp_kq": 0.0}, {
            "comp_offset_sin": 0.0,
            "comp_offset_cos": 0.0,
            "comp_gain_cos": 1.0,
            "comp_quadrature_deg": 0.0,
        }
    q_deg, g = cfg.comp_quadrature_deg, cfg.comp_gain_cos
    need(
        math.isfinite(q_deg) and abs(q_deg) < 90.0,
        "comp_quadrature_deg",
        q_deg,
        "|deg| < 90 (electrical)",
        -90.0,
        90.0,
    )
    need(math.isfinite(g) and g > 0.0, "comp_gain_cos", g, "> 0", 0.0)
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
