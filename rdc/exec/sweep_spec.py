"""The sweep model: axes over scenario keys, and the scenarios they expand to.

A :class:`Sweep` (read from a sweep file by :mod:`rdc.exec.sweep_parse`) holds a base
scenario, fixed overrides and axes; scenario ``index`` is rebuilt from it alone.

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
from dataclasses import dataclass, field

import numpy as np

from rdc import scenario as scn
from rdc.errors import SweepError
from rdc.scenario.rules import inert_because

__all__ = [
    "GRID_KINDS",
    "MAX_POINTS",
    "MAX_SCENARIOS",
    "RANDOM_KINDS",
    "Axis",
    "Sweep",
    "SweepError",
    "scenario_field",
    "validate_all",
]

#: More scenarios than this need ``--yes``.
MAX_SCENARIOS = 100_000
#: Points of one linear or log axis at most (a sweep beyond MAX_SCENARIOS needs --yes).
MAX_POINTS = 10 * MAX_SCENARIOS

GRID_KINDS = ("list", "linear", "log")
RANDOM_KINDS = ("uniform", "normal", "loguniform")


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
    # axis_values of recent indices (the batch build and the scenario both ask; a draw costs
    # ~30 us); not part of the sweep: never compared, not pickled
    _values: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_values"] = {}
        return state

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
        """``{axis key: value}`` of scenario ``index`` (grid points and draws).

        Parameters
        ----------
        index : int in 0..count-1
            The scenario.
        """
        hit = self._values.get(index)
        if hit is not None:
            return dict(hit)
        out = self._axis_values(index)
        if len(self._values) >= 4096:
            self._values.clear()
        self._values[index] = out
        return dict(out)

    def _axis_values(self, index):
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
                out[a.key] = _draw(rng, a, scenario_field(a.key, "axes"))
        return out

    def run_seed(self, index):
        """``run.seed`` of scenario ``index`` when neither an axis nor ``[set]`` fixes it.

        Parameters
        ----------
        index : int in 0..count-1
            The scenario.
        """
        return int(np.random.SeedSequence([self.seed, index, 1]).generate_state(1)[0])

    def overrides(self, index):
        """The ``(section, key, value)`` overrides that make scenario ``index`` from the
        base: ``[set]``, then the derived ``run.seed``, then the axes.

        Parameters
        ----------
        index : int in 0..count-1
            The scenario.
        """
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
        """The resolved scenario of ``index``; ScenarioError naming the axis and index.

        Parameters
        ----------
        index : int in 0..count-1
            The scenario.
        """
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


def scenario_field(key, what):
    """The schema field of a ``section.key`` string; SweepError if there is none.

    Parameters
    ----------
    key : str
        ``"section.key"``.
    what : str
        The sweep table it came from (``"axes"``, ``"set"``), prefixed to the error's key.

    Returns
    -------
    rdc.scenario.schema.Field
    """
    section, _, k = key.partition(".")
    if not k or section not in scn.FIELDS or k not in scn.FIELDS[section]:
        known = [f.name for f in scn.SCHEMA]
        hint = scn.suggest(key, known)
        dym = f" (did you mean {hint}?)" if hint else ""
        raise SweepError(
            f"{what}.{key}" if what else key,
            key,
            "a scenario key section.key (docs/scenario.md)",
            f"is not a scenario key{dym}; must be a scenario key section.key (docs/scenario.md)",
        )
    return scn.FIELDS[section][k]


def validate_all(sweep):
    """Load every scenario of the sweep (the same checks and messages as ``rdc-emu run``);
    the first bad one raises SweepError naming the axis and the scenario index.

    An axis over a key that has no effect in one of the scenarios (such as
    ``firmware.cordic_iterations`` where ``firmware.angle`` is a CMSIS one, see
    :data:`rdc.scenario.rules.EFFECTS`) is an error too, even at its default value: its
    rows there would be identical.

    Parameters
    ----------
    sweep : Sweep
        The resolved sweep.
    """
    for i in range(sweep.count):
        sc = sweep.scenario(i)
        for a in sweep.axes:
            now = inert_because(sc, a.key)
            if now is not None:
                raise SweepError(
                    f"axes.{a.key}",
                    sweep.axis_values(i)[a.key],
                    "an axis over a key that has an effect in every scenario",
                    f"has no effect with {now} (scenario {i} of the sweep {sweep.source}): "
                    "its rows would be identical; remove the axis or fix that setting",
                )
