"""Fixed-point range analysis: the collected ranges as a table, the word-length proposal,
the worst case over a sweep, and the fixed-point error against the float twin.

The collection itself is ``rdc.sim.ranges`` (``run.ranges = true``); this module turns its
plain data (``summary.json["ranges"]``) into rows a firmware engineer reads, and the
writers of ``rdc.io.ranges_report`` put them into ranges.md/json/csv and bits.png.
"""

import math

import numpy as np

from firmware_model.reference import new_reference_state, run_reference
from firmware_model.registers import STATE_FIELDS
from rdc.scenario import ScenarioError
from rdc.sim import ranges as rg

CONTAINERS = (16, 32, 64)
RPM = 30.0 / math.pi
FIELDS = {f[0]: f for f in STATE_FIELDS}
# Fraction bits of a register format (an angle: 32 bits of a turn).
FRAC_BITS = {"Q0": 0, "Q15": 15, "Q16": 16, "Q31": 31, "Q31*K": 31, "angle": 32}
WORD_LENGTHS = (8, 64)
MARGIN_BITS = (0, 16)


def signed_bits(v):
    """Bits of the smallest two's-complement word holding the integer ``v`` (0: 1).

    Parameters
    ----------
    v : int
        The value.
    """
    v = int(v)
    return (v if v >= 0 else ~v).bit_length() + 1


def range_bits(lo, hi):
    """Signed bits holding every integer of ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : int
        The range's ends (``lo <= hi``).
    """
    return max(signed_bits(lo), signed_bits(hi))


def lsb_si(name, scales):
    """``(factor, unit)``: one LSB of register ``name`` in SI (None: dimensionless).

    Parameters
    ----------
    name : str
        A register name (``firmware_model.registers``).
    scales : dict
        The register LSB -> SI factors (``compiled.scales``).
    """
    _, _, fmt, unit, _, _ = FIELDS[name]
    frac = FRAC_BITS.get(fmt)
    if unit == "cur":
        return scales["cur_a"] * 2.0 ** (15 - frac), "A"
    if unit in ("ADC FS", "ADC FS^2"):
        return 2.0**-frac, unit
    if fmt == "angle":
        per = scales["angle_rad_mech"] if unit == "mech" else scales["angle_rad_elec"]
        return per * 180.0 / math.pi * 60.0, f"arcmin ({unit})"
    if unit == "vel":
        return scales["vel_rad_s"] * RPM, "rpm"
    if unit == "acc":
        return scales["acc_rad_s2"], "rad/s^2"
    if unit == "angle LSB/ISR":
        return scales["vel_rad_s"] * RPM * 2.0**16, "rpm"
    if name == "prd_frac":
        return scales["angle_rad_elec"] * 2.0**-16 * 180.0 / math.pi * 60.0, "arcmin (elec)"
    return None, unit


def check_options(margin_bits, word_length):
    """Refuse (exit 2) a margin or word length outside what the proposal supports.

    Parameters
    ----------
    margin_bits : int
        Headroom bits the proposal adds.
    word_length : int or None
        Word length W of the proposal [bit] (None: standard containers only).
    """
    lo, hi = MARGIN_BITS
    if not (isinstance(margin_bits, int) and lo <= margin_bits <= hi):
        raise ScenarioError("--margin-bits", margin_bits, f"an integer in {lo}..{hi} [bit]")
    lo, hi = WORD_LENGTHS
    if word_length is not None and not (isinstance(word_length, int) and lo <= word_length <= hi):
        raise ScenarioError("--word-length", word_length, f"an integer in {lo}..{hi} [bit]")


def proposal(name, lo, hi, margin_bits, word_length, lsb):
    """The proposal for register ``name`` observed in ``[lo, hi]`` [LSB].

    Returns ``(text, detail)``: the smallest standard container (int16/int32/int64) at the
    register's LSB holding the range plus ``margin_bits``; with ``word_length`` W the
    shift ``s`` of the LSB (``detail["lsb_shift"]``: > 0 coarser, < 0 finer) such that
    ``[lo >> s, hi >> s]`` fits in ``W - margin_bits`` bits, its fraction length and the
    resolution that costs.  Registers whose range the algorithm sets: not proposed.

    Parameters
    ----------
    name : str
        The register name.
    lo, hi : int
        Its observed range [LSB].
    margin_bits : int >= 0
        Headroom bits added to the range.
    word_length : int or None
        Word length W [bit] (None: the smallest standard container).
    lsb : tuple
        ``(factor, unit)`` of one LSB (:func:`lsb_si`).
    """
    kind = rg.SPECS[name][0]
    if kind != rg.VALUE:
        return f"({rg.KIND_NAMES[kind]}: set by the algorithm)", {"kind": rg.KIND_NAMES[kind]}
    fmt = FIELDS[name][2]
    if lo == hi == 0:
        return "(always 0 here: unused in this configuration)", {"kind": "unused"}
    need = range_bits(lo, hi) + margin_bits
    cont = next((c for c in CONTAINERS if c >= need), None)
    detail = {"kind": "value", "container": None if cont is None else f"int{cont}", "format": fmt}
    text = f"int{cont} {fmt}" if cont else f"> int64 ({need} bits)"
    if word_length is not None:
        s = range_bits(lo, hi) + margin_bits - word_length
        frac = FRAC_BITS.get(fmt)
        detail["lsb_shift"] = s
        detail["word_length"] = word_length
        detail["fits"] = word_length - margin_bits >= 1
        if frac is not None:
            detail["frac_bits"] = frac - s
        res = None if lsb[0] is None else lsb[0] * 2.0**s
        detail["lsb_si"] = res
        q = f"Q{frac - s}" if frac is not None else f"LSB x 2^{s}"
        text = f"{name} in {word_length} bits: {q}"
        if res is not None:
            text += f", 1 LSB = {res:.3g} {lsb[1]}"
        if not detail["fits"]:
            text += " (no room: W - margin < 1 bit)"
    return text, detail


def table(ranges, scales, margin_bits=1, word_length=None):
    """Rows (one dict a register) of the collected ``ranges`` (``rdc.sim.ranges.finish``
    data, or ``worst_case``), in register order.  ``scales``: the register LSB -> SI
    factors (``compiled.scales``).

    Parameters
    ----------
    ranges : dict
        The collected ranges (``rdc.sim.ranges.finish`` data or :func:`worst_case`).
    scales : dict
        The register LSB -> SI factors (``compiled.scales``).
    margin_bits : int >= 0
        Headroom bits of the proposals.
    word_length : int, optional
        Word length W of the proposals [bit].
    """
    rows = []
    for name, d in ranges["registers"].items():
        _, typ, fmt, unit, declared, _ = FIELDS[name]
        cont = rg.container_bits(name)
        lsb = lsb_si(name, scales)
        row = {"register": name, "container": f"int{cont}", "format": fmt, "unit": unit}
        row["declared"] = declared
        row["lsb_si"], row["si_unit"] = lsb
        row.update({k: d[k] for k in ("min", "max", "min_isr", "max_isr", "saturations")})
        row["wraps"] = d["wraps"]
        for k in ("min_scenario", "max_scenario"):
            if k in d:
                row[k] = d[k]
        row["hist"] = d["hist"]
        if d["min"] is None:
            row.update(bits_used=None, headroom_bits=None, headroom_clamp_bits=None)
            row["proposal"], row["proposal_detail"] = "-", {}
            rows.append(row)
            continue
        used = range_bits(d["min"], d["max"])
        row["bits_used"] = used
        row["headroom_bits"] = cont - used
        clamp = ranges.get("clamps", {}).get(name)
        row["clamp"] = clamp
        row["headroom_clamp_bits"] = None if clamp is None else range_bits(*clamp) - used
        row["min_si"] = None if lsb[0] is None else d["min"] * lsb[0]
        row["max_si"] = None if lsb[0] is None else d["max"] * lsb[0]
        row["proposal"], row["proposal_detail"] = proposal(
            name, d["min"], d["max"], margin_bits, word_length, lsb
        )
        rows.append(row)
    return rows


def telling(rows, n=8):
    """The rows with the least headroom first (data-dependent registers only).

    Parameters
    ----------
    rows : list of dict
        The rows of :func:`table`.
    n : int >= 1
        How many.
    """
    vals = [r for r in rows if rg.SPECS[r["register"]][0] == rg.VALUE and r["bits_used"]]
    return sorted(vals, key=lambda r: (r["headroom_bits"], r["register"]))[:n]


def with_clamps(ranges, params):
    """``ranges`` plus ``clamps``: each register's own clamp [LSB] under ``params``.

    Parameters
    ----------
    ranges : dict
        The collected ranges.
    params : numpy record
        The compiled firmware's parameter registers.
    """
    out = dict(ranges)
    out["clamps"] = {name: rg.clamp_limits(name, params) for name in ranges["registers"]}
    return out


def worst_case(per_scenario):
    """The extremes over a sweep's scenarios: ``per_scenario``: ``[(index, ranges)]``.
    Each register's min and max over every scenario, with the scenario index and ISR that
    reached it first (lowest index on a tie), the saturations and wraps summed and the
    histograms added (counts of ISRs over all scenarios).

    Parameters
    ----------
    per_scenario : list of (int, dict)
        ``(scenario index, ranges)`` of every scenario.
    """
    regs = {}
    total = 0
    for idx, rs in per_scenario:
        total += rs["isr_count"]
        for name, d in rs["registers"].items():
            w = regs.get(name)
            if w is None:
                w = regs[name] = {
                    "min": None,
                    "max": None,
                    "min_isr": None,
                    "max_isr": None,
                    "min_scenario": None,
                    "max_scenario": None,
                    "saturations": 0,
                    "wraps": 0,
                    "hist": [0] * len(d["hist"]),
                }
            if d["min"] is not None and (w["min"] is None or d["min"] < w["min"]):
                w["min"], w["min_isr"], w["min_scenario"] = d["min"], d["min_isr"], idx
            if d["max"] is not None and (w["max"] is None or d["max"] > w["max"]):
                w["max"], w["max_isr"], w["max_scenario"] = d["max"], d["max_isr"], idx
            w["saturations"] += d["saturations"]
            w["wraps"] += d["wraps"]
            w["hist"] = [a + b for a, b in zip(w["hist"], d["hist"], strict=True)]
    return {"isr_count": total, "scenarios": len(per_scenario), "registers": regs}


# Registers the float twin does not model (it has no CORDIC gain K).
NOT_IN_TWIN = ("cordic_mag",)
# Angle registers: their difference to the float twin is taken modulo one turn.
ANGLES = tuple(n for n, f in FIELDS.items() if f[2] == "angle")


def against_float(result, scales):
    """The float twin on exactly the fixed-point run's ISR inputs (open loop), and per
    register the difference fixed - float in LSB of the fixed-point register.

    ``result``: a ``run.decimate = 1`` run with registers and inputs recorded.  Returns
    ``{name: {max_lsb, rms_lsb, max_isr}, "consequences": {...}}``: the angle estimate
    (``prd``) error [arcmin], the velocity estimate (``v_o``) error [rpm rms] and the
    current command (``i_cmd``) error [A rms].

    Parameters
    ----------
    result : rdc.sim.driver.Result
        The fixed-point run.
    scales : dict
        The register LSB -> SI factors (``compiled.scales``).
    """
    inp = result.extra["inputs"]
    fx = result.regs
    ref, _ = run_reference(
        result.model.compiled,
        inp["adc_sin"],
        inp["adc_cos"],
        inp["i_fb"],
        inp["v_cmd"],
        new_reference_state(),
    )
    out = {}
    diffs = {}
    for name in rg.REG_NAMES:
        if rg.SPECS[name][0] not in (rg.VALUE, rg.WRAP) or name in NOT_IN_TWIN:
            continue
        d = fx[name].astype(np.float64) - ref[name]
        if name in ANGLES:
            d = (d + 2.0**31) % 2.0**32 - 2.0**31
        diffs[name] = d
        a = np.abs(d)
        i = int(np.argmax(a)) if a.size else 0
        out[name] = {
            "max_lsb": float(a[i]) if a.size else 0.0,
            "rms_lsb": float(np.sqrt(np.mean(d * d))) if a.size else 0.0,
            "max_isr": i,
        }
    arcmin = scales["angle_rad_elec"] * 180.0 / math.pi * 60.0
    out["consequences"] = {
        "angle_error_arcmin_max": float(np.max(np.abs(diffs["prd"]))) * arcmin,
        "angle_error_arcmin_rms": float(np.sqrt(np.mean(diffs["prd"] ** 2))) * arcmin,
        "velocity_error_rpm_rms": float(np.sqrt(np.mean(diffs["v_o"] ** 2)))
        * scales["vel_rad_s"]
        * RPM,
        "current_error_a_rms": float(np.sqrt(np.mean(diffs["i_cmd"] ** 2))) * scales["cur_a"],
    }
    return out


# One-at-a-time ideal settings of each quantisation source (--budget): (source, setting,
# overrides, reference) -- reference: False the fixed-point firmware, True the whole
# arithmetic as the float twin, "gains" the float twin with the firmware's quantised gains
# against the float twin with the ideal gains.
BUDGET_SOURCES = (
    ("ADC resolution", "adc.bits = 16", ["adc.bits=16"], False),
    ("CORDIC", "firmware.cordic_iterations = 30", ["firmware.cordic_iterations=30"], False),
    ("whole arithmetic", "float twin", [], True),
    ("gain quantisation", "float twin, ideal gains", [], "gains"),
)


def budget(sc_of, simulate_metrics):
    """Where the angle error and the velocity noise come from: the scenario as given, then
    each source at its ideal setting alone.  ``sc_of(overrides)``: the resolved scenario
    with ``overrides``; ``simulate_metrics(sc, reference, gains)``: its summary metrics.
    Each row: ``angle_error_arcmin_rms`` (tracking error, second half of the run),
    ``velocity_noise_rpm_rms`` (v_est - omega) and each one's share: the fraction of the
    as-given figure that the ideal setting removes (None where the scenario does not
    allow it: CORDIC iterations without the CORDIC), ``(as given - ideal) / as given``.

    The gain quantisation row: the float twin (``firmware_model.reference``) run twice
    closed loop on the same scenario, once with the fixed-point firmware's quantised
    mantissa/shift gains (``reference_params(..., gains="quantised")``: every loop gain,
    the compensation's ``comp_kc``/``comp_kq`` when on) and once with the ideal
    (unquantised) gains; its figures are the quantised-gains run's and its share is
    ``(figure with quantised gains - figure with ideal gains) / as-given figure`` (the
    as-given figure: the fixed-point firmware's), what the gains' rounding alone costs,
    without the rest of the fixed-point arithmetic.

    Parameters
    ----------
    sc_of : callable
        ``sc_of(overrides)`` -> the resolved scenario with ``overrides``.
    simulate_metrics : callable
        ``simulate_metrics(sc, reference, gains)`` -> its summary metrics
        (``reference``: the float twin; ``gains``: its gains, ``"ideal"`` or
        ``"quantised"``).
    """
    arcmin = 180.0 / math.pi * 60.0
    base_sc = sc_of([])
    runs = {}

    def figures(ov, ref, gains="ideal"):
        key = (tuple(ov), ref, gains)
        if key not in runs:
            sc = base_sc if not ov else sc_of(ov)
            m = simulate_metrics(sc, ref, gains)
            runs[key] = m["err_rms"] * arcmin, m["v_ripple_rms"] * RPM
        return runs[key]

    a0, v0 = figures([], False)
    rows = [{"source": "as configured", "setting": "-", "angle_error_arcmin_rms": a0}]
    rows[0].update(velocity_noise_rpm_rms=v0, angle_share=None, velocity_share=None)
    for source, setting, ov, ref in BUDGET_SOURCES:
        row = {"source": source, "setting": setting}
        if source == "CORDIC" and base_sc["firmware"]["angle"] != "cordic":
            row.update(angle_error_arcmin_rms=None, velocity_noise_rpm_rms=None)
            row.update(angle_share=None, velocity_share=None, setting="n/a (no CORDIC)")
            rows.append(row)
            continue
        if ref == "gains":
            a, v = figures(ov, True, "quantised")
            a_i, v_i = figures(ov, True)
            da, dv = a - a_i, v - v_i
        else:
            a, v = figures(ov, ref)
            da, dv = a0 - a, v0 - v
        row.update(angle_error_arcmin_rms=a, velocity_noise_rpm_rms=v)
        row["angle_share"] = da / a0 if a0 > 0 else None
        row["velocity_share"] = dv / v0 if v0 > 0 else None
        rows.append(row)
    return rows
