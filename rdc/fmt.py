"""Values and numbers as the messages, tables and generated docs write them.

The one place a value is turned into text for a person: TOML-like values in error messages
(:func:`fmt_value`), bounds and derived numbers (:func:`fmt_num`), the kind of a value
(:func:`type_name`).  Imports nothing of ``rdc``: every floor may use it.
"""

import json
import math


def fmt_value(v, limit=160, _depth=0):
    """A value written as TOML would write it (strings quoted, bools lower case), at most
    ``limit`` characters; nesting deeper than 4 levels is shown as ``...`` and integers
    beyond 64 bits in hex (``str`` refuses more than 4300 digits).

    Parameters
    ----------
    v : object
        The value (str, bool, int, float, list, dict, None, ...).
    limit : int > 0
        At most this many characters (longer text ends with ``...``).
    """
    if _depth > 4:
        return "..."
    if isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, str):
        s = json.dumps(v[: limit + 2])
    elif isinstance(v, int):
        s = str(v) if v.bit_length() <= 64 else f"{v:#x}"[: limit + 2]
    elif isinstance(v, float):
        s = repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("-inf", "inf")[v > 0])
    elif isinstance(v, dict):
        items = list(v.items())[:20]
        s = "{ " + ", ".join(f"{k} = {fmt_value(x, limit, _depth + 1)}" for k, x in items)
        s = "{}" if not v else s + (", ... }" if len(v) > 20 else " }")
    elif isinstance(v, list):
        s = "[" + ", ".join(fmt_value(x, limit, _depth + 1) for x in v[:20])
        s += ", ...]" if len(v) > 20 else "]"
    else:
        s = str(v)
    if len(s) > limit:
        s = s[: limit - 3] + "..."
    return s


def fmt_num(x):
    """A bound or derived number, short: 4000 not 4000.0, 0.0002 not 2e-4.

    Parameters
    ----------
    x : float or int
        The number.
    """
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    if isinstance(x, float):
        return f"{x:.6g}" if len(repr(x)) > 12 else repr(x)
    if isinstance(x, int) and x > 2**20 and (x + 1) & x == 0:
        return f"2^{x.bit_length()}-1"
    return str(x)


def type_name(v):
    """``"an integer"``, ``"a string"``, ... for an error message.

    Parameters
    ----------
    v : object
        The value.
    """
    for t, name in ((bool, "a bool"), (str, "a string"), (int, "an integer"), (float, "a float")):
        if isinstance(v, t):
            return name
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return f"a {type(v).__name__}"


def fmt_metric(v, unit=""):
    """A figure of a printed summary table: ``-`` for None, floats to 4 significant
    digits, then ``unit`` (e.g. ``" s"``).

    Parameters
    ----------
    v : float, int or None
        The figure.
    unit : str
        Appended to a number.
    """
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}{unit}"
    return f"{v}{unit}"


def csv_cell(v):
    """A value as a CSV cell: empty for None, floats by ``repr`` (they read back exactly),
    ``true``/``false`` for bools.

    Parameters
    ----------
    v : object
        The value.
    """
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def finite_or_none(o):
    """``o`` with every non-finite float, in nested dicts, lists and tuples too, replaced
    by None (JSON has no inf or NaN); tuples become lists.

    Parameters
    ----------
    o : object
        A JSON-able value (dicts, lists, tuples, floats, ...).
    """
    if isinstance(o, dict):
        return {k: finite_or_none(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [finite_or_none(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o
