"""The structure of a scenario document: its sections and keys are the schema's (unknown
names refused with the closest valid one suggested).  Used by ``rdc.scenario.resolve`` for
a whole document and by ``rdc.scenario.overrides`` for an overlay file (whose errors then
name the file)."""

from __future__ import annotations

import difflib

from rdc.fmt import type_name as _type_name
from rdc.scenario.schema import FIELDS, SCHEMA, SECTIONS, ScenarioError

__all__ = ["check_structure", "suggest"]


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
