"""Sweep files: parsing and validation (the model: :mod:`rdc.exec.sweep_spec`).

A sweep file is TOML::

    [sweep]
    base = "base.toml"      # optional: a scenario file, relative to the sweep file
    samples = 200           # optional, default 1: Monte Carlo draws per grid point
    seed = 1                # seeds the draws and every scenario's run.seed (default 0)
    metrics = ["overshoot_pct", "err_rms"]   # optional: default every metric

    [set]                   # optional: fixed overrides, as --set would give them
    "run.duration_s" = 0.2

    [axes]                  # each key a scenario key; each value one of:
    "firmware.rdc" = ["traditional", "observer"]                 # a list (grid axis)
    "firmware.bandwidth_hz" = { linear = [300.0, 900.0], n = 7 }  # grid, ends included
    "plant.inertia_kgm2" = { log = [1e-4, 1e-3], n = 5 }          # grid, log-spaced
    "firmware.kt_over_j_est" = { uniform = [750.0, 7500.0] }      # drawn per sample
    "resolver.noise_v_rms" = { normal = [0.01, 0.002] }           # (mean, sd)
    "resolver.amplitude_imbalance" = { loguniform = [1e-4, 0.05] }


How the scenarios are numbered and drawn: :mod:`rdc.exec.sweep_spec`.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from rdc import scenario as scn
from rdc.errors import SweepError
from rdc.exec.sweep_columns import METRIC_NAMES
from rdc.exec.sweep_spec import (
    GRID_KINDS,
    MAX_POINTS,
    MAX_SCENARIOS,
    RANDOM_KINDS,
    Axis,
    Sweep,
    scenario_field,
)
from rdc.fmt import fmt_value as _fmt_value

__all__ = ["load_sweep", "loads_sweep"]

_SWEEP_KEYS = ("base", "samples", "seed", "metrics", "ranges")
_TOP = ("sweep", "set", "axes")
_AXIS_FORMS = (
    "a non-empty list of values, { linear = [lo, hi], n = N }, { log = [lo, hi], n = N }, "
    "{ uniform = [lo, hi] }, { normal = [mean, sd] } or { loguniform = [lo, hi] }"
)


def _flatten_set(table, prefix=""):
    """``[set]`` entries as ``"section.key" -> value``: quoted dotted keys or sub-tables."""
    out = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        items = (
            _flatten_set(v, f"{name}.").items()
            if isinstance(v, dict) and "." not in k and not prefix
            else [(name, v)]
        )
        for key, value in items:
            if key in out:
                raise SweepError(
                    f"set.{key}", value, "each key once", "is given twice (quoted and as a table)"
                )
            out[key] = value
    return out


def _number(v):
    return isinstance(v, int | float) and not isinstance(v, bool)


def _pair(axis_key, form, v, fld):
    if not (isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v)):
        raise SweepError(
            f"axes.{axis_key}",
            v,
            f"two numbers [a, b] for {form}",
            f"{form} = {_fmt_value(v)}: must be two numbers [a, b]",
        )
    a, b = float(v[0]), float(v[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise SweepError(f"axes.{axis_key}", v, "finite numbers", f"{form} bounds must be finite")
    return a, b


def _check_in_schema(axis_key, fld, v, what):
    """A grid value or range bound must itself be a valid value of the key."""
    try:
        return scn.check_value(fld, v)
    except scn.ScenarioError as e:
        raise SweepError(
            f"axes.{axis_key}", v, e.allowed, f"{what} {_fmt_value(v)}: {e.reason}"
        ) from None


def _axis(key, spec):
    fld = scenario_field(key, "axes")
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"axes.{key}", spec, "a non-empty list", "must be a non-empty list")
        vals = tuple(_check_in_schema(key, fld, v, "the value") for v in spec)
        return Axis(key, "list", values=vals)
    if not isinstance(spec, dict):
        raise SweepError(f"axes.{key}", spec, _AXIS_FORMS, f"must be {_AXIS_FORMS}")
    forms = [k for k in spec if k in GRID_KINDS[1:] + RANDOM_KINDS]
    extra = [k for k in spec if k not in GRID_KINDS[1:] + RANDOM_KINDS + ("n",)]
    if len(forms) != 1 or extra:
        raise SweepError(f"axes.{key}", spec, _AXIS_FORMS, f"must be {_AXIS_FORMS}")
    form = forms[0]
    if fld.kind not in ("float", "int") or fld.choices:
        raise SweepError(
            f"axes.{key}",
            spec,
            f"a list of values ({key} is {fld.allowed()})",
            f"{form} needs a numeric key; {key} is {fld.allowed()}: give a list of values",
        )
    a, b = _pair(key, form, spec[form], fld)
    if form in GRID_KINDS:
        n = spec.get("n")
        if n is None:
            raise _missing(
                f"axes.{key}",
                f"an integer n in 2..{MAX_POINTS}",
                f"axes.{key} has no n: a {form} axis needs n, the number of points, an "
                f"integer in 2..{MAX_POINTS} (ends included)",
            )
        if not (isinstance(n, int) and not isinstance(n, bool)) or not 2 <= n <= MAX_POINTS:
            raise SweepError(
                f"axes.{key}",
                n,
                f"an integer n in 2..{MAX_POINTS}",
                f"n must be an integer in 2..{MAX_POINTS} (ends included)",
            )
        if form == "log":
            if a <= 0 or b <= 0:
                raise SweepError(f"axes.{key}", spec[form], "bounds > 0", "log bounds must be > 0")
            pts = np.geomspace(a, b, n)
        else:
            pts = np.linspace(a, b, n)
        if fld.kind == "int":
            ints = [int(round(p)) for p in pts]
            if len(set(ints)) != len(ints):
                raise SweepError(
                    f"axes.{key}",
                    spec,
                    "distinct integers",
                    f"{form} with n = {n} repeats integers of the int key {key}: use a list",
                )
            pts = ints
        else:
            pts = [float(p) for p in pts]
        vals = tuple(_check_in_schema(key, fld, v, "the point") for v in pts)
        return Axis(key, form, values=vals)
    if "n" in spec:
        raise SweepError(
            f"axes.{key}", spec, f"{form} without n", f"{form} is drawn per sample: drop n"
        )
    if form == "normal":
        if not b > 0:
            raise SweepError(
                f"axes.{key}", spec[form], "[mean, sd] with sd > 0", "normal sd must be > 0"
            )
    else:
        if not a < b:
            raise SweepError(
                f"axes.{key}", spec[form], "[lo, hi] with lo < hi", f"{form} needs lo < hi"
            )
        if form == "loguniform" and a <= 0:
            raise SweepError(
                f"axes.{key}", spec[form], "bounds > 0", "loguniform bounds must be > 0"
            )
    return Axis(key, form, params=(a, b))


def _resolve(raw, source, base_dir, base_text=None):
    for k, v in raw.items():
        if k not in _TOP:
            hint = scn.suggest(k, _TOP)
            dym = f" (did you mean [{hint}]?)" if hint else ""
            raise SweepError(
                k,
                v,
                "the tables [sweep], [set], [axes]",
                f"unknown table{dym}; allowed: [sweep], [set], [axes]",
            )
        if not isinstance(v, dict):
            raise SweepError(k, v, f"a table [{k}]", f"must be a table [{k}]")
    sw = raw.get("sweep", {})
    for k, v in sw.items():
        if k not in _SWEEP_KEYS:
            raise SweepError(
                f"sweep.{k}",
                v,
                "one of " + ", ".join(_SWEEP_KEYS),
                "unknown key; allowed: " + ", ".join(_SWEEP_KEYS),
            )
    samples_given = "samples" in sw
    samples = sw.get("samples", 1)
    if not (isinstance(samples, int) and not isinstance(samples, bool)) or not (
        1 <= samples <= MAX_SCENARIOS * 10
    ):
        raise SweepError("sweep.samples", samples, f"an integer in 1..{MAX_SCENARIOS * 10}")
    seed = sw.get("seed", 0)
    if not (isinstance(seed, int) and not isinstance(seed, bool)) or not 0 <= seed < 2**63:
        raise SweepError("sweep.seed", seed, "an integer in 0..2^63-1")
    metrics = sw.get("metrics")
    if metrics is not None:
        names = METRIC_NAMES
        if not isinstance(metrics, list) or not metrics:
            raise SweepError("sweep.metrics", metrics, "a non-empty list of metric names")
        for m in metrics:
            if m not in names:
                hint = scn.suggest(str(m), names)
                dym = f" (did you mean {hint!r}?)" if hint else ""
                raise SweepError(
                    "sweep.metrics",
                    m,
                    "one of " + ", ".join(names),
                    f"unknown metric{dym}; allowed: " + ", ".join(names),
                )
        metrics = tuple(dict.fromkeys(metrics))
    ranges = sw.get("ranges", False)
    if not isinstance(ranges, bool):
        raise SweepError("sweep.ranges", ranges, "true or false")
    base_path = sw.get("base")
    if base_text is not None:
        pass  # rebuilt from sweep.json: the base as it was when the sweep started
    elif base_path is None:
        base_text = ""
    else:
        if not isinstance(base_path, str) or not base_path:
            raise SweepError("sweep.base", base_path, "a scenario file path (a string)")
        base_text = _read(Path(base_dir) / base_path, "sweep.base", base_path)
        # the base must be a valid scenario on its own
        try:
            scn.loads(base_text)
        except scn.ScenarioError as e:
            raise SweepError(
                e.key, e.value, e.allowed, f"{e.reason} (in sweep.base {base_path})"
            ) from None
    fixed = []
    for key, v in _flatten_set(raw.get("set", {})).items():
        fld = scenario_field(key, "set")
        try:
            v = scn.check_value(fld, v)
        except scn.ScenarioError as e:
            raise SweepError(f"set.{key}", v, e.allowed, e.reason) from None
        fixed.append((fld.section, fld.key, v))
    axes_raw = raw.get("axes", {})
    axes = []
    for key, spec in axes_raw.items():
        if isinstance(spec, dict) and "." not in key and key in scn.FIELDS:
            # [axes.firmware] sub-table form: "rdc" = [...] under [axes.firmware]
            for k2, s2 in spec.items():
                axes.append(_axis(f"{key}.{k2}", s2))
        else:
            axes.append(_axis(key, spec))
    seen = set()
    for a in axes:
        if a.key in seen:
            raise SweepError(f"axes.{a.key}", a.key, "each key once", "is given twice")
        seen.add(a.key)
        if a.key in {f"{s}.{k}" for s, k, _ in fixed}:
            raise SweepError(
                f"axes.{a.key}", a.key, "a key not also in [set]", "is both an axis and in [set]"
            )
    if any(a.random for a in axes) and not samples_given:
        first = next(a for a in axes if a.random)
        raise _missing(
            "sweep.samples",
            "an integer >= 1",
            f"sweep.samples is missing: it is required with random axes ({first.key} is "
            f"{first.kind}); set sweep.samples, the draws per grid point",
        )
    sweep = Sweep(
        base_text=base_text,
        base_path=base_path,
        samples=samples,
        seed=seed,
        metrics=metrics,
        fixed=tuple(fixed),
        axes=tuple(axes),
        source=source,
        ranges=ranges,
    )
    return sweep


def _missing(key, allowed, message):
    """A SweepError about ``key`` that has no value to show (absent, or text that is not a
    file): its message is ``message`` alone, not ``key = value: reason``."""
    e = SweepError(key, None, allowed, message)
    e.args = (message,)
    return e


def loads_sweep(text, source="<string>", base_dir=".", base_text=None):
    """Resolve a sweep given as TOML text (``base`` relative to ``base_dir``; or, when
    ``base_text`` is given, that text as the base scenario).

    Parameters
    ----------
    text : str
        The sweep file's TOML text.
    source : str
        Its name for the messages and ``sweep.json``.
    base_dir : str or os.PathLike
        The directory ``sweep.base`` is relative to.
    base_text : str, optional
        The base scenario's text (a sweep rebuilt from ``sweep.json``); ``sweep.base`` is
        then not read.

    Returns
    -------
    rdc.exec.sweep_spec.Sweep

    Raises
    ------
    SweepError
        Naming the key (exit 2) on bad input.
    """
    try:
        raw = tomllib.loads(text.removeprefix("\ufeff"))
    except (tomllib.TOMLDecodeError, RecursionError, ValueError) as e:
        if source == "<string>":  # text, not a file: no name to show
            msg = f"the sweep text is not valid TOML ({e})"
            raise _missing("file", "valid TOML", msg) from None
        raise SweepError("file", source, "valid TOML", f"is not valid TOML ({e})") from None
    sweep = _resolve(raw, source, base_dir, base_text)
    sweep.text = text
    return sweep


def _read(path, key, value):
    """A file's text through ``scenario``'s bounded reader (at most its MAX_FILE_BYTES,
    UTF-8: ``/dev/zero`` stops at once); SweepError naming ``key``."""
    try:
        return scn.read_text(path)
    except scn.ScenarioError as e:
        raise SweepError(key, value, e.allowed, e.reason) from None


def load_sweep(path):
    """Read and resolve a sweep file; SweepError (exit 2) naming the key on bad input.

    Parameters
    ----------
    path : str or os.PathLike
        The sweep file (read through the scenario reader's bounds).

    Returns
    -------
    rdc.exec.sweep_spec.Sweep
    """
    text = _read(path, "file", str(path))
    return loads_sweep(text, source=str(path), base_dir=Path(path).parent)
