"""Scenario files: the TOML schema, its defaults, validation and ``--set`` overrides.

A scenario is a TOML file (read with :mod:`tomllib`) with the sections ``[run]``,
``[resolver]``, ``[adc]``, ``[firmware]``, ``[plant]``, ``[command]``, ``[motion]`` and
``[disturbance]``.  Section and key names are a public contract.  Every key has a
documented default, so an empty file is the default scenario: a 200 rpm velocity step,
closed loop, with the observer-based RDC.  Units are SI unless the key name says
otherwise (``_deg``, ``_us``, ``_rpm``).

The one table below (:data:`SCHEMA`) is the single source of truth: validation, the
reference page ``docs/scenario.md`` (:func:`schema_markdown`) and the commented default
file (:data:`DEFAULT_SCENARIO_TEXT`) are all generated from it.  Regenerate the page with::

    .venv/bin/python -m rdc.scenario > docs/scenario.md

Rules
-----
* Unknown sections and keys are errors (the closest valid name is suggested).
* ``bool`` is never accepted as a number; an ``int`` is accepted for a float key (and
  converted to ``float``); a float is not accepted for an integer key; strings only from
  the allowed set; floats must be finite.
* Optional keys (``kp``, ``ki``, ``kii``, ``kt_over_j_est``, ``firmware.pole_pairs``,
  ``plant.latency_us``) resolve to ``None`` when absent: the module that needs them
  derives them.  ``adc.sample_time_us`` is resolved here (the carrier peak).
* ``[motion]`` present means prescribed motion (the control loop is off); it appears in
  the resolved scenario only if the file or an override names it.
* Every error is a :class:`ScenarioError` whose message names the key, the value and
  what is allowed.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "DEFAULT_SCENARIO_TEXT",
    "SCHEMA",
    "SECTIONS",
    "Field",
    "ScenarioError",
    "isr_count",
    "load",
    "loads",
    "parse_override",
    "schema_markdown",
]


class ScenarioError(ValueError):
    """A scenario file, string or override that cannot be used.

    Parameters
    ----------
    key : str
        What is wrong: ``"section.key"``, a section name, ``"file"`` (the file cannot be
        read or parsed) or ``"override"`` (a malformed ``--set`` text).
    value : object
        The offending value (as given, before conversion).
    allowed : str
        What would be accepted, e.g. ``"a number in 10..4000 [Hz]"``.
    reason : str, optional
        The text after ``"key = value: "``; default ``"must be " + allowed``.
    """

    def __init__(self, key, value, allowed, reason=None):
        self.key = key
        self.value = value
        self.allowed = allowed
        self.reason = reason if reason is not None else f"must be {allowed}"
        super().__init__(f"{key} = {_fmt_value(value)}: {self.reason}")


# --------------------------------------------------------------------------------------
# Formatting helpers (shared by error messages, the docs table and the default file)
# --------------------------------------------------------------------------------------


def _fmt_value(v, limit=160):
    """A value written as TOML would write it (strings quoted, bools lower case)."""
    if isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, str):
        s = json.dumps(v)
    elif isinstance(v, int):
        s = str(v)
    elif isinstance(v, float):
        s = repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("-inf", "inf")[v > 0])
    elif isinstance(v, dict):
        s = "{ " + ", ".join(f"{k} = {_fmt_value(x, limit)}" for k, x in v.items()) + " }"
        s = "{}" if not v else s
    elif isinstance(v, list):
        s = "[" + ", ".join(_fmt_value(x, limit) for x in v) + "]"
    else:
        s = str(v)
    if len(s) > limit:
        s = s[: limit - 3] + "..."
    return s


def _num(x):
    """A bound or derived number, short: 4000 not 4000.0, 0.0002 not 2e-4."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    if isinstance(x, float):
        return f"{x:.6g}" if len(repr(x)) > 12 else repr(x)
    return str(x)


def _type_name(v):
    if isinstance(v, bool):
        return "a bool"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return f"a {type(v).__name__}"


# --------------------------------------------------------------------------------------
# The schema
# --------------------------------------------------------------------------------------

_KINDS = ("float", "int", "bool", "enum")


@dataclass(frozen=True)
class Field:
    """One key of the scenario schema.

    ``kind`` is ``"float"``, ``"int"``, ``"bool"`` or ``"enum"`` (a string from
    ``choices``); an ``"int"`` with ``choices`` accepts only those integers.  ``lo``/``hi``
    bound the value (``lo_open``/``hi_open``: strict), ``None`` = unbounded.
    ``default is None`` marks an optional key: ``absent`` says what its absence means and
    ``example`` is the value shown (commented out) in :data:`DEFAULT_SCENARIO_TEXT`.
    ``cross`` documents the cross-field condition checked after every key is valid.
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
    cross: str = ""

    @property
    def name(self):
        """``"section.key"``."""
        return f"{self.section}.{self.key}"

    @property
    def optional(self):
        """True if the key may be absent (and then resolves to a derived value)."""
        return self.default is None

    def range_text(self):
        """The static range, e.g. ``"10..4000"``, ``"> 0, <= 50"``, ``">= 0"``."""
        if self.choices:
            return "one of " + ", ".join(_fmt_value(c) for c in self.choices)
        if self.lo is not None and self.hi is not None and not (self.lo_open or self.hi_open):
            return f"{_num(self.lo)}..{_num(self.hi)}"
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {_num(self.lo)}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {_num(self.hi)}")
        return ", ".join(parts) if parts else "any"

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
        if ".." in rng:
            return f"{what} in {rng}{unit}"
        return f"{what} {rng.replace(', ', ' and ')}{unit}"

    def type_text(self):
        """The type column of the reference table."""
        t = {"float": "float", "int": "int", "bool": "bool", "enum": "string"}[self.kind]
        return f"{t}, optional" if self.optional else t


def _f(section, key, kind, default, meaning, unit="", **kw):
    if kind not in _KINDS:
        raise ValueError(f"schema: {section}.{key} kind = {kind!r}: must be one of {_KINDS}")
    return Field(section, key, kind, default, meaning, unit, **kw)


_PERIOD = "the ISR period 1e6 / run.isr_hz"

#: Every key of every section, in file order.
SCHEMA = (
    # ---- [run] ----------------------------------------------------------------------
    _f("run", "duration_s", "float", 0.1, "Simulated time.", "s", lo=0, lo_open=True, hi=3600),
    _f(
        "run",
        "isr_hz",
        "float",
        16000.0,
        "Rate of the firmware ISR (current loop / PWM period); the firmware runs once per ISR.",
        "Hz",
        lo=1000,
        hi=100000,
    ),
    _f("run", "seed", "int", 0, "Seed of the random generator (ADC noise).", lo=0),
    _f("run", "decimate", "int", 1, "Record every Nth ISR.", lo=1),
    _f("run", "record", "bool", True, "Write the per-ISR trace; false = write only the summary."),
    # ---- [resolver] -----------------------------------------------------------------
    _f(
        "resolver",
        "pole_pairs",
        "int",
        1,
        "Resolver pole pairs ('speed'): electrical cycles per mechanical turn.",
        lo=1,
        hi=32,
    ),
    _f(
        "resolver",
        "excitation_hz",
        "float",
        8000.0,
        "Excitation (carrier) frequency.",
        "Hz",
        lo=0,
        lo_open=True,
        cross="run.isr_hz / excitation_hz must be an integer in 1..64",
    ),
    _f(
        "resolver",
        "excitation_v",
        "float",
        7.0,
        "Excitation amplitude A (peak).",
        "V",
        lo=0,
        lo_open=True,
        hi=50,
    ),
    _f(
        "resolver",
        "ratio",
        "float",
        0.5,
        "Transformation ratio r: SIN/COS amplitude = r * excitation_v.",
        lo=0,
        lo_open=True,
        hi=2,
    ),
    _f(
        "resolver",
        "phase_shift_deg",
        "float",
        0.0,
        "Carrier phase shift phi through resolver, cabling and input filters.",
        "deg",
        lo=-180,
        hi=180,
    ),
    _f(
        "resolver",
        "amplitude_imbalance",
        "float",
        0.0,
        "Sin/cos amplitude imbalance x (fractional): COS gain = 1 + x, SIN gain = 1.",
        lo=-0.5,
        hi=0.5,
    ),
    _f(
        "resolver",
        "offset_sin_v",
        "float",
        0.0,
        "DC offset added to the SIN signal.",
        "V",
        lo=-10,
        hi=10,
    ),
    _f(
        "resolver",
        "offset_cos_v",
        "float",
        0.0,
        "DC offset added to the COS signal.",
        "V",
        lo=-10,
        hi=10,
    ),
    _f(
        "resolver",
        "quadrature_deg",
        "float",
        0.0,
        "Quadrature (non-orthogonality) error: COS envelope = cos(p theta + x), electrical.",
        "deg",
        lo=-45,
        hi=45,
    ),
    _f(
        "resolver",
        "harmonic",
        "float",
        0.0,
        "Third carrier harmonic, as a fraction of the fundamental.",
        lo=0,
        hi=0.5,
    ),
    _f(
        "resolver",
        "noise_v_rms",
        "float",
        0.0,
        "White Gaussian noise on each of SIN and COS at the ADC input (rms).",
        "V",
        lo=0,
        hi=5,
    ),
    _f(
        "resolver",
        "fault",
        "enum",
        "none",
        "Wiring fault injected from fault_start_s: an open SIN or COS winding (the input "
        "then reads 0 V), both open, or the excitation lost.",
        choices=("none", "sin_open", "cos_open", "both_open", "excitation_lost"),
    ),
    _f(
        "resolver",
        "fault_start_s",
        "float",
        0.0,
        "Time the wiring fault appears.",
        "s",
        lo=0,
    ),
    # ---- [adc] ----------------------------------------------------------------------
    _f("adc", "bits", "int", 12, "ADC resolution.", "bit", lo=8, hi=16),
    _f(
        "adc",
        "full_scale_v",
        "float",
        5.0,
        "Bipolar input range: -full_scale_v..+full_scale_v maps to the full code range.",
        "V",
        lo=0,
        lo_open=True,
        hi=50,
    ),
    _f(
        "adc",
        "samples_per_isr",
        "int",
        1,
        "ADC conversions of SIN and COS per ISR.",
        choices=(1, 2, 4, 8, 16),
    ),
    _f(
        "adc",
        "sample_time_us",
        "float",
        None,
        "Time of the (first) sample after the ISR period starts.",
        "us",
        lo=0,
        absent="the carrier peak: 1/(4 excitation_hz) modulo the ISR period (31.25 us for "
        "the defaults); the resolved scenario holds this value",
        example=31.25,
        cross=f"< {_PERIOD}",
    ),
    # ---- [firmware] -----------------------------------------------------------------
    _f(
        "firmware",
        "rdc",
        "enum",
        "observer",
        "Converter structure: traditional tracking loop (Fig. 4) or observer-based (Fig. 6b).",
        choices=("traditional", "observer"),
    ),
    _f(
        "firmware",
        "angle",
        "enum",
        "cordic",
        "atan2 implementation: CORDIC vectoring, or CMSIS-DSP arm_atan2_q31 / arm_atan2_q15.",
        choices=("cordic", "cmsis_q31", "cmsis_q15"),
    ),
    _f(
        "firmware",
        "cordic_iterations",
        "int",
        20,
        "CORDIC iterations (about one bit of angle each); used when angle = cordic.",
        lo=1,
        hi=30,
    ),
    _f(
        "firmware",
        "error",
        "enum",
        "atan2",
        "Error detector: wrapped difference of atan2 and P_RD, or the cross product "
        "sin(P_RES)cos(P_RD) - cos(P_RES)sin(P_RD).",
        choices=("atan2", "cross"),
    ),
    _f(
        "firmware",
        "bandwidth_hz",
        "float",
        600.0,
        "Tracking loop (RDC / observer) bandwidth; the gains are derived from it.",
        "Hz",
        lo=10,
        hi=4000,
        cross="< run.isr_hz / 4",
    ),
    _f(
        "firmware",
        "kp",
        "float",
        None,
        "Proportional gain K_PRD.",
        "1/s",
        lo=0,
        lo_open=True,
        absent="derived from bandwidth_hz",
        example=5000.0,
    ),
    _f(
        "firmware",
        "ki",
        "float",
        None,
        "Integral gain K_IRD.",
        "1/s^2",
        lo=0,
        lo_open=True,
        absent="derived from bandwidth_hz",
        example=1.0e7,
    ),
    _f(
        "firmware",
        "kii",
        "float",
        None,
        "Double-integral gain K_IIRD (observer only).",
        "1/s^3",
        lo=0,
        absent="derived: kii_fraction * omega_n * K_IRD",
        example=5.0e9,
    ),
    _f(
        "firmware",
        "kii_fraction",
        "float",
        0.125,
        "K_IIRD derived from the bandwidth = kii_fraction * omega_n * K_IRD (observer only).",
        lo=0,
        hi=1,
    ),
    _f(
        "firmware",
        "feedforward",
        "float",
        1.0,
        "Scale on the (K_T/J)_est current feed-forward of the observer (VLO).",
        lo=0,
        hi=5,
    ),
    _f(
        "firmware",
        "kt_over_j_est",
        "float",
        None,
        "Observer's estimate (K_T/J)_est.",
        "rad/s^2/A",
        lo=0,
        lo_open=True,
        absent="the plant's true kt_nm_per_a / (inertia_kgm2 + load_inertia_kgm2)",
        example=2500.0,
    ),
    _f(
        "firmware",
        "decoupling",
        "bool",
        False,
        "Disturbance decoupling (Fig. 8): feed the observed disturbance back to the "
        "current command.",
    ),
    _f(
        "firmware",
        "velocity_kvp",
        "float",
        0.25,
        "Velocity loop proportional gain.",
        "A s/rad",
        lo=0,
        lo_open=True,
        hi=1000,
    ),
    _f(
        "firmware",
        "velocity_kvi",
        "float",
        100.0,
        "Velocity loop integral gain (PI zero).",
        "1/s",
        lo=0,
        hi=10000,
    ),
    _f(
        "firmware",
        "current_limit_a",
        "float",
        10.0,
        "Firmware clamp on the current command.",
        "A",
        lo=0,
        lo_open=True,
        hi=1000,
    ),
    _f(
        "firmware",
        "pole_pairs",
        "int",
        None,
        "Resolver pole pairs the firmware is configured for (a mismatch is an allowed fault).",
        lo=1,
        hi=32,
        absent="resolver.pole_pairs",
        example=1,
    ),
    _f(
        "firmware",
        "dc_offset_removal",
        "bool",
        False,
        "Estimate and remove the DC offset of SIN and COS in firmware.",
    ),
    _f(
        "firmware",
        "velocity_divider",
        "int",
        1,
        "The velocity loop runs every Nth ISR (drives often run it at a sub-multiple of the "
        "current loop); the current command holds in between.",
        lo=1,
        hi=16,
    ),
    _f(
        "firmware",
        "decoupling_filter_hz",
        "float",
        1000.0,
        "Corner of the first-order low-pass on the observed disturbance before it is "
        "decoupled into the current command (its K_P s part carries the angle noise).",
        "Hz",
        lo=0,
        lo_open=True,
        cross="< run.isr_hz / 2",
    ),
    _f(
        "firmware",
        "dc_shift",
        "int",
        10,
        "Time constant of the firmware's DC-offset estimator, 2^dc_shift samples.",
        lo=1,
        hi=20,
    ),
    _f(
        "firmware",
        "carrier_phase_deg",
        "float",
        0.0,
        "Carrier phase the firmware assumes at its ADC samples (calibrates "
        "resolver.phase_shift_deg for the demodulation reference).",
        "deg",
        lo=-180,
        hi=180,
    ),
    _f(
        "firmware",
        "tracking_fault_deg",
        "float",
        5.0,
        "Tracking-error fault threshold (electrical).",
        "deg",
        lo=0,
        lo_open=True,
        hi=180,
    ),
    _f(
        "firmware",
        "amp_low_fraction",
        "float",
        0.2,
        "Loss-of-signal fault when the demodulated amplitude falls below this fraction of "
        "ADC full scale.",
        lo=0,
        hi=1,
    ),
    _f(
        "firmware",
        "amp_high_fraction",
        "float",
        0.98,
        "Over-amplitude (saturation) fault above this fraction of ADC full scale.",
        lo=0,
        hi=1.5,
        cross="> firmware.amp_low_fraction",
    ),
    # ---- [plant] --------------------------------------------------------------------
    _f(
        "plant",
        "inertia_kgm2",
        "float",
        2e-4,
        "Motor (rotor) inertia.",
        "kg m^2",
        lo=0,
        lo_open=True,
        hi=10,
    ),
    _f(
        "plant",
        "kt_nm_per_a",
        "float",
        0.5,
        "Torque constant K_T.",
        "Nm/A",
        lo=0,
        lo_open=True,
        hi=100,
    ),
    _f(
        "plant",
        "current_bandwidth_hz",
        "float",
        2000.0,
        "Bandwidth of the (first-order) current loop.",
        "Hz",
        lo=0,
        lo_open=True,
        hi=50000,
    ),
    _f(
        "plant",
        "current_limit_a",
        "float",
        20.0,
        "Power stage's hard current limit; also the firmware's current scale (Q15 full scale).",
        "A",
        lo=0,
        lo_open=True,
        hi=10000,
    ),
    _f("plant", "viscous_nms", "float", 1e-4, "Viscous friction.", "Nm s/rad", lo=0, hi=100),
    _f("plant", "coulomb_nm", "float", 0.0, "Coulomb friction.", "Nm", lo=0, hi=1000),
    _f(
        "plant",
        "load_inertia_kgm2",
        "float",
        0.0,
        "Load inertia behind a compliant shaft; 0 = rigid (single mass).",
        "kg m^2",
        lo=0,
        hi=10,
    ),
    _f(
        "plant",
        "shaft_stiffness_nm_per_rad",
        "float",
        0.0,
        "Shaft stiffness between motor and load.",
        "Nm/rad",
        lo=0,
        hi=1e9,
        cross="> 0 when plant.load_inertia_kgm2 > 0",
    ),
    _f(
        "plant",
        "shaft_damping_nms_per_rad",
        "float",
        0.0,
        "Shaft damping between motor and load.",
        "Nm s/rad",
        lo=0,
        hi=1e6,
    ),
    _f(
        "plant",
        "latency_us",
        "float",
        None,
        "Delay from the firmware's current command to the current loop input.",
        "us",
        lo=0,
        absent="one ISR period (the command takes effect at the next PWM period)",
        example=62.5,
        cross=f"<= 2 * {_PERIOD}",
    ),
    # ---- [command] ------------------------------------------------------------------
    _f(
        "command",
        "kind",
        "enum",
        "velocity_step",
        "Velocity command shape (closed loop only).",
        choices=("none", "velocity_step", "velocity_sine", "velocity_chirp", "velocity_ramp"),
    ),
    _f(
        "command",
        "amplitude_rpm",
        "float",
        200.0,
        "Step height, sine or chirp amplitude.",
        "rpm",
        lo=-20000,
        hi=20000,
    ),
    _f(
        "command",
        "frequency_hz",
        "float",
        10.0,
        "Sine frequency; chirp: final frequency of a linear sweep from 0 Hz at start_s to "
        "the end of the run.",
        "Hz",
        lo=0,
        cross="< run.isr_hz / 2",
    ),
    _f("command", "start_s", "float", 0.01, "Time the command starts.", "s", lo=0),
    _f(
        "command",
        "ramp_rpm_per_s",
        "float",
        10000.0,
        "velocity_ramp: slope of the ramp from start_s until it reaches amplitude_rpm (then "
        "it holds): constant acceleration.",
        "rpm/s",
        lo=0,
        lo_open=True,
        hi=1e7,
    ),
    # ---- [motion] -------------------------------------------------------------------
    _f(
        "motion",
        "kind",
        "enum",
        "constant",
        "Prescribed rotor motion: constant speed, or speed_rpm plus a sine or chirp in position.",
        choices=("constant", "sine", "chirp"),
    ),
    _f(
        "motion",
        "speed_rpm",
        "float",
        0.0,
        "Mean speed (all kinds).",
        "rpm",
        lo=-100000,
        hi=100000,
    ),
    _f(
        "motion",
        "amplitude_deg",
        "float",
        0.0,
        "Position amplitude of the sine or chirp (mechanical).",
        "deg",
        lo=0,
        hi=1e6,
    ),
    _f(
        "motion",
        "frequency_hz",
        "float",
        0.0,
        "Sine frequency; chirp: final frequency of a linear sweep from 0 Hz over the run.",
        "Hz",
        lo=0,
        cross="< run.isr_hz / 2",
    ),
    # ---- [disturbance] --------------------------------------------------------------
    _f(
        "disturbance",
        "kind",
        "enum",
        "none",
        "Load torque disturbance shape.",
        choices=("none", "step", "sine", "chirp"),
    ),
    _f(
        "disturbance",
        "amplitude_nm",
        "float",
        0.0,
        "Step height, sine or chirp amplitude of the load torque.",
        "Nm",
        lo=-1000,
        hi=1000,
    ),
    _f(
        "disturbance",
        "frequency_hz",
        "float",
        0.0,
        "Sine frequency; chirp: final frequency of a linear sweep from 0 Hz at start_s to "
        "the end of the run.",
        "Hz",
        lo=0,
    ),
    _f("disturbance", "start_s", "float", 0.0, "Time the disturbance starts.", "s", lo=0),
)

#: Section names, in file order.
SECTIONS = tuple(dict.fromkeys(f.section for f in SCHEMA))

_FIELDS = {s: {f.key: f for f in SCHEMA if f.section == s} for s in SECTIONS}

_SECTION_NOTES = {
    "run": "Length, rate and recording of the run.",
    "resolver": "The resolver and its signal imperfections.",
    "adc": "The ADC that samples SIN and COS.",
    "firmware": "The emulated firmware's settings (turned into registers by the parameter "
    "compiler).",
    "plant": "The motor, its current loop and the mechanics.",
    "command": "The velocity command of the closed loop.",
    "motion": "Present = prescribed motion (the control loop is off); absent = closed loop.",
    "disturbance": "Load torque applied to the motor shaft.",
}


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------


def _suggest(word, candidates):
    m = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return m[0] if m else None


def _unknown_key(section, key, value):
    keys = _FIELDS[section]
    allowed = f"a key of [{section}]: " + ", ".join(keys)
    hint = _suggest(key, keys)
    if hint is not None:
        hint = f"{section}.{hint}"
    else:
        elsewhere = [f.name for f in SCHEMA if f.key == key]
        if not elsewhere:
            elsewhere = [f"{s}.{k}" for s in SECTIONS for k in [_suggest(key, _FIELDS[s])] if k]
        hint = elsewhere[0] if elsewhere else None
    dym = f" (did you mean {hint}?)" if hint else ""
    return ScenarioError(
        f"{section}.{key}", value, allowed, f"unknown key{dym}; allowed: {allowed}"
    )


def _check_structure(raw):
    """Unknown sections, non-table sections and unknown keys, in file order."""
    for name, table in raw.items():
        if name not in _FIELDS:
            allowed = "one of the sections " + ", ".join(f"[{s}]" for s in SECTIONS)
            if not isinstance(table, dict):
                owners = [f.name for f in SCHEMA if f.key == name]
                if owners:
                    raise ScenarioError(
                        name,
                        table,
                        allowed,
                        f"a key outside any section (did you mean {owners[0]}, under "
                        f"[{owners[0].split('.')[0]}]?); allowed at top level: {allowed}",
                    )
            hint = _suggest(name, SECTIONS)
            dym = f" (did you mean [{hint}]?)" if hint else ""
            raise ScenarioError(name, table, allowed, f"unknown section{dym}; allowed: {allowed}")
        if not isinstance(table, dict):
            raise ScenarioError(
                name,
                table,
                f"a table [{name}]",
                f"must be a table [{name}], not {_type_name(table)}",
            )
        for key, value in table.items():
            if key not in _FIELDS[name]:
                raise _unknown_key(name, key, value)


def _check_value(field, v):
    """Type- and range-check one value; return it converted (int -> float for floats)."""
    allowed = field.allowed()

    def wrong_type():
        return ScenarioError(field.name, v, allowed, f"must be {allowed}; got {_type_name(v)}")

    if field.kind == "bool":
        if not isinstance(v, bool):
            raise wrong_type()
        return v
    if field.kind == "enum":
        if not isinstance(v, str):
            raise wrong_type()
        if v not in field.choices:
            hint = _suggest(v, field.choices)
            dym = f"; did you mean {_fmt_value(hint)}?" if hint else ""
            raise ScenarioError(field.name, v, allowed, f"must be {allowed}{dym}")
        return v
    if isinstance(v, bool):
        raise wrong_type()
    if field.kind == "int":
        if not isinstance(v, int):
            raise wrong_type()
        x = v
    else:
        if not isinstance(v, int | float):
            raise wrong_type()
        x = float(v)
        if not math.isfinite(x):
            raise ScenarioError(
                field.name, v, allowed, f"must be {allowed}; got a non-finite value"
            )
    if field.choices:
        ok = x in field.choices
    else:
        ok = True
        if field.lo is not None:
            ok = ok and (x > field.lo if field.lo_open else x >= field.lo)
        if field.hi is not None:
            ok = ok and (x < field.hi if field.hi_open else x <= field.hi)
    if not ok:
        raise ScenarioError(field.name, v, allowed)
    return x


def _cross_check(sc):
    """Conditions between keys; each error names the wrong key and mentions the other."""
    isr_hz = sc["run"]["isr_hz"]
    period_us = 1e6 / isr_hz
    isr_txt = f"run.isr_hz = {_num(isr_hz)}"

    ex = sc["resolver"]["excitation_hz"]
    ratio = isr_hz / ex
    n = round(ratio)
    if not (1 <= n <= 64 and abs(ratio - n) <= 1e-9 * ratio):
        allowed = "run.isr_hz / N for an integer N in 1..64 [Hz]"
        near = sorted({min(64, max(1, math.floor(ratio))), min(64, max(1, math.ceil(ratio)))})
        eg = " or ".join(_num(isr_hz / k) for k in near)
        raise ScenarioError(
            "resolver.excitation_hz",
            ex,
            allowed,
            f"must be {allowed} (e.g. {eg}); with {isr_txt} the ratio "
            f"run.isr_hz / resolver.excitation_hz is {_num(ratio)}",
        )

    t = sc["adc"]["sample_time_us"]
    if t is not None and not t < period_us:
        raise ScenarioError(
            "adc.sample_time_us",
            t,
            f"< the ISR period 1e6 / run.isr_hz = {_num(period_us)} [us] ({isr_txt})",
        )

    bw = sc["firmware"]["bandwidth_hz"]
    if not bw < isr_hz / 4:
        raise ScenarioError(
            "firmware.bandwidth_hz",
            bw,
            f"< run.isr_hz / 4 = {_num(isr_hz / 4)} [Hz] ({isr_txt})",
        )

    lo, hi = sc["firmware"]["amp_low_fraction"], sc["firmware"]["amp_high_fraction"]
    if not hi > lo:
        raise ScenarioError(
            "firmware.amp_high_fraction",
            hi,
            f"> firmware.amp_low_fraction = {_num(lo)}",
        )

    pl = sc["plant"]
    if pl["load_inertia_kgm2"] > 0 and not pl["shaft_stiffness_nm_per_rad"] > 0:
        raise ScenarioError(
            "plant.shaft_stiffness_nm_per_rad",
            pl["shaft_stiffness_nm_per_rad"],
            f"> 0 [Nm/rad] when plant.load_inertia_kgm2 > 0 (plant.load_inertia_kgm2 = "
            f"{_num(pl['load_inertia_kgm2'])}; set it to 0 for a rigid shaft)",
        )
    lat = pl["latency_us"]
    if lat is not None and not lat <= 2 * period_us:
        raise ScenarioError(
            "plant.latency_us",
            lat,
            f"<= 2 ISR periods = {_num(2 * period_us)} [us] ({isr_txt})",
        )

    for section, key in (
        ("command", "frequency_hz"),
        ("motion", "frequency_hz"),
        ("firmware", "decoupling_filter_hz"),
    ):
        if section in sc and not sc[section][key] < isr_hz / 2:
            raise ScenarioError(
                f"{section}.{key}",
                sc[section][key],
                f"< run.isr_hz / 2 = {_num(isr_hz / 2)} [Hz] ({isr_txt})",
            )


def _derive(sc):
    """Fill the derived values this module can compute (after the cross-checks)."""
    adc = sc["adc"]
    if adc["sample_time_us"] is None:
        # Carrier peak 1/(4 f_ex) modulo the ISR period T.  With f_ex = f_isr / n
        # (n integer, checked) that is n/4 periods, i.e. (n mod 4)/4 of T: exact.
        isr_hz = sc["run"]["isr_hz"]
        n = round(isr_hz / sc["resolver"]["excitation_hz"])
        adc["sample_time_us"] = (n % 4) * 0.25 * (1e6 / isr_hz)


def _resolve(raw):
    _check_structure(raw)
    sc = {}
    for section in SECTIONS:
        if section == "motion" and "motion" not in raw:
            continue
        table = raw.get(section, {})
        sc[section] = {
            f.key: (_check_value(f, table[f.key]) if f.key in table else f.default)
            for f in _FIELDS[section].values()
        }
    _cross_check(sc)
    _derive(sc)
    return sc


# --------------------------------------------------------------------------------------
# Overrides, loading
# --------------------------------------------------------------------------------------

_OVERRIDE_FORM = "section.key=value (e.g. firmware.bandwidth_hz=800 or firmware.rdc=traditional)"
_OVERRIDE_RE = re.compile(
    r"^\s*([A-Za-z_][A-Za-z0-9_-]*)\.([A-Za-z_][A-Za-z0-9_-]*)\s*=(.*)$", re.S
)


def parse_override(text):
    """Parse one ``--set`` override ``section.key=value``.

    Parameters
    ----------
    text : str
        ``section.key=value``.  The value is parsed as a TOML value (``800``, ``2e-4``,
        ``true``, ``"observer"``); if that fails it is taken as a bare string (stripped),
        so ``firmware.rdc=traditional`` works without quotes.

    Returns
    -------
    (section, key, value) : tuple of (str, str, object)
        Names are not checked here; :func:`load` checks them.

    Raises
    ------
    ScenarioError
        With key ``"override"`` if ``text`` is not of the form ``section.key=value`` or
        the value is empty.
    """
    if not isinstance(text, str):
        raise ScenarioError("override", text, f"a string {_OVERRIDE_FORM}")
    m = _OVERRIDE_RE.match(text)
    if m is None or not m.group(3).strip():
        raise ScenarioError("override", text, _OVERRIDE_FORM, f"expected {_OVERRIDE_FORM}")
    section, key, raw_value = m.groups()
    try:
        parsed = tomllib.loads("v = " + raw_value)
    except tomllib.TOMLDecodeError:
        parsed = None
    if parsed is not None and list(parsed) == ["v"]:
        value = parsed["v"]
    else:
        value = raw_value.strip()
    return section, key, value


def _apply_overrides(raw, overrides):
    for item in overrides:
        if isinstance(item, str):
            section, key, value = parse_override(item)
        else:
            try:
                section, key, value = item
            except (TypeError, ValueError):
                raise ScenarioError(
                    "override", item, f"a string {_OVERRIDE_FORM} or a (section, key, value)"
                ) from None
        table = raw.setdefault(section, {})
        if not isinstance(table, dict):
            raise ScenarioError(
                section,
                table,
                f"a table [{section}]",
                f"must be a table [{section}], not "
                f"{_type_name(table)} (while applying the override {section}.{key})",
            )
        table[key] = value
    return raw


def loads(text, overrides=()):
    """Resolve a scenario given as TOML text.

    Parameters
    ----------
    text : str
        TOML text (``""`` = the default scenario).
    overrides : iterable of str or (section, key, value)
        Applied in order after the text (later wins), before validation; see
        :func:`parse_override`.

    Returns
    -------
    dict
        The resolved scenario: a fresh dict of dicts, every key present with defaults
        filled in (optional keys that other modules derive are ``None``); ``"motion"``
        only if the text or an override has a ``[motion]`` section.

    Raises
    ------
    ScenarioError
        Key ``"file"`` (value ``"<string>"``) for a TOML syntax error, otherwise the key
        that is wrong.
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(
            "file", "<string>", "valid TOML", f"is not valid TOML ({e}); must be valid TOML"
        ) from None
    return _resolve(_apply_overrides(raw, overrides))


def load(path=None, overrides=()):
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or os.PathLike or None
        The TOML file; ``None`` = no file (the default scenario, plus ``overrides``).
    overrides : iterable of str or (section, key, value)
        As in :func:`loads`.

    Returns
    -------
    dict
        As :func:`loads`.

    Raises
    ------
    ScenarioError
        Key ``"file"`` if the file cannot be read or is not valid TOML (UTF-8), otherwise
        the key that is wrong.
    """
    if path is None:
        return loads("", overrides)
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ScenarioError(
            "file",
            str(path),
            "an existing, readable TOML file",
            f"cannot be read ({e.strerror or e}); must be an existing, readable TOML file",
        ) from None
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ScenarioError(
            "file",
            str(path),
            "valid TOML (UTF-8)",
            f"is not valid TOML ({e}); must be valid TOML (UTF-8)",
        ) from None
    return _resolve(_apply_overrides(raw, overrides))


def isr_count(sc):
    """Number of ISRs in the run: ``round(duration_s * isr_hz)``, at least 1.

    Parameters
    ----------
    sc : dict
        A resolved scenario (:func:`load`).
    """
    return max(1, int(round(sc["run"]["duration_s"] * sc["run"]["isr_hz"])))


# --------------------------------------------------------------------------------------
# Generated text: the commented default file and the reference page
# --------------------------------------------------------------------------------------


def _full_allowed(field):
    text = field.range_text() if field.kind != "bool" else "true, false"
    if field.cross:
        text += f"; {field.cross}"
    return text


def _default_text():
    out = [
        "# rdc-emu scenario: every key with its default.  Copy, keep what you change.",
        "# An empty file is this scenario: a 200 rpm velocity step, closed loop, with the",
        "# observer-based RDC.  Units are SI unless the key name says otherwise.",
        "# Reference: docs/scenario.md.  Override any key with --set section.key=value.",
    ]
    for section in SECTIONS:
        prefix = "# " if section == "motion" else ""
        out.append("")
        out.append(f"# {_SECTION_NOTES[section]}")
        out.append(f"{prefix}[{section}]")
        for f in _FIELDS[section].values():
            unit = f" [{f.unit}]" if f.unit else ""
            text = f"{f.meaning.rstrip('.')}{unit}. Allowed: {_full_allowed(f)}."
            if f.optional:
                text += f" Absent = {f.absent}. Example:"
            out += textwrap.wrap(text, 98, initial_indent="# ", subsequent_indent="#   ")
            if f.optional:
                out.append(f"# {f.key} = {_fmt_value(f.example)}")
            else:
                out.append(f"{prefix}{f.key} = {_fmt_value(f.default)}")
    return "\n".join(out) + "\n"


#: A commented TOML file of the defaults (loading it equals loading an empty file).
DEFAULT_SCENARIO_TEXT = _default_text()


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def schema_markdown():
    """The reference page ``docs/scenario.md``: every key, its type, default and range.

    Returns
    -------
    str
        Markdown; ``docs/scenario.md`` must equal it (a test checks).
    """
    lines = [
        "# Scenario file reference",
        "",
        "<!-- Generated by rdc.scenario.schema_markdown(); do not edit by hand.",
        "     Regenerate: .venv/bin/python -m rdc.scenario > docs/scenario.md -->",
        "",
        "A scenario is a TOML file.  Every key has a default, so an empty file is the default",
        "scenario: a 200 rpm velocity step, closed loop, with the observer-based RDC.  Units",
        "are SI unless the key name says otherwise (`_deg`, `_us`, `_rpm`).",
        "",
        "- Unknown sections and keys are errors (the closest valid name is suggested).",
        "- An integer is accepted for a float key; `true`/`false` are never numbers; a",
        "  float is not accepted for an int key; strings only from the listed values.",
        "- *optional* keys may be absent: the default column says what is used then.",
        "- Overrides `section.key=value` (the CLI's `--set`) are applied after the file and",
        "  before validation; the value is read as TOML (`800`, `2e-4`, `true`,",
        '  `"observer"`) or else as a bare string (`firmware.rdc=traditional`).',
        "- `[motion]` present (in the file or by an override such as",
        "  `--set motion.kind=sine`) means prescribed motion: the control loop is off.",
        "  Absent means closed loop.",
        "",
        "| section | key | type | default | allowed | unit | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in SCHEMA:
        default = f"absent: {f.absent}" if f.optional else f"`{_fmt_value(f.default)}`"
        row = (
            f.section,
            f"`{f.key}`",
            f.type_text(),
            default,
            _full_allowed(f),
            f.unit,
            f.meaning,
        )
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    lines += ["", "## Sections", ""]
    lines += [f"- `[{s}]`: {_SECTION_NOTES[s]}" for s in SECTIONS]
    lines += [
        "",
        "## The default scenario",
        "",
        "`rdc.scenario.DEFAULT_SCENARIO_TEXT`, for copying:",
        "",
        "```toml",
        DEFAULT_SCENARIO_TEXT.rstrip("\n"),
        "```",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    import sys

    if sys.argv[1:] == ["--defaults"]:
        sys.stdout.write(DEFAULT_SCENARIO_TEXT)
    else:
        sys.stdout.write(schema_markdown())
