"""Resolving scenarios: structure and value checks, defaults, derived values, the rules;
:func:`load` / :func:`loads` (file or text, overrides, overlays), :func:`dumps` and
:func:`derive`.

* Unknown sections and keys are errors (the closest valid name is suggested).
* ``bool`` is never accepted as a number; an ``int`` is accepted for a float key (and
  converted to ``float``); a float is not accepted for an integer key; strings only from
  the allowed set; floats must be finite.
* ``adc.sample_time_us`` is resolved here (the carrier peak) once the carrier ratio is
  known to be valid (after the first rule).
"""

from __future__ import annotations

from rdc.fmt import fmt_value as _fmt_value
from rdc.scenario.overrides import apply_overrides, overlay_overrides
from rdc.scenario.reader import parse_toml, read_text
from rdc.scenario.rules import RULES
from rdc.scenario.schema import FIELDS, SECTIONS
from rdc.scenario.structure import check_structure as _check_structure
from rdc.scenario.structure import check_value, suggest

__all__ = [
    "check_value",
    "derive",
    "dumps",
    "isr_count",
    "load",
    "loads",
    "resolve",
    "suggest",
]


def _derive(sc):
    """Fill the derived values this module can compute (after the excitation check)."""
    adc = sc["adc"]
    if adc["sample_time_us"] is None:
        # Carrier peak 1/(4 f_ex) modulo the ISR period T.  With f_ex = f_isr / n
        # (n integer, checked) that is n/4 periods, i.e. (n mod 4)/4 of T: exact.
        isr_hz = sc["run"]["isr_hz"]
        n = round(isr_hz / sc["resolver"]["excitation_hz"])
        adc["sample_time_us"] = (n % 4) * 0.25 * (1e6 / isr_hz)


def resolve(raw):
    """Check and resolve a raw TOML document (overrides applied) into a scenario.

    Parameters
    ----------
    raw : dict
        The parsed TOML document.

    Returns
    -------
    dict
        As :func:`loads`.

    Raises
    ------
    ScenarioError
        The first thing wrong, in order: structure (sections, keys), each value, then each
        rule of :data:`rdc.scenario.rules.RULES`.
    """
    _check_structure(raw)
    sc = {}
    for section in SECTIONS:
        if section == "motion" and "motion" not in raw:
            continue
        table = raw.get(section, {})
        sc[section] = {
            f.key: (check_value(f, table[f.key]) if f.key in table else f.default)
            for f in FIELDS[section].values()
        }
    for i, rule in enumerate(RULES):
        if i == 1:
            _derive(sc)  # the carrier ratio is known to be valid from here on
        rule.check(sc)
    return sc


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
    return resolve(apply_overrides(parse_toml(text, "<string>"), overrides))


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
    return resolve(apply_overrides(parse_toml(read_text(path), str(path)), overrides))


def isr_count(sc):
    """Number of ISRs in the run: ``round(duration_s * isr_hz)``, at least 1.

    Parameters
    ----------
    sc : dict
        A resolved scenario (:func:`load`).
    """
    return max(1, int(round(sc["run"]["duration_s"] * sc["run"]["isr_hz"])))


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
