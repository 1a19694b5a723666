"""Scenario files: loading, validation and ``--set`` overrides.

A scenario is a TOML file (read with :mod:`tomllib`) with the sections ``[run]``,
``[resolver]``, ``[adc]``, ``[firmware]``, ``[plant]``, ``[command]``, ``[motion]`` and
``[disturbance]``.  Section and key names are a public contract.  Every key has a
documented default, so an empty file is the default scenario: a 200 rpm velocity step,
closed loop, with the observer-based RDC.  Units are SI unless the key name says
otherwise (``_deg``, ``_us``, ``_rpm``).

Each key's type, default, range and unit are declared once, in :data:`rdc.scenario.schema.SCHEMA`;
the conditions between keys once, in :data:`RULES` below; what the firmware can represent
is judged by the parameter compiler itself (:mod:`rdc.scenario.firmware_map`), at load time.  The
reference page ``docs/scenario.md`` is generated (:mod:`rdc.scenario.docs`)::

    .venv/bin/python -m rdc.scenario > docs/scenario.md

Rules
-----
* A file is at most :data:`MAX_FILE_BYTES` (1 MiB), UTF-8 (a byte-order mark is
  accepted); unknown sections and keys are errors (the closest valid name is suggested).
* ``bool`` is never accepted as a number; an ``int`` is accepted for a float key (and
  converted to ``float``); a float is not accepted for an integer key; strings only from
  the allowed set; floats must be finite.
* Optional keys (``kp``, ``ki``, ``kii``, ``kt_over_j_est``, ``firmware.pole_pairs``,
  ``plant.latency_us``) resolve to ``None`` when absent: the module that needs them
  derives them.  ``adc.sample_time_us`` is resolved here (the carrier peak).
* ``[motion]`` present means prescribed motion (the control loop is off); it appears in
  the resolved scenario only if the file or an override names it.  Under it, ``[command]``
  and ``[disturbance]`` keys must keep their defaults (they would be ignored).
* Every error is a :class:`ScenarioError` whose message names the key, the value and
  what is allowed.
"""

from __future__ import annotations

import difflib
import math
import re
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from firmware_model.registers import CARRIER_RATIOS
from rdc.fmt import fmt_num as _num
from rdc.fmt import fmt_value as _fmt_value
from rdc.fmt import type_name as _type_name
from rdc.scenario.schema import FIELDS, SCHEMA, SECTIONS, Field, ScenarioError

__all__ = [
    "DEFAULT_SCENARIO_TEXT",  # noqa: F822 (module __getattr__)
    "MAX_FILE_BYTES",
    "RULES",
    "SCHEMA",
    "SECTIONS",
    "Field",
    "ScenarioError",
    "isr_count",
    "load",
    "loads",
    "dumps",
    "parse_override",
    "schema_markdown",  # noqa: F822 (module __getattr__)
]

#: Largest scenario file read (a scenario is a few kB; this bounds time and memory).
MAX_FILE_BYTES = 2**20
# Python refuses to convert longer decimal integers (sys.int_info.default_max_str_digits).
_MAX_DIGITS = sys.get_int_max_str_digits() or 4300
_DEEP = 64  # brackets on one line beyond which nesting is reported as too deep


def __getattr__(name):
    # The generated texts live in rdc.scenario.docs (which reads RULES from here).
    if name in ("DEFAULT_SCENARIO_TEXT", "schema_markdown"):
        from rdc.scenario import docs as scenario_docs

        return getattr(scenario_docs, name)
    raise AttributeError(f"module 'rdc.scenario' has no attribute {name!r}")


# --------------------------------------------------------------------------------------
# Conditions between keys: each declared once (text for the docs, check for load)
# --------------------------------------------------------------------------------------

_PERIOD = "the ISR period 1e6 / run.isr_hz"


@dataclass(frozen=True)
class Rule:
    """A condition on ``key`` that involves other keys: ``doc`` goes into the reference
    table's allowed column, ``check(sc)`` raises ScenarioError naming ``key``."""

    key: str
    doc: str
    check: object


def _isr_txt(sc):
    return f"run.isr_hz = {_num(sc['run']['isr_hz'])}"


def _check_excitation(sc):
    isr_hz, ex = sc["run"]["isr_hz"], sc["resolver"]["excitation_hz"]
    ratio = isr_hz / ex
    n = round(ratio)
    if not (n in CARRIER_RATIOS and abs(ratio - n) <= 1e-9 * ratio):
        ns = " or ".join(str(k) for k in CARRIER_RATIOS)
        allowed = f"run.isr_hz / N for N = {ns} [Hz]"
        eg = " or ".join(_num(isr_hz / k) for k in CARRIER_RATIOS)
        raise ScenarioError(
            "resolver.excitation_hz",
            ex,
            allowed,
            f"must be {allowed} (e.g. {eg}): every ISR must see a carrier peak (one sample) "
            f"or half a carrier period (several samples); with {_isr_txt(sc)} the ratio "
            f"run.isr_hz / resolver.excitation_hz is {_num(ratio)}",
        )


def _check_samples(sc):
    n = sc["adc"]["samples_per_isr"]
    if n == 2 and round(sc["run"]["isr_hz"] / sc["resolver"]["excitation_hz"]) == 1:
        raise ScenarioError(
            "adc.samples_per_isr",
            n,
            "1, 4, 8 or 16 when run.isr_hz == resolver.excitation_hz (two samples a whole "
            "carrier period apart are not an orthogonal set: sum sin^2 depends on the phase)",
        )


def _check_sample_time(sc):
    t, period_us = sc["adc"]["sample_time_us"], 1e6 / sc["run"]["isr_hz"]
    if t is not None and not t < period_us:
        raise ScenarioError(
            "adc.sample_time_us",
            t,
            f"< the ISR period 1e6 / run.isr_hz = {_num(period_us)} [us] ({_isr_txt(sc)})",
        )


def _check_bandwidth(sc):
    bw, isr_hz = sc["firmware"]["bandwidth_hz"], sc["run"]["isr_hz"]
    if not bw < isr_hz / 4:
        raise ScenarioError(
            "firmware.bandwidth_hz",
            bw,
            f"< run.isr_hz / 4 = {_num(isr_hz / 4)} [Hz] ({_isr_txt(sc)})",
        )


def _check_amp_fractions(sc):
    lo, hi = sc["firmware"]["amp_low_fraction"], sc["firmware"]["amp_high_fraction"]
    if not hi > lo:
        raise ScenarioError(
            "firmware.amp_high_fraction", hi, f"> firmware.amp_low_fraction = {_num(lo)}"
        )


def _check_current_limit(sc):
    fw, pl = sc["firmware"]["current_limit_a"], sc["plant"]["current_limit_a"]
    if not fw <= pl:
        raise ScenarioError(
            "firmware.current_limit_a",
            fw,
            f"<= plant.current_limit_a = {_num(pl)} [A] (the firmware's current scale: "
            "Q15 full scale)",
        )


def _check_shaft(sc):
    pl = sc["plant"]
    if pl["load_inertia_kgm2"] > 0 and not pl["shaft_stiffness_nm_per_rad"] > 0:
        raise ScenarioError(
            "plant.shaft_stiffness_nm_per_rad",
            pl["shaft_stiffness_nm_per_rad"],
            f"> 0 [Nm/rad] when plant.load_inertia_kgm2 > 0 (plant.load_inertia_kgm2 = "
            f"{_num(pl['load_inertia_kgm2'])}; set it to 0 for a rigid shaft)",
        )


def _last_sample_s(sc):
    """Instant of the last ADC sample within the ISR period [s] (as the timeline orders)."""
    T = 1.0 / sc["run"]["isr_hz"]
    n, t0 = sc["adc"]["samples_per_isr"], sc["adc"]["sample_time_us"] * 1e-6
    return max(t - T if (t := t0 + j * T / n) >= T else t for j in range(n))


def _check_latency(sc):
    lat, period_us = sc["plant"]["latency_us"], 1e6 / sc["run"]["isr_hz"]
    if lat is None:
        return
    if not lat <= 2 * period_us:
        raise ScenarioError(
            "plant.latency_us",
            lat,
            f"<= 2 ISR periods = {_num(2 * period_us)} [us] ({_isr_txt(sc)})",
        )
    # The same arithmetic as the timeline's schedule: whole periods, then the offset.
    T, lat_s = period_us * 1e-6, lat * 1e-6
    d = int(math.floor(lat_s / T + 1e-12))
    off = lat_s - d * T
    off = 0.0 if abs(off) < 1e-15 else off
    t_last = _last_sample_s(sc)
    if d == 0 and off < t_last:
        raise ScenarioError(
            "plant.latency_us",
            lat,
            f">= the last ADC sample instant {t_last * 1e6:.4g} [us] (adc.sample_time_us, "
            "adc.samples_per_isr) or >= one ISR period: the command cannot act before the "
            "ISR has its samples",
        )


def _below_nyquist(name):
    section, key = name.split(".")

    def check(sc):
        isr_hz = sc["run"]["isr_hz"]
        if section in sc and not sc[section][key] < isr_hz / 2:
            raise ScenarioError(
                name,
                sc[section][key],
                f"< run.isr_hz / 2 = {_num(isr_hz / 2)} [Hz] ({_isr_txt(sc)})",
            )

    return check


def _unused_under_motion(section, why):
    def check(sc):
        if "motion" not in sc:
            return
        for f in FIELDS[section].values():
            if sc[section][f.key] != f.default:
                raise ScenarioError(
                    f.name,
                    sc[section][f.key],
                    f"{_fmt_value(f.default)} (the default) under prescribed motion ([motion] "
                    f"present): {why}",
                )

    return check


# The [motion] keys only some kinds read, and those kinds: set under another kind they are
# refused.  (motion.max_speed_rpm, which changes nothing without an acceleration, is not:
# the commented default file shows its example, and uncommented it must stay valid.)
_MOTION_KEY_KINDS = {
    "acceleration_rps2": ("ramp",),
    "start_s": ("ramp", "step"),
}


def _motion_key_used(key):
    kinds = _MOTION_KEY_KINDS[key]

    def check(sc):
        mo = sc.get("motion")
        if mo is None or mo["kind"] in kinds or mo[key] == FIELDS["motion"][key].default:
            return
        f = FIELDS["motion"][key]
        default = "absent" if f.default is None else f"{_fmt_value(f.default)} (the default)"
        which = " or ".join(f'"{k}"' for k in kinds)
        raise ScenarioError(
            f.name,
            mo[key],
            f"{default} unless motion.kind = {which}",
            f"must be {default} unless motion.kind = {which}: motion.kind = "
            f"{_fmt_value(mo['kind'])} does not use it",
        )

    return check


def _check_ramp_end(sc):
    mo = sc.get("motion")
    if mo is None or mo["kind"] != "ramp" or mo["max_speed_rpm"] is None:
        return
    top, w0, a = mo["max_speed_rpm"], mo["speed_rpm"], mo["acceleration_rps2"]
    if (top - w0) * a < 0:
        side = ">=" if a > 0 else "<="
        raise ScenarioError(
            "motion.max_speed_rpm",
            top,
            f"{side} motion.speed_rpm = {_num(w0)} [rpm] (the ramp accelerates at "
            f"motion.acceleration_rps2 = {_num(a)} rev/s^2 towards it)",
        )


def _check_firmware(sc):
    from rdc.scenario.firmware_map import check_firmware

    check_firmware(sc)


#: Every condition between keys, in the order they are checked.
RULES = (
    Rule("resolver.excitation_hz", "run.isr_hz / excitation_hz must be 1 or 2", _check_excitation),
    Rule("adc.samples_per_isr", "not 2 when run.isr_hz == resolver.excitation_hz", _check_samples),
    Rule("adc.sample_time_us", f"< {_PERIOD}", _check_sample_time),
    Rule("firmware.bandwidth_hz", "< run.isr_hz / 4", _check_bandwidth),
    Rule("firmware.amp_high_fraction", "> firmware.amp_low_fraction", _check_amp_fractions),
    Rule("firmware.current_limit_a", "<= plant.current_limit_a", _check_current_limit),
    Rule("plant.shaft_stiffness_nm_per_rad", "> 0 when plant.load_inertia_kgm2 > 0", _check_shaft),
    Rule(
        "plant.latency_us",
        f"<= 2 * {_PERIOD}; >= the last ADC sample instant when below one period",
        _check_latency,
    ),
    *(
        Rule(name, "< run.isr_hz / 2", _below_nyquist(name))
        for name in (
            "command.frequency_hz",
            "motion.frequency_hz",
            "firmware.decoupling_filter_hz",
            "disturbance.frequency_hz",
        )
    ),
    Rule(
        "command.kind",
        "every [command] key at its default when [motion] is present",
        _unused_under_motion("command", "the rotor follows the profile, the loop is off"),
    ),
    Rule(
        "disturbance.kind",
        "every [disturbance] key at its default when [motion] is present",
        _unused_under_motion(
            "disturbance",
            "the rotor follows the profile, so a load torque would have no effect",
        ),
    ),
    *(
        Rule(
            f"motion.{key}",
            "unused (default) unless motion.kind = " + " or ".join(kinds),
            _motion_key_used(key),
        )
        for key, kinds in _MOTION_KEY_KINDS.items()
    ),
    Rule(
        "motion.max_speed_rpm",
        "ramp: on the side the acceleration goes ((max_speed_rpm - speed_rpm) * "
        "acceleration_rps2 >= 0)",
        _check_ramp_end,
    ),
    # Last: everything else the parameter compiler refuses, named by scenario key.
    Rule("", "", _check_firmware),
)


def rules_for(name):
    """The documented conditions on key ``name`` (``"section.key"``), joined by ``; ``."""
    return "; ".join(r.doc for r in RULES if r.key == name)


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------


def _suggest(word, candidates):
    m = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return m[0] if m else None


def _unknown_key(section, key, value):
    keys = FIELDS[section]
    allowed = f"a key of [{section}]: " + ", ".join(keys)
    hint = _suggest(key, keys)
    if hint is not None:
        hint = f"{section}.{hint}"
    else:
        elsewhere = [f.name for f in SCHEMA if f.key == key]
        if not elsewhere:
            elsewhere = [f"{s}.{k}" for s in SECTIONS for k in [_suggest(key, FIELDS[s])] if k]
        hint = elsewhere[0] if elsewhere else None
    dym = f" (did you mean {hint}?)" if hint else ""
    return ScenarioError(
        f"{section}.{key}", value, allowed, f"unknown key{dym}; allowed: {allowed}"
    )


def _check_structure(raw):
    """Unknown sections, non-table sections and unknown keys, in file order."""
    for name, table in raw.items():
        if name not in FIELDS:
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
            if key not in FIELDS[name]:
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
        try:
            x = float(v)
        except OverflowError:  # an integer beyond the float range
            raise ScenarioError(field.name, v, allowed) from None
        if not math.isfinite(x):
            raise ScenarioError(
                field.name, v, allowed, f"must be {allowed}; got a non-finite value"
            )
    if not field.contains(x):
        raise ScenarioError(field.name, v, allowed)
    return x


def _derive(sc):
    """Fill the derived values this module can compute (after the excitation check)."""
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
            for f in FIELDS[section].values()
        }
    for i, rule in enumerate(RULES):
        if i == 1:
            _derive(sc)  # the carrier ratio is known to be valid from here on
        rule.check(sc)
    return sc


# --------------------------------------------------------------------------------------
# Reading TOML: size, encoding, and parse errors named by key
# --------------------------------------------------------------------------------------

_HEADER_RE = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")
_KEY_RE = re.compile(
    r"""^\s*((?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*'))*)\s*=(.*)$"""
)  # noqa: E501


def _key_near(lines, i):
    """``(dotted key, value text)`` of the statement on or before line ``i`` (0-based)."""
    for j in range(i, max(-1, i - 1000), -1):
        m = _KEY_RE.match(lines[j])
        if m:
            key = ".".join(p.strip().strip("\"'") for p in m.group(1).split("."))
            table = ""
            for line in reversed(lines[:j]):
                h = _HEADER_RE.match(line)
                if h and not line.lstrip().startswith("[["):
                    table = ".".join(p.strip().strip("\"'") for p in h.group(1).split("."))
                    break
            return (f"{table}.{key}" if table else key), m.group(2).strip(), j
    return None, None, i


def _duplicate_line(lines):
    """0-based line of the first statement tomllib refuses as an overwrite (bisection over
    prefixes: a prefix raises the overwrite error iff it contains that statement)."""

    def overwrites(k):
        try:
            tomllib.loads("\n".join(lines[:k]))
        except tomllib.TOMLDecodeError as e:
            return "overwrite" in str(e) or "twice" in str(e)
        except (RecursionError, ValueError):
            return False
        return False

    lo, hi = 0, len(lines)
    while lo < hi:
        mid = (lo + hi) // 2
        if overwrites(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo - 1


def _value_of(text):
    try:
        return tomllib.loads("v = " + text.split("#")[0])["v"]
    except (tomllib.TOMLDecodeError, RecursionError, ValueError, KeyError):
        return text


def _allowed_for(key, fallback):
    section, _, k = key.partition(".")
    f = FIELDS.get(section, {}).get(k)
    return f.allowed() if f is not None else fallback


def _parse_toml(text, where):
    """``tomllib.loads`` with every failure a ScenarioError (``where``: the file's name)."""
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark is not TOML but harmless
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        msg = str(e)
        if "Cannot overwrite" in msg:
            lines = text.splitlines()
            key, val, j = _key_near(lines, _duplicate_line(lines))
            if key is not None:
                raise ScenarioError(
                    key,
                    _value_of(val),
                    "given once",
                    f"is given twice (or conflicts with an earlier table) at line {j + 1} of "
                    f"{where}; must be given once",
                ) from None
        raise ScenarioError(
            "file",
            where,
            "valid TOML (UTF-8)",
            f"is not valid TOML ({e}); must be valid TOML (UTF-8)",
        ) from None
    except RecursionError:
        lines = text.splitlines()
        deep = [i for i, line in enumerate(lines) if line.count("[") + line.count("{") > _DEEP]
        key, _, j = _key_near(lines, deep[0]) if deep else (None, None, 0)
        allowed = _allowed_for(key or "", "valid TOML without deeply nested arrays")
        raise ScenarioError(
            key or "file",
            where if key is None else f"[[[... (line {j + 1})",
            allowed,
            f"must be {allowed}; got arrays or inline tables nested too deeply to read ({where})",
        ) from None
    except ValueError as e:  # an integer of more digits than Python converts
        lines = text.splitlines()
        m = re.search(rf"[0-9][0-9_]{{{_MAX_DIGITS},}}", text)
        i = text.count("\n", 0, m.start()) if m else 0
        key, _, _ = _key_near(lines, i) if m else (None, None, 0)
        allowed = _allowed_for(key or "", f"integers of at most {_MAX_DIGITS} digits")
        digits = len(m.group(0).replace("_", "")) if m else 0
        raise ScenarioError(
            key or "file",
            where if key is None else (m.group(0)[:40] + "..."),
            allowed,
            f"must be {allowed}; got an integer of {digits} digits at line {i + 1} of {where} "
            f"({e.__class__.__name__}: more than {_MAX_DIGITS} digits cannot be read)",
        ) from None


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
        the value is empty; with key ``section.key`` if the value nests too deeply or is an
        integer of more than 4300 digits.
    """
    if not isinstance(text, str):
        raise ScenarioError("override", text, f"a string {_OVERRIDE_FORM}")
    m = _OVERRIDE_RE.match(text)
    if m is None or not m.group(3).strip():
        raise ScenarioError("override", text, _OVERRIDE_FORM, f"expected {_OVERRIDE_FORM}")
    section, key, raw_value = m.groups()
    name = f"{section}.{key}"
    try:
        parsed = tomllib.loads("v = " + raw_value)
    except tomllib.TOMLDecodeError:
        parsed = None
    except RecursionError:
        allowed = _allowed_for(name, "a TOML value")
        raise ScenarioError(
            name,
            raw_value.strip(),
            allowed,
            f"must be {allowed}; got arrays or inline tables nested too deeply to read",
        ) from None
    except ValueError:
        allowed = _allowed_for(name, "a TOML value")
        digits = max((len(d) for d in re.findall(r"[0-9_]+", raw_value)), default=0)
        raise ScenarioError(
            name,
            raw_value.strip(),
            allowed,
            f"must be {allowed}; got an integer of about "
            f"{digits} digits (more than {_MAX_DIGITS} cannot be read)",
        ) from None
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
    return _resolve(_apply_overrides(_parse_toml(text, "<string>"), overrides))


def overlay_overrides(paths):
    """The settings of overlay files (``--overlay FILE``, e.g. the ``calibration.toml`` of
    ``rdc-emu calibrate``) as ``(section, key, value)`` overrides, file after file (later
    files win when applied in order).  Each file is read as a scenario file (:func:`load`'s
    limits and errors); its keys are validated when the overrides are applied."""
    out = []
    for path in paths:
        raw = _parse_toml(_read_text(path), str(path))
        for section, table in raw.items():
            if not isinstance(table, dict):
                raise ScenarioError(section, table, f"a table [{section}] (in the overlay {path})")
            out += [(section, k, v) for k, v in table.items()]
    return out


def load(path=None, overrides=(), overlays=()):
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or os.PathLike or None
        The TOML file (at most :data:`MAX_FILE_BYTES`); ``None`` = no file (the default
        scenario, plus ``overrides``).
    overrides : iterable of str or (section, key, value)
        As in :func:`loads`.
    overlays : iterable of paths
        TOML files applied on top of the file, in order, before ``overrides``
        (:func:`overlay_overrides`): ``--set`` wins over every overlay.

    Returns
    -------
    dict
        As :func:`loads`.

    Raises
    ------
    ScenarioError
        Key ``"file"`` if the file cannot be read, is larger than 1 MiB or is not valid
        TOML (UTF-8), otherwise the key that is wrong.
    """
    overrides = [*overlay_overrides(overlays), *overrides]
    if path is None:
        return loads("", overrides)
    return _resolve(_apply_overrides(_parse_toml(_read_text(path), str(path)), overrides))


def _read_text(path):
    """A scenario file's text (at most MAX_FILE_BYTES, UTF-8); ScenarioError "file"."""
    try:
        with Path(path).open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)  # never more: /dev/zero stops here
    except OSError as e:
        raise ScenarioError(
            "file",
            str(path),
            "an existing, readable TOML file",
            f"cannot be read ({e.strerror or e}); must be an existing, readable TOML file",
        ) from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(
            "file",
            str(path),
            "a scenario file of at most 1 MiB",
            f"is larger than 1 MiB ({MAX_FILE_BYTES} bytes); must be a scenario file of at "
            "most 1 MiB",
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(
            "file",
            str(path),
            "valid TOML (UTF-8)",
            f"is not valid TOML ({e}); must be valid TOML (UTF-8)",
        ) from None
    return text


def isr_count(sc):
    """Number of ISRs in the run: ``round(duration_s * isr_hz)``, at least 1.

    Parameters
    ----------
    sc : dict
        A resolved scenario (:func:`load`).
    """
    return max(1, int(round(sc["run"]["duration_s"] * sc["run"]["isr_hz"])))


if __name__ == "__main__":  # pragma: no cover
    from rdc.scenario import docs as scenario_docs

    if sys.argv[1:] == ["--defaults"]:
        sys.stdout.write(scenario_docs.DEFAULT_SCENARIO_TEXT)
    else:
        sys.stdout.write(scenario_docs.schema_markdown())


def dumps(sc, header=None):
    """A resolved scenario as TOML text that :func:`loads` turns back into ``sc``: every
    key written (optional keys that resolved to None omitted), floats by ``repr`` (exact).

    Parameters
    ----------
    sc : dict
        A resolved scenario (:func:`load`).
    header : str, optional
        A comment line put first.
    """
    lines = [f"# {header}"] if header else []
    for section, table in sc.items():
        if lines:
            lines.append("")
        lines.append(f"[{section}]")
        for k, v in table.items():
            if hasattr(v, "item") and not isinstance(v, str):
                v = v.item()  # a numpy scalar (its repr is "np.float64(...)") as Python's
            if v is not None:
                lines.append(f"{k} = {_fmt_value(v, limit=10**6)}")
    return "\n".join(lines) + "\n"


def derive(sc, changes=None, overrides=()):
    """A new scenario from a resolved one, validated as a scenario file would be.

    The one way the measurements (bode dwells, datasheet motions, tuning) derive the runs
    they need from the user's scenario: every rule of :data:`RULES` applies to the result,
    with the messages a file would get.

    Parameters
    ----------
    sc : dict
        A resolved scenario (:func:`load`); not modified.
    changes : dict, optional
        ``{section: {key: value}}`` set on a copy of ``sc`` (a section given whole, such as
        ``{"motion": {...}}`` for a section ``sc`` lacks, is added).
    overrides : sequence of str, optional
        ``section.key=value`` texts applied after ``changes`` (as ``--set``).

    Returns
    -------
    dict
        The resolved derived scenario.

    Raises
    ------
    ScenarioError
        The derived scenario breaks a rule (named by its key).
    """
    s = {k: dict(v) for k, v in sc.items()}
    for section, table in (changes or {}).items():
        s.setdefault(section, {}).update(table)
    return loads(dumps(s), list(overrides))
