"""``--set`` overrides (``section.key=value``) and ``--overlay`` files, applied to a
scenario's TOML document before it is validated."""

from __future__ import annotations

import re
import tomllib

from rdc.fmt import type_name as _type_name
from rdc.scenario.reader import MAX_DIGITS, allowed_for, parse_toml, read_text
from rdc.scenario.schema import FIELDS, ScenarioError
from rdc.scenario.structure import check_structure, check_value

__all__ = ["apply_overrides", "overlay_overrides", "parse_override"]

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
        Names are not checked here; ``load`` checks them.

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
        allowed = allowed_for(name, "a TOML value")
        raise ScenarioError(
            name,
            raw_value.strip(),
            allowed,
            f"must be {allowed}; got arrays or inline tables nested too deeply to read",
        ) from None
    except ValueError:
        allowed = allowed_for(name, "a TOML value")
        digits = max((len(d) for d in re.findall(r"[0-9_]+", raw_value)), default=0)
        raise ScenarioError(
            name,
            raw_value.strip(),
            allowed,
            f"must be {allowed}; got an integer of about "
            f"{digits} digits (more than {MAX_DIGITS} cannot be read)",
        ) from None
    if parsed is not None and list(parsed) == ["v"]:
        value = parsed["v"]
    else:
        value = raw_value.strip()
    return section, key, value


def apply_overrides(raw, overrides):
    """Set each override on the raw (unchecked) TOML document ``raw``, in order.

    Parameters
    ----------
    raw : dict
        The parsed TOML document; modified in place.
    overrides : iterable of str or (section, key, value)
        ``section.key=value`` texts (:func:`parse_override`) or triples; a triple's value
        ``None`` removes the key (its default applies, as ``None`` in a resolved scenario
        says).

    Returns
    -------
    dict
        ``raw``.

    Raises
    ------
    ScenarioError
        Key ``"override"`` for an override of neither form; the section's name if ``raw``
        has it as something other than a table.
    """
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
        if value is None and not isinstance(item, str):
            table.pop(key, None)  # a triple's None: the key's default (as a resolved None)
        else:
            table[key] = value
    return raw


def overlay_overrides(paths):
    """The settings of overlay files (``--overlay FILE``, e.g. the ``calibration.toml`` of
    ``rdc-emu calibrate``) as ``(section, key, value)`` overrides, file after file (later
    files win when applied in order).  Each file is read as a scenario file (``load``'s
    limits and errors); its keys and each value are checked here (the message names the
    file), the rules between keys when the overrides are applied.

    Parameters
    ----------
    paths : iterable of str or os.PathLike
        The overlay files, in order.

    Returns
    -------
    list of (section, key, value)
        Every setting of every file.

    Raises
    ------
    ScenarioError
        As :func:`rdc.scenario.reader.read_text` and :func:`rdc.scenario.reader.parse_toml`;
        the name of a top-level entry that is not a table; an unknown section or key
        (:func:`rdc.scenario.structure.check_structure`) or a value of the wrong type or
        out of range (:func:`rdc.scenario.structure.check_value`), the message naming the
        file.
    """
    out = []
    for path in paths:
        raw = parse_toml(read_text(path), str(path))
        for section, table in raw.items():
            if not isinstance(table, dict):
                raise ScenarioError(section, table, f"a table [{section}] (in the overlay {path})")
        try:
            # an unknown section or key, a value of the wrong type or out of its range:
            # the message names the file (the rules between keys are checked once the
            # whole scenario is known)
            check_structure(raw)
            for section, table in raw.items():
                for k, v in table.items():
                    check_value(FIELDS[section][k], v)
        except ScenarioError as e:
            raise ScenarioError(
                e.key, e.value, e.allowed, f"{e.reason} (in the overlay {path})"
            ) from None
        for section, table in raw.items():
            out += [(section, k, v) for k, v in table.items()]
    return out
