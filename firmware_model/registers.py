"""The firmware's register layout: one place that says width, format, unit and range.

Two numpy structured dtypes, field for field the C structs of the firmware:

* ``STATE_DTYPE`` -- the registers the ISR updates (``fw_state_t`` in C).
* ``PARAM_DTYPE`` -- the parameter registers the parameter compiler writes
  (``fw_params_t`` in C); the ISR only reads them.

A register is ``s['prd']`` in Python, ``s.prd`` in a jitted kernel and
``s->prd`` in C.  ``docs/registers.md`` is generated from the tables below
(``register_map_markdown``) and a test keeps it in step.

Units used throughout
---------------------
* ``angle``: binary angle, 2^32 counts per electrical turn (int32 storage,
  wraps by design), 1 LSB = 2*pi/2^32 rad.
* ``vel``: angle LSB per ISR period, with 16 fractional bits (Q16), held in
  int64; 1 LSB = 2^-16 * 2*pi/2^32 * f_isr rad/s (electrical).
* ``acc``: angle LSB per ISR period squared, Q16, int64.
* ``cur``: Q15 fraction of the current scale ``I_FS`` (the power stage's
  full scale, ``plant.current_limit_a``).
* ``amp``: Q31 fraction of the ADC full scale (bipolar peak).
* gains are a mantissa ``*_m`` (int32) and a right shift ``*_s`` (0..62):
  ``y = shr_round(x * m, s)`` (see ``firmware_model.gains``).
"""

import numpy as np

# Limits of the int64 velocity / acceleration registers: +-2^46 in Q16, i.e.
# +-2^30 angle LSB per ISR (a quarter turn per ISR), far beyond any real speed,
# and small enough that sums of two such values and the gain products cannot
# overflow int64.
VEL_LIMIT = 2**46
ACC_LIMIT = 2**46

# Fault flag bits of STATE.faults (latched: the ISR sets, never clears).
FAULT_AMP_LOW = 1  # sin^2 + cos^2 below threshold: loss of signal, broken wire
FAULT_AMP_HIGH = 2  # sin^2 + cos^2 above threshold or an ADC sample at a rail
FAULT_TRACKING = 4  # |P_RES - P_RD| above the tracking threshold
FAULT_NAMES = {FAULT_AMP_LOW: "amp_low", FAULT_AMP_HIGH: "amp_high", FAULT_TRACKING: "tracking"}

# Mode codes (PARAM.rdc_mode, angle_mode, error_mode, demod_mode, comp_mode).
RDC_TRADITIONAL = 0
RDC_OBSERVER = 1
ANGLE_CORDIC = 0
ANGLE_CMSIS_Q31 = 1
ANGLE_CMSIS_Q15 = 2
ERROR_ATAN2 = 0
ERROR_CROSS = 1
DEMOD_RECTIFY = 0  # one sample per ISR at the carrier peak/trough, sign rectified
DEMOD_CORRELATE = 1  # N samples per ISR, synchronous correlation with the reference
COMP_ON = 1  # offsets, COS gain and quadrature corrected (firmware_model.compensation)

# Most carrier phases M of the demodulation reference table (M x N samples per ISR: what
# the registers and the C structs hold, and what check_params accepts).
MAX_PHASES = 64
# The ratios M = isr_hz / excitation_hz the parameter compiler writes: every ISR must see a
# carrier peak (one sample) or half a carrier period (several samples).
CARRIER_RATIOS = (1, 2)

# (name, numpy type, format, unit, range, meaning)
STATE_FIELDS = [
    ("isr_count", np.int64, "Q0", "ISR", "0..2^63-1 (wraps)", "ISRs executed since reset"),
    ("phase", np.int32, "Q0", "-", "0..M-1", "carrier phase index of this ISR (isr_count mod M)"),
    ("adc_sin", np.int32, "Q15", "ADC FS", "int16", "last SIN sample, mid-scale removed, Q15"),
    ("adc_cos", np.int32, "Q15", "ADC FS", "int16", "last COS sample, mid-scale removed, Q15"),
    ("dc_sin", np.int32, "Q31", "ADC FS", "int32", "DC-offset estimate of SIN (if enabled)"),
    ("dc_cos", np.int32, "Q31", "ADC FS", "int32", "DC-offset estimate of COS (if enabled)"),
    ("sin_res", np.int32, "Q31", "ADC FS", "int32", "demodulated sin(P_RES) (amplitude-scaled)"),
    ("cos_res", np.int32, "Q31", "ADC FS", "int32", "demodulated cos(P_RES) (amplitude-scaled)"),
    ("amp2", np.int32, "Q31", "ADC FS^2", "0..2^31-1", "sin_res^2 + cos_res^2, saturated"),
    ("pres", np.int32, "angle", "elec", "int32 (wraps)", "measured angle P_RES from atan2"),
    ("cordic_mag", np.int64, "Q31*K", "ADC FS", ">= 0", "CORDIC magnitude (0 unless cordic)"),
    ("err", np.int32, "angle", "elec", "int32", "tracking error P_RES - P_RD (detector output)"),
    ("prd", np.int32, "angle", "elec", "int32 (wraps)", "position estimate P_RD (for next ISR)"),
    ("prd_frac", np.int32, "Q16", "angle LSB", "0..65535", "fraction of P_RD below 1 LSB"),
    ("p_mech", np.int32, "angle", "mech", "int32 (wraps)", "mechanical angle (P_RD / pole pairs)"),
    ("p_mech_rem", np.int32, "Q0", "angle LSB", "0..pp-1", "remainder of the / pole-pairs"),
    ("v_int", np.int64, "Q16", "vel", "+-2^46", "first integrator (V_int; V_RD - K_P e)"),
    ("v_o", np.int64, "Q16", "vel", "+-2^46", "velocity estimate V_RD / V_O (elec)"),
    ("a_int", np.int64, "Q16", "acc", "+-2^46", "K_IIRD integrator (observer only)"),
    ("kpe_prev", np.int64, "Q16", "vel", "+-2^48", "K_P e of the previous ISR (for T_DO)"),
    ("a_dist", np.int64, "Q16", "acc", "+-2^46", "compensator output = T_DO / J_est (elec)"),
    ("a_dist_f", np.int64, "Q16", "acc", "+-2^46+2^8", "a_dist low-pass filtered for decoupling"),
    ("a_ff", np.int64, "Q16", "acc", "+-2^46", "feed-forward (K_T/J)_est * I_F (elec)"),
    ("a_o", np.int64, "Q16", "acc", "+-2^46", "observed acceleration A_O (elec)"),
    ("i_fb", np.int32, "Q15", "cur", "int16", "torque current feedback I_F (ISR input)"),
    ("v_cmd", np.int64, "Q16", "vel", "+-2^46", "velocity command (ISR input, elec)"),
    ("v_err", np.int32, "Q0", "angle LSB/ISR", "int32", "velocity error, saturated to int32"),
    ("i_p", np.int32, "Q15", "cur", "int32", "velocity PI proportional part, saturated"),
    ("i_int", np.int64, "Q31", "cur", "+-i_lim<<16", "velocity PI integrator (Q15 + 16 bits)"),
    ("i_dec", np.int32, "Q15", "cur", "int32", "decoupling current T_DO / K_T (0 if off)"),
    ("i_cmd", np.int32, "Q15", "cur", "+-i_lim", "current command (ISR output)"),
    ("vel_phase", np.int32, "Q0", "ISR", "0..15", "ISRs since the velocity loop last ran"),
    ("faults", np.int32, "bits", "-", "0..7", "latched fault flags (FAULT_*)"),
    ("sat_adc", np.int32, "Q0", "events", "0..2^31-1", "ADC samples at a rail"),
    (
        "sat_demod",
        np.int32,
        "Q0",
        "events",
        "0..2^31-1",
        "ISRs with a demodulator (or compensation) output saturated",
    ),
    ("sat_vel", np.int32, "Q0", "events", "0..2^31-1", "velocity register clamps"),
    ("sat_acc", np.int32, "Q0", "events", "0..2^31-1", "acceleration register clamps"),
    (
        "sat_cur",
        np.int32,
        "Q0",
        "events",
        "0..2^31-1",
        "ISRs with the current command at its limit",
    ),
    (
        "sin_demod",
        np.int32,
        "Q31",
        "ADC FS",
        "int32",
        "demodulator output before compensation (0 when comp_mode = 0; sin_res is it then)",
    ),
    (
        "cos_demod",
        np.int32,
        "Q31",
        "ADC FS",
        "int32",
        "demodulator output before compensation (0 when comp_mode = 0; cos_res is it then)",
    ),
]

PARAM_FIELDS = [
    ("rdc_mode", np.int32, "enum", "-", "0..1", "0 traditional (Fig. 4), 1 observer (Fig. 6b)"),
    ("angle_mode", np.int32, "enum", "-", "0..2", "0 CORDIC, 1 arm_atan2_q31, 2 arm_atan2_q15"),
    ("cordic_iter", np.int32, "Q0", "-", "1..30", "CORDIC iterations"),
    ("error_mode", np.int32, "enum", "-", "0..1", "0 wrapped atan2 difference, 1 cross product"),
    ("demod_mode", np.int32, "enum", "-", "0..1", "0 rectify (1 sample), 1 correlate (N)"),
    (
        "n_samples",
        np.int32,
        "Q0",
        "-",
        "1..16",
        "ADC samples per ISR per channel (N: 1, 2, 4, 8, 16)",
    ),
    ("log2_n", np.int32, "Q0", "-", "0..4", "log2(N)"),
    (
        "n_phases",
        np.int32,
        "Q0",
        "-",
        f"1..{MAX_PHASES}",
        f"ISRs per carrier period (M; the compiler writes {' or '.join(map(str, CARRIER_RATIOS))})",
    ),
    ("adc_bits", np.int32, "Q0", "bit", "8..16", "ADC resolution; code mid-scale 2^(bits-1)"),
    ("dc_removal", np.int32, "bool", "-", "0..1", "subtract the running DC estimate"),
    ("dc_shift", np.int32, "Q0", "-", "1..20", "DC estimator time constant 2^dc_shift samples"),
    ("pole_pairs", np.int32, "Q0", "-", "1..32", "resolver pole pairs (elec -> mech)"),
    ("kx_m", np.int32, "mant", "-", "+-2^31-1", "cross-product error to angle: mantissa"),
    ("kx_s", np.int32, "shift", "-", "0..62", "cross-product error to angle: shift"),
    ("kp_m", np.int32, "mant", "-", "+-2^31-1", "K_PRD * T: angle LSB -> vel (Q16): mantissa"),
    ("kp_s", np.int32, "shift", "-", "0..62", "K_PRD: shift"),
    ("ki_m", np.int32, "mant", "-", "+-2^31-1", "K_IRD * T^2: angle LSB -> acc (Q16): mantissa"),
    ("ki_s", np.int32, "shift", "-", "0..62", "K_IRD: shift"),
    (
        "kii_m",
        np.int32,
        "mant",
        "-",
        "+-2^31-1",
        "K_IIRD * T^3: angle LSB -> acc (Q16): mantissa",
    ),
    ("kii_s", np.int32, "shift", "-", "0..62", "K_IIRD: shift"),
    (
        "kff_m",
        np.int32,
        "mant",
        "-",
        "+-2^31-1",
        "(K_T/J)_est * ff * pp * T^2: cur -> acc: mantissa",
    ),
    ("kff_s", np.int32, "shift", "-", "0..62", "feed-forward: shift"),
    ("kvp_m", np.int32, "mant", "-", "+-2^31-1", "KVP: v_err (LSB/ISR) -> cur (Q15): mantissa"),
    ("kvp_s", np.int32, "shift", "-", "0..62", "KVP: shift"),
    ("kvi_m", np.int32, "mant", "-", "+-2^31-1", "KVP*KVI*T: v_err -> i_int (Q31): mantissa"),
    ("kvi_s", np.int32, "shift", "-", "0..62", "KVI: shift"),
    (
        "kdec_m",
        np.int32,
        "mant",
        "-",
        "+-2^31-1",
        "decoupling: a_dist_f>>8 -> cur (Q15): mantissa",
    ),
    ("kdec_s", np.int32, "shift", "-", "0..62", "decoupling: shift"),
    ("kdf_m", np.int32, "mant", "-", "0..2^31-1", "filter alpha * 2^8 (<= 2^(8+kdf_s)): mantissa"),
    ("kdf_s", np.int32, "shift", "-", "0..62", "decoupling filter: shift"),
    ("decoupling", np.int32, "bool", "-", "0..1", "subtract T_DO / K_T from the current command"),
    ("vel_div", np.int32, "Q0", "ISR", "1..16", "velocity loop runs every vel_div-th ISR"),
    ("i_lim", np.int32, "Q15", "cur", "1..32767", "current command limit"),
    ("amp2_low", np.int32, "Q31", "ADC FS^2", "int32", "amp2 below this: FAULT_AMP_LOW"),
    ("amp2_high", np.int32, "Q31", "ADC FS^2", "int32", "amp2 above this: FAULT_AMP_HIGH"),
    ("track_lim", np.int32, "angle", "elec", "1..2^31-1", "|err| above this: FAULT_TRACKING"),
    ("comp_mode", np.int32, "bool", "-", "0..1", "resolver compensation of sin_res/cos_res on"),
    ("comp_off_sin", np.int32, "Q31", "ADC FS", "int32", "envelope offset subtracted from SIN"),
    ("comp_off_cos", np.int32, "Q31", "ADC FS", "int32", "envelope offset subtracted from COS"),
    ("comp_kc_m", np.int32, "mant", "-", "+-2^31-1", "COS gain / cos(quadrature): mantissa"),
    ("comp_kc_s", np.int32, "shift", "-", "0..62", "COS gain / cos(quadrature): shift"),
    ("comp_kq_m", np.int32, "mant", "-", "+-2^31-1", "tan(quadrature), SIN -> COS: mantissa"),
    ("comp_kq_s", np.int32, "shift", "-", "0..62", "tan(quadrature): shift"),
]

# align=True: the same layout (padding included) as the C structs of firmware_model/c.
STATE_DTYPE = np.dtype([(f[0], f[1]) for f in STATE_FIELDS], align=True)
PARAM_DTYPE = np.dtype([(f[0], f[1]) for f in PARAM_FIELDS], align=True)
STATE_NAMES = tuple(f[0] for f in STATE_FIELDS)


def new_state():
    """A zeroed firmware state record (the state after reset)."""
    return np.zeros(1, STATE_DTYPE)[0]


def new_params():
    """A zeroed parameter record (to be filled by ``firmware_model.params``)."""
    return np.zeros(1, PARAM_DTYPE)[0]


def _c_type(t):
    return {np.int64: "int64_t", np.int32: "int32_t", np.int16: "int16_t"}[t]


def register_map_markdown():
    """The register map as Markdown, generated from the field tables above."""
    out = ["# Register map", "", "Generated by `firmware_model.registers.register_map_markdown()`;"]
    out += ["`tests/test_registers.py` checks that this file matches the code.", ""]
    out += ["The ranges a run actually reaches, the headroom and a word-length proposal per"]
    out += ['register: `rdc-emu ranges` (README, section "Fixed-point analysis").', ""]
    out += [__doc__.split("Units used throughout")[1].strip("\n -"), ""]
    for title, fields in (
        ("State (`fw_state_t`)", STATE_FIELDS),
        ("Parameters (`fw_params_t`)", PARAM_FIELDS),
    ):
        out += [f"## {title}", "", "| register | C type | format | unit | range | meaning |"]
        out += ["|---|---|---|---|---|---|"]
        for name, t, fmt, unit, rng, meaning in fields:
            out.append(f"| `{name}` | `{_c_type(t)}` | {fmt} | {unit} | {rng} | {meaning} |")
        out.append("")
    out += ["## Fault bits", "", "| bit | name |", "|---|---|"]
    out += [f"| {b} | {n} |" for b, n in FAULT_NAMES.items()]
    return "\n".join(out) + "\n"
