"""The structure of a scenario document and its values: its sections and keys are the
schema's (unknown names refused with the closest valid one suggested), each value of the
key's type and in its range.  Used by ``rdc.scenario.resolve`` for a whole document and by
``rdc.scenario.overrides`` for an overlay file (whose errors then name the file)."""

from __future__ import annotations

import difflib
import math

from rdc.fmt import fmt_value as _fmt_value
from rdc.fmt import type_name as _type_name
from rdc.scenario.schema import FIELDS, SCHEMA, SECTIONS, ScenarioError

__all__ = ["check_structure", "check_value", "suggest"]


def suggest(word, candidates):
    """The closest of ``candidates`` to ``word`` (for "did you mean"), or None.

    Parameters
    ----------
    word : str
        The unknown name.
    candidates : iterable of str
        The valid names.

    Returns
    -------
    str or None
        ``difflib.get_close_matches`` at cutoff 0.6, the best one.
    """
    m = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return m[0] if m else None


def _unknown_key(section, key, value):
    keys = FIELDS[section]
    allowed = f"a key of [{section}]: " + ", ".join(keys)
    hint = suggest(key, keys)
    if hint is not None:
        hint = f"{section}.{hint}"
    else:
        elsewhere = [f.name for f in SCHEMA if f.key == key]
        if not elsewhere:
            elsewhere = [f"{s}.{k}" for s in SECTIONS for k in [suggest(key, FIELDS[s])] if k]
        hint = elsewhere[0] if elsewhere else None
    dym = f" (did you mean {hint}?)" if hint else ""
    return ScenarioError(
        f"{section}.{key}", value, allowed, f"unknown key{dym}; allowed: {allowed}"
    )


def check_structure(raw):
    """Refuse (ScenarioError) unknown sections, non-table sections and unknown keys of the
    raw TOML document ``raw``, in file order.

    Parameters
    ----------
    raw : dict
        The parsed TOML document.
    """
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
            hint = suggest(name, SECTIONS)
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


def check_value(field, v):
    """Type- and range-check one value; return it converted (int -> float for floats).

    Parameters
    ----------
    field : rdc.scenario.schema.Field
        The key's declaration.
    v : object
        The value as TOML gave it.

    Returns
    -------
    object
        ``v``, an ``int`` converted to ``float`` for a float key.

    Raises
    ------
    ScenarioError
        Naming the key, the value and what is allowed: a wrong type (``bool`` is never a
        number; a float is not an integer), a string outside the choices (with the closest
        one suggested), a non-finite float or a value out of range.
    """
    # (the allowed-values text is built only for a message: a sweep checks every value of
    # every scenario)

    def wrong_type():
        allowed = field.allowed()
        return ScenarioError(field.name, v, allowed, f"must be {allowed}; got {_type_name(v)}")

    if field.kind == "bool":
        if not isinstance(v, bool):
            raise wrong_type()
        return v
    if field.kind == "enum":
        if not isinstance(v, str):
            raise wrong_type()
        if v not in field.choices:
            hint = suggest(v, field.choices)
            dym = f"; did you mean {_fmt_value(hint)}?" if hint else ""
            allowed = field.allowed()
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
            raise ScenarioError(field.name, v, field.allowed()) from None
        if not math.isfinite(x):
            allowed = field.allowed()
            raise ScenarioError(
                field.name, v, allowed, f"must be {allowed}; got a non-finite value"
            )
    if not field.contains(x):
        raise ScenarioError(field.name, v, field.allowed())
    return x
