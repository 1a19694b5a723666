"""Sweep files: grids and Monte Carlo draws over scenario keys.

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

Scenario numbering
------------------
The scenarios are the product of the grid axes (in file order, the last axis varying
fastest) times ``samples`` draws: scenario ``index = grid_point * samples + sample``.
The random values of scenario ``index`` are drawn from
``numpy.random.default_rng(SeedSequence([seed, index]))`` in the file order of the
random axes, and its ``run.seed`` is ``SeedSequence([seed, index, 1])``'s first 32-bit
word (unless ``run.seed`` is an axis or in ``[set]``).  A scenario therefore depends on
``(sweep file, index)`` only: any subset can be rerun alone, in any order, on any
machine, and gives the same bits.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rdc import scenario as scn
from rdc.errors import SweepError

__all__ = [
    "MAX_SCENARIOS",
    "Axis",
    "Sweep",
    "SweepError",
    "load_sweep",
    "loads_sweep",
]

#: More scenarios than this need ``--yes``.
MAX_SCENARIOS = 100_000
#: Points of one linear or log axis at most (a sweep beyond MAX_SCENARIOS needs --yes).
MAX_POINTS = 10 * MAX_SCENARIOS

GRID_KINDS = ("list", "linear", "log")
RANDOM_KINDS = ("uniform", "normal", "loguniform")
_SWEEP_KEYS = ("base", "samples", "seed", "metrics", "ranges")
_TOP = ("sweep", "set", "axes")
_AXIS_FORMS = (
    "a non-empty list of values, { linear = [lo, hi], n = N }, { log = [lo, hi], n = N }, "
    "{ uniform = [lo, hi] }, { normal = [mean, sd] } or { loguniform = [lo, hi] }"
)


@dataclass(frozen=True)
class Axis:
    """One axis: ``key`` (``"section.key"``), ``kind`` (``GRID_KINDS`` or
    ``RANDOM_KINDS``), ``values`` (grid: the points) or ``params`` (random: the two
    numbers of the distribution)."""

    key: str
    kind: str
    values: tuple = ()
    params: tuple = ()

    @property
    def random(self):
        return self.kind in RANDOM_KINDS

    def describe(self):
        """The resolved axis as JSON-able data (``sweep.json``)."""
        d = {"key": self.key, "kind": self.kind}
        if self.random:
            d["params"] = list(self.params)
        else:
            d["values"] = list(self.values)
        return d


@dataclass
class Sweep:
    """A resolved sweep: everything needed to rebuild scenario ``index``."""

    base_text: str
    base_path: str | None
    samples: int
    seed: int
    metrics: tuple | None
    fixed: tuple  # ((section, key, value), ...) from [set]
    axes: tuple  # Axis, file order
    source: str = "<string>"
    text: str = ""  # the sweep file as read (kept in sweep.json to rebuild the sweep)
    firmware: object = None  # rdc.sil.build.FirmwareC: a C ISR in place of the model
    ranges: bool = False  # [sweep] ranges: run.ranges in every scenario (rdc-emu ranges DIR)

    @property
    def grid_axes(self):
        return tuple(a for a in self.axes if not a.random)

    @property
    def random_axes(self):
        return tuple(a for a in self.axes if a.random)

    @property
    def grid_size(self):
        return math.prod(len(a.values) for a in self.grid_axes)

    @property
    def count(self):
        """Number of scenarios."""
        return self.grid_size * self.samples

    def axis_values(self, index):
        """``{axis key: value}`` of scenario ``index`` (grid points and draws)."""
        if not 0 <= index < self.count:
            raise IndexError(f"scenario index {index}: must be in 0..{self.count - 1}")
        g, s = divmod(index, self.samples)
        del s  # the draws depend on the index alone
        out = {}
        # mixed-radix digits of g, last grid axis fastest
        sizes = [len(a.values) for a in self.grid_axes]
        digits = []
        for n in reversed(sizes):
            g, d = divmod(g, n)
            digits.append(d)
        for a, d in zip(self.grid_axes, reversed(digits), strict=True):
            out[a.key] = a.values[d]
        if self.random_axes:
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, index]))
            for a in self.random_axes:
                out[a.key] = _draw(rng, a, _field(a.key, "axes"))
        return out

    def run_seed(self, index):
        """``run.seed`` of scenario ``index`` when neither an axis nor ``[set]`` fixes it."""
        return int(np.random.SeedSequence([self.seed, index, 1]).generate_state(1)[0])

    def overrides(self, index):
        """The ``(section, key, value)`` overrides that make scenario ``index`` from the
        base: ``[set]``, then the derived ``run.seed``, then the axes."""
        ov = list(self.fixed)
        named = {f"{s}.{k}" for s, k, _ in ov} | {a.key for a in self.axes}
        if "run.seed" not in named:
            ov.append(("run", "seed", self.run_seed(index)))
        if self.ranges:
            ov.append(("run", "ranges", True))
        for key, v in self.axis_values(index).items():
            section, k = key.split(".", 1)
            ov.append((section, k, v))
        return ov

    def scenario(self, index):
        """The resolved scenario of ``index``; ScenarioError naming the axis and index."""
        try:
            return scn.loads(self.base_text, self.overrides(index))
        except scn.ScenarioError as e:
            axes = ", ".join(a.key for a in self.axes)
            where = "an axis" if e.key in {a.key for a in self.axes} else "a key"
            raise SweepError(
                f"axes.{e.key}" if where == "an axis" else e.key,
                e.value,
                e.allowed,
                f"{e.reason} (scenario {index} of the sweep {self.source}; axes: {axes})",
            ) from None

    def describe(self):
        """The resolved sweep as JSON-able data (``sweep.json``), without the version."""
        return {
            "source": self.source,
            "base": self.base_path,
            "base_sha256": hashlib.sha256(self.base_text.encode()).hexdigest(),
            "samples": self.samples,
            "seed": self.seed,
            "metrics": list(self.metrics) if self.metrics is not None else None,
            "set": {f"{s}.{k}": v for s, k, v in self.fixed},
            "axes": [a.describe() for a in self.axes],
            "count": self.count,
            **({"firmware_c": self.firmware.summary()} if self.firmware is not None else {}),
            **({"ranges": True} if self.ranges else {}),
        }

    def fingerprint(self):
        """SHA-256 of everything that decides the scenarios and their order."""
        d = self.describe()
        d.pop("source")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _draw(rng, axis, fld):
    a, b = axis.params
    if axis.kind == "uniform":
        v = float(rng.uniform(a, b))
    elif axis.kind == "loguniform":
        v = float(math.exp(rng.uniform(math.log(a), math.log(b))))
    else:
        v = float(rng.normal(a, b))
    return int(round(v)) if fld.kind == "int" else v


# --------------------------------------------------------------------------------------
# Parsing and validation
# --------------------------------------------------------------------------------------


def _field(key, what):
    """The schema field of a ``section.key`` string; SweepError if there is none."""
    section, _, k = key.partition(".")
    if not k or section not in scn.FIELDS or k not in scn.FIELDS[section]:
        known = [f.name for f in scn.SCHEMA]
        hint = scn._suggest(key, known)
        dym = f" (did you mean {hint}?)" if hint else ""
        raise SweepError(
            f"{what}.{key}" if what else key,
            key,
            "a scenario key section.key (docs/scenario.md)",
            f"is not a scenario key{dym}; must be a scenario key section.key (docs/scenario.md)",
        )
    return scn.FIELDS[section][k]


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
            f"{form} = {scn._fmt_value(v)}: must be two numbers [a, b]",
        )
    a, b = float(v[0]), float(v[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise SweepError(f"axes.{axis_key}", v, "finite numbers", f"{form} bounds must be finite")
    return a, b


def _check_in_schema(axis_key, fld, v, what):
    """A grid value or range bound must itself be a valid value of the key."""
    try:
        return scn._check_value(fld, v)
    except scn.ScenarioError as e:
        raise SweepError(
            f"axes.{axis_key}", v, e.allowed, f"{what} {scn._fmt_value(v)}: {e.reason}"
        ) from None


def _axis(key, spec):
    fld = _field(key, "axes")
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


def _metric_names():
    from rdc.exec.sweep_run import METRIC_NAMES

    return METRIC_NAMES


def _resolve(raw, source, base_dir, base_text=None):
    for k, v in raw.items():
        if k not in _TOP:
            hint = scn._suggest(k, _TOP)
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
        names = _metric_names()
        if not isinstance(metrics, list) or not metrics:
            raise SweepError("sweep.metrics", metrics, "a non-empty list of metric names")
        for m in metrics:
            if m not in names:
                hint = scn._suggest(str(m), names)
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
        fld = _field(key, "set")
        try:
            v = scn._check_value(fld, v)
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
        raise SweepError(
            "sweep.samples",
            None,
            "an integer >= 1",
            f"is required with random axes ({first.key} is {first.kind}); set "
            "sweep.samples, the draws per grid point",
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


def loads_sweep(text, source="<string>", base_dir=".", base_text=None):
    """Resolve a sweep given as TOML text (``base`` relative to ``base_dir``; or, when
    ``base_text`` is given, that text as the base scenario)."""
    try:
        raw = tomllib.loads(text.removeprefix("\ufeff"))
    except (tomllib.TOMLDecodeError, RecursionError, ValueError) as e:
        raise SweepError("file", source, "valid TOML", f"is not valid TOML ({e})") from None
    sweep = _resolve(raw, source, base_dir, base_text)
    sweep.text = text
    return sweep


def _read(path, key, value):
    """A file's text through ``scenario``'s bounded reader (at most its MAX_FILE_BYTES,
    UTF-8: ``/dev/zero`` stops at once); SweepError naming ``key``."""
    try:
        return scn._read_text(path)
    except scn.ScenarioError as e:
        raise SweepError(key, value, e.allowed, e.reason) from None


def load_sweep(path):
    """Read and resolve a sweep file; SweepError (exit 2) naming the key on bad input."""
    text = _read(path, "file", str(path))
    return loads_sweep(text, source=str(path), base_dir=Path(path).parent)


def validate_all(sweep):
    """Load every scenario of the sweep (the same checks and messages as ``rdc-emu run``);
    the first bad one raises SweepError naming the axis and the scenario index."""
    for i in range(sweep.count):
        sweep.scenario(i)
