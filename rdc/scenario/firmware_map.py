"""The scenario -> firmware mapping, declared once, and the compiler's errors in scenario terms.

:data:`MAP` says, for every ``FirmwareConfig`` field, which scenario key it is or which
function of named keys (``kt_over_j_est <- plant.kt_nm_per_a / (plant.inertia_kgm2 +
plant.load_inertia_kgm2)`` unless ``firmware.kt_over_j_est`` is given, ...).
:func:`firmware_config` builds the config from it; :func:`scenario_error` turns a
``GainError`` (which names the compiler's own fields) into a ``ScenarioError`` naming the
scenario key(s) the field comes from, their values and the range of the named key that
the firmware can represent, the other keys as they are.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from firmware_model.gains import GainError
from firmware_model.params import FirmwareConfig, compile_params
from rdc.errors import ScenarioError
from rdc.fmt import fmt_num as _num
from rdc.scenario.schema import field

__all__ = [
    "BY_FIELD",
    "MAP",
    "Source",
    "check_firmware",
    "compile_firmware",
    "firmware_config",
    "scenario_error",
]

_KEY_RE = re.compile(r"\b[a-z]+\.[a-z0-9_]+\b")


@dataclass(frozen=True)
class Source:
    """Where FirmwareConfig ``field`` comes from: the scenario key ``expr``, or ``fn`` of
    the keys named in the formula ``expr`` (in order); ``unless``: an optional key that,
    when given, is used instead."""

    field: str
    expr: str
    fn: object = None
    unless: str | None = None

    def __post_init__(self):
        # the keys of the formula, parsed once (a sweep evaluates every field per scenario)
        object.__setattr__(self, "_formula_keys", tuple(_KEY_RE.findall(self.expr)))

    def keys(self, sc):
        """The scenario keys this field is made of in ``sc``.

        Parameters
        ----------
        sc : dict
            A resolved scenario.
        """
        if self.unless is not None and _get(sc, self.unless) is not None:
            return [self.unless]
        return list(self._formula_keys)

    def formula(self, sc):
        """The formula the field is computed by in ``sc``: ``expr``, or the ``unless`` key
        when it is given.

        Parameters
        ----------
        sc : dict
            A resolved scenario.
        """
        return self.unless if self.keys(sc) == [self.unless] else self.expr

    def value(self, sc, replace=None):
        """The field's value; ``replace = (key, x)`` evaluates it with that key set to x.

        Parameters
        ----------
        sc : dict
            A resolved scenario.
        replace : tuple, optional
            ``(key, x)``: evaluate with scenario key ``key`` set to ``x``.
        """
        if self.unless is not None:
            u = _get(sc, self.unless)
            if u is not None:
                return replace[1] if replace and replace[0] == self.unless else u
        get = _get if not replace else (lambda d, k: replace[1] if k == replace[0] else _get(d, k))
        ks = self._formula_keys
        if self.fn is None:
            return get(sc, ks[0])
        return self.fn(*[get(sc, k) for k in ks])


def _get(sc, key):
    section, k = key.split(".")
    return sc[section][k]


# fmt: off
#: Every FirmwareConfig field and where it comes from.
MAP = (
    Source("isr_hz",               "run.isr_hz"),
    Source("rdc",                  "firmware.rdc"),
    Source("angle",                "firmware.angle"),
    Source("cordic_iterations",    "firmware.cordic_iterations"),
    Source("error",                "firmware.error"),
    Source("bandwidth_hz",         "firmware.bandwidth_hz"),
    Source("kp",                   "firmware.kp"),
    Source("ki",                   "firmware.ki"),
    Source("kii",                  "firmware.kii"),
    Source("kii_fraction",         "firmware.kii_fraction"),
    Source("feedforward",          "firmware.feedforward"),
    Source("kt_over_j_est",        "plant.kt_nm_per_a / (plant.inertia_kgm2 + plant.load_inertia_kgm2)", lambda kt, j, jl: kt / (j + jl), unless="firmware.kt_over_j_est"),  # noqa: E501
    Source("kt_nm_per_a",          "plant.kt_nm_per_a"),
    Source("decoupling",           "firmware.decoupling"),
    Source("decoupling_filter_hz", "firmware.decoupling_filter_hz"),
    Source("velocity_divider",     "firmware.velocity_divider"),
    Source("velocity_kvp",         "firmware.velocity_kvp"),
    Source("velocity_kvi",         "firmware.velocity_kvi"),
    Source("current_limit_a",      "firmware.current_limit_a"),
    Source("current_scale_a",      "plant.current_limit_a"),
    Source("pole_pairs",           "resolver.pole_pairs", unless="firmware.pole_pairs"),
    Source("adc_bits",             "adc.bits"),
    Source("samples_per_isr",      "adc.samples_per_isr"),
    Source("excitation_hz",        "resolver.excitation_hz"),
    Source("sample_time_us",       "adc.sample_time_us"),
    Source("carrier_phase_deg",    "firmware.carrier_phase_deg"),
    Source("amp_nominal",          "resolver.excitation_v * resolver.ratio / adc.full_scale_v", lambda a, r, fs: a * r / fs),  # noqa: E501
    Source("dc_offset_removal",    "firmware.dc_offset_removal"),
    Source("dc_shift",             "firmware.dc_shift"),
    Source("tracking_fault_deg",   "firmware.tracking_fault_deg"),
    Source("amp_low_fraction",     "firmware.amp_low_fraction"),
    Source("amp_high_fraction",    "firmware.amp_high_fraction"),
    Source("comp_offset_sin",      "firmware.comp_offset_sin"),
    Source("comp_offset_cos",      "firmware.comp_offset_cos"),
    Source("comp_gain_cos",        "firmware.comp_gain_cos"),
    Source("comp_quadrature_deg",  "firmware.comp_quadrature_deg"),
)
# fmt: on

BY_FIELD = {s.field: s for s in MAP}


def _config_values(sc):
    """Every FirmwareConfig field's value in ``sc``, in MAP order (``Source.value`` of each)."""
    return tuple(s.value(sc) for s in MAP)


def firmware_config(sc):
    """The FirmwareConfig a resolved scenario asks for.

    Parameters
    ----------
    sc : dict
        A resolved scenario.
    """
    return FirmwareConfig(**dict(zip(_FIELDS, _config_values(sc), strict=True)))


_FIELDS = tuple(s.field for s in MAP)


# Compiled firmware by config: validation (scenario.load) and simulate.build compile the
# same config, and a sweep compiles few distinct ones; a compile costs ~0.35 ms, a 0.1 s
# loop ~0.25 ms.  The Compiled records are never written after compilation (the ISR
# reads params and tables only), so sharing one is safe.
_COMPILED = {}
_COMPILED_MAX = 256


def compile_firmware(sc):
    """``compile_params(firmware_config(sc))`` (cached by config); a GainError becomes a
    ScenarioError.

    Parameters
    ----------
    sc : dict
        A resolved scenario.
    """
    key = _config_values(sc)
    hit = _COMPILED.get(key)
    if hit is not None:
        return hit
    cfg = FirmwareConfig(**dict(zip(_FIELDS, key, strict=True)))
    try:
        c = compile_params(cfg)
    except GainError as e:
        raise scenario_error(e, sc) from None
    if len(_COMPILED) >= _COMPILED_MAX:
        _COMPILED.pop(next(iter(_COMPILED)))
    _COMPILED[key] = c
    return c


def check_firmware(sc):
    """Raise ScenarioError (naming scenario keys) if the firmware cannot represent ``sc``.

    Parameters
    ----------
    sc : dict
        A scenario whose values are type- and range-checked.
    """
    compile_firmware(sc)


# --------------------------------------------------------------------------------------
# GainError -> ScenarioError
# --------------------------------------------------------------------------------------


def _rename(text):
    """The compiler's field names in ``text`` replaced by the scenario keys they are."""
    for s in MAP:
        if "_" in s.field and s.fn is None and s.unless is None:
            text = re.sub(rf"(?<![\w.]){s.field}(?!\w)", s.expr, text)
    return text


def _quantity(sources, sc, replace=None):
    q = 1.0
    for s in sources:
        q *= s.value(sc, replace)
    return q


def _domain(f):
    """The positive part of key ``f``'s declared range, as (a, b) for a log-space search."""
    a = max(f.lo if f.lo is not None else 0.0, 0.0)
    b = f.hi if f.hi is not None else 1e300
    a = a * (1 + 1e-12) if a > 0 and f.lo_open else (a if a > 0 else 1e-300)
    b = b * (1 - 1e-12) if f.hi_open else b
    return float(a), float(b)


def _key_range(q, f, lo, hi):
    """(x_lo, x_hi): the values of key ``f`` (declared range) for which ``lo <= q(x) <= hi``
    (None = that side open), ``q`` monotone; None if there are none."""

    def ok(x):
        try:
            v = q(x)
        except (ArithmeticError, ValueError):
            return False
        return math.isfinite(v) and (lo is None or v >= lo) and (hi is None or v <= hi)

    a, b = _domain(f)
    if not a < b:
        return None
    la, lb = math.log(a), math.log(b)
    grid = [math.exp(la + (lb - la) * i / 400) for i in range(401)]
    grid[0], grid[-1] = a, b
    good = [i for i, x in enumerate(grid) if ok(x)]
    if not good:
        return None

    def edge(i_bad, i_good):
        u, v = math.log(grid[i_bad]), math.log(grid[i_good])
        for _ in range(80):
            mid = 0.5 * (u + v)
            if ok(math.exp(mid)):
                v = mid
            else:
                u = mid
        return math.exp(v)

    i0, i1 = good[0], good[-1]
    x_lo = grid[0] if i0 == 0 else edge(i0 - 1, i0)
    x_hi = grid[-1] if i1 == len(grid) - 1 else edge(i1 + 1, i1)
    return x_lo, x_hi


def _changed(key, sc):
    f = field(key)
    return _get(sc, key) != f.default


def scenario_error(e, sc):
    """The ScenarioError for GainError ``e`` raised while compiling ``sc``'s firmware.

    It names the scenario key the compiler's field comes from (of several, the first one
    that differs from its default: the one the user set), its value and, when the
    compiler states the representable range of its field, the range of that key that
    works with the other keys as they are; a derived field also names the other keys,
    their values and the derived value.

    Parameters
    ----------
    e : firmware_model.gains.GainError
        The compiler's error (naming its own field).
    sc : dict
        The scenario being compiled.
    """
    sources = [BY_FIELD[name] for name in e.field.split(" * ")]
    keys = list(dict.fromkeys(k for s in sources for k in s.keys(sc)))
    key = next((k for k in keys if _changed(k, sc)), keys[0])
    f, value = field(key), _get(sc, key)
    others = ", ".join(f"{k} = {_num(_get(sc, k))}" for k in keys if k != key)
    derived = len(keys) > 1 or any(s.fn is not None and s.unless is None for s in sources)
    formula = " * ".join(
        f"({s.formula(sc)})" if len(sources) > 1 and s.fn else s.formula(sc) for s in sources
    )
    what = _rename(e.allowed)
    context = ""
    if derived:
        context = (
            f"{' with ' + others if others else ''} (the firmware's {e.field} = {formula} = "
            f"{e.value:.4g}; {what})"
        )
    numeric = f.kind in ("float", "int") and isinstance(value, int | float)
    if (e.lo is None and e.hi is None) or not numeric:
        allowed = what if not derived else f"a value the firmware can represent{context}"
        return ScenarioError(key, value, allowed)
    rng = _key_range(lambda x: _quantity(sources, sc, (key, x)), f, e.lo, e.hi)
    unit = f" [{f.unit}]" if f.unit else ""
    tail = context or f" ({what})"
    if rng is None:
        allowed = f"a value the firmware can represent, which no value of {key} is{tail}"
        return ScenarioError(key, value, allowed)
    x_lo, x_hi = rng
    if x_lo <= _domain(f)[0] and not f.lo:  # only the search's floor: no lower limit
        within = f"> 0 and <= {x_hi:.4g}{unit}"
    else:
        within = f"within {x_lo:.4g}..{x_hi:.4g}{unit}"
    return ScenarioError(key, value, f"{within} for the firmware to represent it{tail}")
