"""The scenario schema: every key's type, default, range, unit and meaning, once.

:data:`SCHEMA` below is the one declaration of the scenario's keys, one line per key::

    K(section, key, type, default, unit, allowed, meaning[, absent=..., example=...])

``allowed`` is written as an interval ``"[lo, hi]"`` / ``"(lo, hi]"`` (``inf`` = unbounded,
``2^k-1`` allowed), a set ``"{a, b, c}"`` (strings or integers), ``"0 | [lo, hi]"`` (0 or
the interval) or ``""`` (bools).  ``default=None`` marks an optional key: ``absent`` says
what its absence means, ``example`` is shown (commented out) in the default file.
Conditions between keys are declared in :data:`rdc.scenario.RULES`; validation
(:mod:`rdc.scenario`), the reference page ``docs/scenario.md`` and the commented default
file (:mod:`rdc.scenario.docs`) all read this table.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from rdc.errors import ScenarioError
from rdc.fmt import fmt_num, fmt_value

__all__ = ["SCHEMA", "SECTIONS", "FIELDS", "Field", "ScenarioError", "field"]


# --------------------------------------------------------------------------------------
# One key
# --------------------------------------------------------------------------------------

_KINDS = {float: "float", int: "int", bool: "bool", str: "enum"}


@dataclass(frozen=True)
class Field:
    """One key of the scenario schema (built by :func:`K` from one line of the table).

    ``kind`` is ``"float"``, ``"int"``, ``"bool"`` or ``"enum"`` (a string from
    ``choices``); an ``"int"`` with ``choices`` accepts only those integers.  ``lo``/``hi``
    bound the value (``lo_open``/``hi_open``: strict), ``None`` = unbounded; ``zero_ok``:
    0 is accepted besides the interval.  ``default is None`` marks an optional key.
    """

    section: str
    key: str
    kind: str
    default: object
    meaning: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    absent: str = ""
    example: object = None
    zero_ok: bool = False

    @property
    def name(self):
        """``"section.key"``."""
        return f"{self.section}.{self.key}"

    @property
    def optional(self):
        """True if the key may be absent (and then resolves to a derived value)."""
        return self.default is None

    def contains(self, x):
        """True if the (type-checked, converted) value ``x`` is in the declared range.

        Parameters
        ----------
        x : float, int, bool or str
            The value, type-checked and converted.
        """
        if self.choices:
            return x in self.choices
        if self.zero_ok and x == 0:
            return True
        if self.lo is not None and not (x > self.lo if self.lo_open else x >= self.lo):
            return False
        return self.hi is None or (x < self.hi if self.hi_open else x <= self.hi)

    def range_text(self):
        """The static range, e.g. ``"10..4000"``, ``"> 0, <= 50"``, ``">= 0"``."""
        if self.choices:
            return "one of " + ", ".join(fmt_value(c) for c in self.choices)
        zero = "0 or " if self.zero_ok else ""
        if self.lo is not None and self.hi is not None and not (self.lo_open or self.hi_open):
            return f"{zero}{fmt_num(self.lo)}..{fmt_num(self.hi)}"
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {fmt_num(self.lo)}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {fmt_num(self.hi)}")
        return zero + (", ".join(parts) if parts else "any")

    def allowed(self):
        """What the key accepts, as put in error messages (static part only)."""
        unit = f" [{self.unit}]" if self.unit else ""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "enum" or self.choices:
            what = "a string" if self.kind == "enum" else "an integer"
            return f"{what}, {self.range_text()}"
        what = "a number" if self.kind == "float" else "an integer"
        rng = self.range_text()
        if rng == "any":
            return f"{what}{unit}"
        if self.zero_ok:
            return f"{what}, {rng.replace(', ', ' and ')}{unit}"
        if ".." in rng:
            return f"{what} in {rng}{unit}"
        return f"{what} {rng.replace(', ', ' and ')}{unit}"

    def type_text(self):
        """The type column of the reference table."""
        t = {"float": "float", "int": "int", "bool": "bool", "enum": "string"}[self.kind]
        return f"{t}, optional" if self.optional else t


def _bound(text, kind):
    text = text.strip()
    if text in ("inf", "-inf"):
        return None
    m = re.fullmatch(r"2\^(\d+)(-1)?", text)
    if m:
        return 2 ** int(m.group(1)) - (1 if m.group(2) else 0)
    return int(text) if kind == "int" else float(text)


def _parse_allowed(allowed, kind):
    """``"(0, 3600]"``, ``"{1, 2}"``, ``"0 | [0.01, 1]"`` or ``""`` to Field keywords."""
    allowed = allowed.strip()
    if not allowed:
        return {}
    if allowed.startswith("{"):
        items = [s.strip() for s in allowed.strip("{}").split(",")]
        return {"choices": tuple(int(s) for s in items) if kind == "int" else tuple(items)}
    kw = {}
    if allowed.startswith("0 |"):
        kw["zero_ok"] = True
        allowed = allowed[3:].strip()
    m = re.fullmatch(r"([\[(])([^,]+),([^\])]+)([\])])", allowed)
    if m is None:
        raise ValueError(f"schema: allowed = {allowed!r}: not an interval, set or ''")
    lo, hi = _bound(m.group(2), kind), _bound(m.group(3), kind)
    kw.update(lo=lo, hi=hi, lo_open=m.group(1) == "(" and lo is not None)
    kw["hi_open"] = m.group(4) == ")" and hi is not None
    return kw


def K(section, key, type_, default, unit, allowed, meaning, absent="", example=None):  # noqa: N802
    """One row of :data:`SCHEMA` (see the module docstring).

    Parameters
    ----------
    section : str
        The section name.
    key : str
        The key name.
    type_ : {float, int, bool, str}
        The Python type (``str``: a string from ``allowed``).
    default : object
        The default (None: optional key).
    unit : str
        The unit (``""``: none).
    allowed : str
        The range, an interval, a set or ``""`` (module docstring).
    meaning : str
        What the key sets.
    absent : str
        What an optional key's absence means.
    example : object
        An optional key's example value (default file).
    """
    kind = _KINDS[type_]
    if type_ is float and isinstance(default, int):
        default = float(default)
    return Field(section, key, kind, default, meaning, unit, absent=absent, example=example,
                 **_parse_allowed(allowed, kind))  # fmt: skip


# fmt: off
#: Every key of every section, in file order.
SCHEMA = (
    #  section      key                           type   default   unit        allowed          meaning
    # ---- [run] -------------------------------------------
    K("run",       "duration_s",                 float, 0.1,      "s",        "(0, 3600]",     "Simulated time."),
    K("run",       "isr_hz",                     float, 16000.0,  "Hz",       "[1000, 100000]", "Rate of the firmware ISR (current loop / PWM period); the firmware runs once per ISR."),
    K("run",       "seed",                       int,   0,        "",         "[0, 2^63-1]",   "Seed of the random generator (ADC noise)."),
    K("run",       "decimate",                   int,   1,        "",         "[1, 2^31-1]",   "Record every Nth ISR."),
    K("run",       "record",                     bool,  True,     "",         "",              "Write the per-ISR trace; false = write only the summary."),
    K("run",       "ranges",                     bool,  False,    "",         "",              "Collect every state register's range at full ISR rate (min/max, clamps, wraps, bit histogram) into summary.json; model firmware only (not --firmware-c). See rdc-emu ranges."),
    # ---- [resolver] --------------------------------------
    K("resolver",  "pole_pairs",                 int,   1,        "",         "[1, 32]",       "Resolver pole pairs ('speed'): electrical cycles per mechanical turn."),
    K("resolver",  "excitation_hz",              float, 8000.0,   "Hz",       "[500, 100000]", "Excitation (carrier) frequency."),
    K("resolver",  "excitation_v",               float, 7.0,      "V",        "(0, 50]",       "Excitation amplitude A (peak)."),
    K("resolver",  "ratio",                      float, 0.5,      "",         "(0, 2]",        "Transformation ratio r: SIN/COS amplitude = r * excitation_v."),
    K("resolver",  "phase_shift_deg",            float, 0.0,      "deg",      "[-180, 180]",   "Carrier phase shift phi through resolver, cabling and input filters."),
    K("resolver",  "amplitude_imbalance",        float, 0.0,      "",         "[-0.5, 0.5]",   "Sin/cos amplitude imbalance x (fractional): COS gain = 1 + x, SIN gain = 1."),
    K("resolver",  "offset_sin_v",               float, 0.0,      "V",        "[-10, 10]",     "DC offset added to the SIN signal."),
    K("resolver",  "offset_cos_v",               float, 0.0,      "V",        "[-10, 10]",     "DC offset added to the COS signal."),
    K("resolver",  "quadrature_deg",             float, 0.0,      "deg",      "[-45, 45]",     "Quadrature (non-orthogonality) error: COS envelope = cos(p theta + x), electrical."),
    K("resolver",  "envelope_offset_sin",        float, 0.0,      "",         "[-0.5, 0.5]",   "Envelope offset of SIN in phase with the carrier (residual null voltage), fraction of the signal amplitude: SIN = r A c(t) (sin(p theta) + x)."),
    K("resolver",  "envelope_offset_cos",        float, 0.0,      "",         "[-0.5, 0.5]",   "Envelope offset of COS in phase with the carrier, fraction of the signal amplitude: COS = r A c(t) ((1 + imbalance) cos(p theta + quadrature) + x)."),
    K("resolver",  "harmonic",                   float, 0.0,      "",         "[0, 0.5]",      "Third carrier harmonic, as a fraction of the fundamental."),
    K("resolver",  "noise_v_rms",                float, 0.0,      "V",        "[0, 5]",        "White Gaussian noise on each of SIN and COS at the ADC input (rms)."),
    K("resolver",  "fault",                      str,   "none",   "",         "{none, sin_open, cos_open, both_open, excitation_lost}", "Wiring fault injected from fault_start_s: an open SIN or COS winding (the input then reads 0 V), both open, or the excitation lost."),
    K("resolver",  "fault_start_s",              float, 0.0,      "s",        "[0, inf)",      "Time the wiring fault appears."),
    # ---- [adc] -------------------------------------------
    K("adc",       "bits",                       int,   12,       "bit",      "[8, 16]",       "ADC resolution."),
    K("adc",       "full_scale_v",               float, 5.0,      "V",        "(0, 50]",       "Bipolar input range: -full_scale_v..+full_scale_v maps to the full code range."),
    K("adc",       "samples_per_isr",            int,   1,        "",         "{1, 2, 4, 8, 16}", "ADC conversions of SIN and COS per ISR."),
    K("adc",       "sample_time_us",             float, None,     "us",       "[0, inf)",      "Time of the (first) sample after the ISR period starts.", absent="the carrier peak: 1/(4 excitation_hz) modulo the ISR period (31.25 us for the defaults); the resolved scenario holds this value", example=31.25),
    # ---- [firmware] --------------------------------------
    K("firmware",  "rdc",                        str,   "observer", "",         "{traditional, observer}", "Converter structure: traditional tracking loop (Fig. 4) or observer-based (Fig. 6b)."),
    K("firmware",  "angle",                      str,   "cordic", "",         "{cordic, cmsis_q31, cmsis_q15}", "atan2 implementation: CORDIC vectoring, or CMSIS-DSP arm_atan2_q31 / arm_atan2_q15."),
    K("firmware",  "cordic_iterations",          int,   20,       "",         "[1, 30]",       "CORDIC iterations (about one bit of angle each); used when angle = cordic."),
    K("firmware",  "error",                      str,   "atan2",  "",         "{atan2, cross}", "Error detector: wrapped difference of atan2 and P_RD, or the cross product sin(P_RES)cos(P_RD) - cos(P_RES)sin(P_RD)."),
    K("firmware",  "bandwidth_hz",               float, 600.0,    "Hz",       "[10, 4000]",    "Tracking loop (RDC / observer) bandwidth; the gains are derived from it."),
    K("firmware",  "kp",                         float, None,     "1/s",      "(0, 200000)",   "Proportional gain K_PRD.", absent="derived from bandwidth_hz", example=5000.0),
    K("firmware",  "ki",                         float, None,     "1/s^2",    "(0, 4e10)",     "Integral gain K_IRD.", absent="derived from bandwidth_hz", example=10000000.0),
    K("firmware",  "kii",                        float, None,     "1/s^3",    "[0, 8e15]",     "Double-integral gain K_IIRD (observer only).", absent="derived: kii_fraction * omega_n * K_IRD", example=5000000000.0),
    K("firmware",  "kii_fraction",               float, 0.125,    "",         "[0, 1]",        "K_IIRD derived from the bandwidth = kii_fraction * omega_n * K_IRD (observer only)."),
    K("firmware",  "feedforward",                float, 1.0,      "",         "[0, 5]",        "Scale on the (K_T/J)_est current feed-forward of the observer (VLO)."),
    K("firmware",  "kt_over_j_est",              float, None,     "rad/s^2/A", "(0, inf)",      "Observer's estimate (K_T/J)_est.", absent="the plant's true kt_nm_per_a / (inertia_kgm2 + load_inertia_kgm2)", example=2500.0),
    K("firmware",  "decoupling",                 bool,  False,    "",         "",              "Disturbance decoupling (Fig. 8): feed the observed disturbance back to the current command."),
    K("firmware",  "velocity_kvp",               float, 0.25,     "A s/rad",  "(0, 1000]",     "Velocity loop proportional gain."),
    K("firmware",  "velocity_kvi",               float, 100.0,    "1/s",      "[0, 10000]",    "Velocity loop integral gain (PI zero)."),
    K("firmware",  "current_limit_a",            float, 10.0,     "A",        "(0, 1000]",     "Firmware clamp on the current command."),
    K("firmware",  "pole_pairs",                 int,   None,     "",         "[1, 32]",       "Resolver pole pairs the firmware is configured for (a mismatch is an allowed fault).", absent="resolver.pole_pairs", example=1),
    K("firmware",  "dc_offset_removal",          bool,  False,    "",         "",              "Estimate and remove the DC offset of SIN and COS in firmware."),
    K("firmware",  "velocity_divider",           int,   1,        "",         "[1, 16]",       "The velocity loop runs every Nth ISR (drives often run it at a sub-multiple of the current loop); the current command holds in between."),
    K("firmware",  "decoupling_filter_hz",       float, 1000.0,   "Hz",       "[0.001, inf)",  "Corner of the first-order low-pass on the observed disturbance before it is decoupled into the current command (its K_P s part carries the angle noise)."),
    K("firmware",  "dc_shift",                   int,   10,       "",         "[1, 20]",       "Time constant of the firmware's DC-offset estimator, 2^dc_shift samples."),
    K("firmware",  "carrier_phase_deg",          float, 0.0,      "deg",      "[-180, 180]",   "Carrier phase the firmware assumes at its ADC samples (calibrates resolver.phase_shift_deg for the demodulation reference)."),
    K("firmware",  "tracking_fault_deg",         float, 5.0,      "deg",      "[0.001, 179]",  "Tracking-error fault threshold (electrical)."),
    K("firmware",  "amp_low_fraction",           float, 0.2,      "",         "[0, 1]",        "Loss-of-signal fault when the demodulated amplitude falls below this fraction of ADC full scale."),
    K("firmware",  "amp_high_fraction",          float, 0.98,     "",         "[0, 1.5]",      "Over-amplitude (saturation) fault above this fraction of ADC full scale."),
    K("firmware",  "comp_offset_sin",            float, 0.0,      "",         "[-1, 1)",       "Resolver compensation: envelope offset subtracted from the demodulated SIN (sin_res), fraction of ADC full scale (rdc-emu calibrate estimates it)."),
    K("firmware",  "comp_offset_cos",            float, 0.0,      "",         "[-1, 1)",       "Resolver compensation: envelope offset subtracted from the demodulated COS (cos_res), fraction of ADC full scale."),
    K("firmware",  "comp_gain_cos",              float, 1.0,      "",         "[0.25, 4]",     "Resolver compensation: gain on the offset-corrected COS envelope (1 / (1 + resolver.amplitude_imbalance) cancels the imbalance)."),
    K("firmware",  "comp_quadrature_deg",        float, 0.0,      "deg",      "[-45, 45]",     "Resolver compensation: quadrature error removed, cos(p theta + x) -> cos(p theta) (electrical); the stage is off while all four comp_* keys are neutral."),
    # ---- [plant] -----------------------------------------
    K("plant",     "inertia_kgm2",               float, 0.0002,   "kg m^2",   "(0, 10]",       "Motor (rotor) inertia."),
    K("plant",     "kt_nm_per_a",                float, 0.5,      "Nm/A",     "(0, 100]",      "Torque constant K_T."),
    K("plant",     "current_bandwidth_hz",       float, 2000.0,   "Hz",       "(0, 50000]",    "Bandwidth of the (first-order) current loop."),
    K("plant",     "current_limit_a",            float, 20.0,     "A",        "(0, 10000]",    "Power stage's hard current limit; also the firmware's current scale (Q15 full scale)."),
    K("plant",     "viscous_nms",                float, 0.0001,   "Nm s/rad", "[0, 100]",      "Viscous friction."),
    K("plant",     "coulomb_nm",                 float, 0.0,      "Nm",       "[0, 1000]",     "Coulomb friction."),
    K("plant",     "load_inertia_kgm2",          float, 0.0,      "kg m^2",   "[0, 10]",       "Load inertia behind a compliant shaft; 0 = rigid (single mass)."),
    K("plant",     "shaft_stiffness_nm_per_rad", float, 0.0,      "Nm/rad",   "[0, 1e09]",     "Shaft stiffness between motor and load."),
    K("plant",     "shaft_damping_nms_per_rad",  float, 0.0,      "Nm s/rad", "[0, 1000000]",  "Shaft damping between motor and load."),
    K("plant",     "latency_us",                 float, None,     "us",       "[0, inf)",      "Delay from the firmware's current command to the current loop input.", absent="one ISR period (the command takes effect at the next PWM period)", example=62.5),
    # ---- [command] ---------------------------------------
    K("command",   "kind",                       str,   "velocity_step", "",         "{none, velocity_step, velocity_sine, velocity_chirp, velocity_ramp}", "Velocity command shape (closed loop only)."),
    K("command",   "amplitude_rpm",              float, 200.0,    "rpm",      "[-20000, 20000]", "Step height, sine or chirp amplitude."),
    K("command",   "frequency_hz",               float, 10.0,     "Hz",       "[0, inf)",      "Sine frequency; chirp: final frequency of a linear sweep from 0 Hz at start_s to the end of the run."),
    K("command",   "start_s",                    float, 0.01,     "s",        "[0, inf)",      "Time the command starts."),
    K("command",   "ramp_rpm_per_s",             float, 10000.0,  "rpm/s",    "(0, 10000000]", "velocity_ramp: slope of the ramp from start_s until it reaches amplitude_rpm (then it holds): constant acceleration."),
    # ---- [motion] ----------------------------------------
    K("motion",    "kind",                       str,   "constant", "",         "{constant, sine, chirp, ramp, step}", "Prescribed rotor motion: constant speed; speed_rpm plus a sine or chirp in position; a ramp (constant acceleration from speed_rpm at start_s up to max_speed_rpm); or a position step of amplitude_deg at start_s on top of speed_rpm."),
    K("motion",    "speed_rpm",                  float, 0.0,      "rpm",      "[-1000000, 1000000]", "Mean speed (constant, sine, chirp, step); the speed before and at the start of a ramp.  Beyond a motor's speeds on purpose: a resolver simulator driving the converter (electrical rate = pole_pairs * speed)."),
    K("motion",    "amplitude_deg",              float, 0.0,      "deg",      "[0, 1000000]",  "Position amplitude of the sine or chirp; height of the step (mechanical)."),
    K("motion",    "frequency_hz",               float, 0.0,      "Hz",       "[0, inf)",      "Sine frequency; chirp: final frequency of a linear sweep from 0 Hz over the run."),
    K("motion",    "acceleration_rps2",          float, 0.0,      "rev/s^2",  "[-10000000, 10000000]", "ramp: constant acceleration from start_s until the speed reaches max_speed_rpm (mechanical)."),
    K("motion",    "max_speed_rpm",              float, None,     "rpm",      "[-1000000, 1000000]", "ramp: the speed at which the acceleration ends (then constant); the other kinds ignore it.", absent="no limit: the acceleration lasts to the end of the run", example=3000.0),
    K("motion",    "start_s",                    float, 0.0,      "s",        "[0, inf)",      "ramp: instant the acceleration starts; step: instant of the position step."),
    # ---- [disturbance] -----------------------------------
    K("disturbance", "kind",                       str,   "none",   "",         "{none, step, sine, chirp}", "Disturbance torque T_D shape (T_D adds to the motor torque: positive accelerates; on the load inertia of a two-mass plant)."),
    K("disturbance", "amplitude_nm",               float, 0.0,      "Nm",       "[-1000, 1000]", "Step height, sine or chirp amplitude of T_D (a load that brakes a forward-turning rotor is negative)."),
    K("disturbance", "frequency_hz",               float, 0.0,      "Hz",       "[0, inf)",      "Sine frequency; chirp: final frequency of a linear sweep from 0 Hz at start_s to the end of the run."),
    K("disturbance", "start_s",                    float, 0.0,      "s",        "[0, inf)",      "Time the disturbance starts."),
)
# fmt: on

#: Section names, in file order.
SECTIONS = tuple(dict.fromkeys(f.section for f in SCHEMA))

#: ``FIELDS[section][key]`` -> Field.
FIELDS = {s: {f.key: f for f in SCHEMA if f.section == s} for s in SECTIONS}

SECTION_NOTES = {
    "run": "Length, rate and recording of the run.",
    "resolver": "The resolver and its signal imperfections.",
    "adc": "The ADC that samples SIN and COS.",
    "firmware": "The emulated firmware's settings (turned into registers by the parameter "
    "compiler).",
    "plant": "The motor, its current loop and the mechanics.",
    "command": "The velocity command of the closed loop.",
    "motion": "Present = prescribed motion (the control loop is off); absent = closed loop.",
    "disturbance": "Disturbance torque T_D on the shaft: it adds to the motor torque (positive "
    "accelerates, so a braking load on a forward-turning rotor is negative); on the load "
    "inertia of a two-mass plant.",
}


def field(name):
    """The Field of ``"section.key"`` (KeyError if there is none).

    Parameters
    ----------
    name : str
        ``"section.key"``.
    """
    section, key = name.split(".", 1)
    return FIELDS[section][key]
