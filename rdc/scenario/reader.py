"""Reading scenario TOML: a bounded file read, and the parse with line-precise messages.

A file is at most :data:`MAX_FILE_BYTES` (1 MiB), UTF-8 (a byte-order mark is accepted).
Every failure of :mod:`tomllib` becomes a ScenarioError naming the key on the offending line
where there is one (a key given twice, arrays nested too deeply, an integer of more digits
than Python converts), else ``"file"``.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

from rdc.scenario.schema import FIELDS, ScenarioError

__all__ = ["MAX_DIGITS", "MAX_FILE_BYTES", "allowed_for", "parse_toml", "read_text"]

#: Largest scenario file read (a scenario is a few kB; this bounds time and memory).
MAX_FILE_BYTES = 2**20
#: Python refuses to convert longer decimal integers (sys.int_info.default_max_str_digits).
MAX_DIGITS = sys.get_int_max_str_digits() or 4300
_DEEP = 64  # brackets on one line beyond which nesting is reported as too deep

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


def allowed_for(key, fallback):
    """What key ``key`` allows (its schema text), or ``fallback`` if it is not a key.

    Parameters
    ----------
    key : str
        ``"section.key"`` (anything else gives ``fallback``).
    fallback : str
        The text for a name that is not a scenario key.
    """
    section, _, k = key.partition(".")
    f = FIELDS.get(section, {}).get(k)
    return f.allowed() if f is not None else fallback


def parse_toml(text, where):
    """``tomllib.loads`` with every failure a ScenarioError (``where``: the file's name).

    Parameters
    ----------
    text : str
        TOML text (a leading UTF-8 byte-order mark is dropped).
    where : str
        The file's name for the messages (``"<string>"`` for text).

    Returns
    -------
    dict
        The TOML document, unchecked.

    Raises
    ------
    ScenarioError
        A key given twice (named, with its line), a syntax error (key ``"file"``), arrays
        nested too deeply or an integer of more than :data:`MAX_DIGITS` digits (the key on
        that line, else ``"file"``).
    """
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
        allowed = allowed_for(key or "", "valid TOML without deeply nested arrays")
        raise ScenarioError(
            key or "file",
            where if key is None else f"[[[... (line {j + 1})",
            allowed,
            f"must be {allowed}; got arrays or inline tables nested too deeply to read ({where})",
        ) from None
    except ValueError as e:  # an integer of more digits than Python converts
        lines = text.splitlines()
        m = re.search(rf"[0-9][0-9_]{{{MAX_DIGITS},}}", text)
        i = text.count("\n", 0, m.start()) if m else 0
        key, _, _ = _key_near(lines, i) if m else (None, None, 0)
        allowed = allowed_for(key or "", f"integers of at most {MAX_DIGITS} digits")
        digits = len(m.group(0).replace("_", "")) if m else 0
        raise ScenarioError(
            key or "file",
            where if key is None else (m.group(0)[:40] + "..."),
            allowed,
            f"must be {allowed}; got an integer of {digits} digits at line {i + 1} of {where} "
            f"({e.__class__.__name__}: more than {MAX_DIGITS} digits cannot be read)",
        ) from None


def read_text(path):
    """A scenario file's text: at most :data:`MAX_FILE_BYTES` read, UTF-8 decoded.

    Parameters
    ----------
    path : str or os.PathLike
        The file (never more than ``MAX_FILE_BYTES + 1`` bytes are read: ``/dev/zero``
        stops at once).

    Returns
    -------
    str
        The text.

    Raises
    ------
    ScenarioError
        Key ``"file"``: the file cannot be read, is larger than 1 MiB or is not UTF-8.
    """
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
