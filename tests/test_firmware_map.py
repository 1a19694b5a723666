"""rdc.scenario.firmware_map: the declared scenario -> FirmwareConfig table, compiler errors
named by scenario key (the key, its value and the range that works), and load() accepting
only what build() accepts."""

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.params import FirmwareConfig
from rdc.scenario import ScenarioError, load
from rdc.scenario import firmware_map as fm
from rdc.scenario.schema import SCHEMA, field
from rdc.sim.driver import build


def _err(*overrides):
    with pytest.raises(ScenarioError) as info:
        load(None, list(overrides))
    return info.value


def _range(err):
    """The (lo, hi) range stated in ``must be within lo..hi``."""
    text = str(err).split("must be within ")[1].split(" ")[0]
    lo, hi = text.split("..")
    return float(lo), float(hi)


def test_map_names_every_config_field_once():
    names = [f.name for f in dataclasses.fields(FirmwareConfig)]
    assert sorted(s.field for s in fm.MAP) == sorted(names)
    for s in fm.MAP:  # every source key exists in the schema
        for key in s.keys(load()) + ([s.unless] if s.unless else []):
            assert field(key)
    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(FirmwareConfig))


def test_derived_fields():
    sc = load(None, ["plant.inertia_kgm2=3e-4", "plant.load_inertia_kgm2=1e-4",
                     "plant.shaft_stiffness_nm_per_rad=100", "resolver.pole_pairs=3"])  # fmt: skip
    cfg = fm.firmware_config(sc)
    assert cfg.kt_over_j_est == 0.5 / (3e-4 + 1e-4)
    assert cfg.pole_pairs == 3
    assert cfg.amp_nominal == 7.0 * 0.5 / 5.0
    assert cfg.current_scale_a == sc["plant"]["current_limit_a"]
    sc = load(None, ["firmware.kt_over_j_est=1234", "firmware.pole_pairs=2"])
    cfg = fm.firmware_config(sc)
    assert (cfg.kt_over_j_est, cfg.pole_pairs) == (1234.0, 2)


def test_tiny_inertia_names_inertia_and_its_range():
    """Item 10: the user set plant.inertia_kgm2; the message names it (not
    firmware.kt_over_j_est), the keys it is combined with, and the range that works."""
    err = _err("plant.inertia_kgm2=1e-30")
    msg = str(err)
    assert err.key == "plant.inertia_kgm2" and msg.startswith("plant.inertia_kgm2 = 1e-30: must")
    assert "plant.kt_nm_per_a = 0.5" in msg and "plant.load_inertia_kgm2 = 0" in msg
    assert "firmware.kt_over_j_est" not in msg
    lo, hi = _range(err)
    assert hi == 10.0  # the key's own upper bound
    load(None, [f"plant.inertia_kgm2={lo * 1.001!r}"])
    assert _err(f"plant.inertia_kgm2={lo * 0.999!r}").key == "plant.inertia_kgm2"


def test_tiny_excitation_names_excitation_and_its_range():
    err = _err("resolver.excitation_v=1e-12")
    msg = str(err)
    assert err.key == "resolver.excitation_v" and "firmware.amp_nominal" not in msg
    assert "resolver.ratio = 0.5" in msg and "adc.full_scale_v = 5" in msg
    lo, hi = _range(err)
    assert lo == pytest.approx(1.0 / (math.pi * (2**31 - 1)) * 5.0 / 0.5, rel=1e-3) and hi == 50
    load(None, [f"resolver.excitation_v={lo * 1.001!r}"])
    _err(f"resolver.excitation_v={lo * 0.999!r}")


@pytest.mark.parametrize(
    "overrides,key",
    [
        (["firmware.feedforward=1e-300"], "firmware.feedforward"),
        (["plant.kt_nm_per_a=1e-30"], "plant.kt_nm_per_a"),
        (["firmware.kt_over_j_est=1e-300"], "firmware.kt_over_j_est"),
        (["firmware.velocity_kvi=1e-300"], "firmware.velocity_kvi"),
        (["firmware.kii=1e-320"], "firmware.kii"),
        (["firmware.kp=1.5e5"], "firmware.kp"),
        (["firmware.current_limit_a=30"], "firmware.current_limit_a"),
        (["firmware.decoupling=true", "firmware.kt_over_j_est=1e-300"], "firmware.kt_over_j_est"),
    ],
)
def test_compiler_errors_name_the_scenario_key(overrides, key):
    err = _err(*overrides)
    assert err.key == key, str(err)
    assert str(err).startswith(f"{key} = ") and ": must be " in str(err), str(err)


def test_compiler_field_names_become_scenario_keys():
    err = _err("firmware.kp=1.5e5")
    assert "run.isr_hz" in str(err) and "(K_P T below 2" in str(err)


# ---- property: load() accepts only what build() accepts -------------------------------


def _value(f, draw):
    """A value inside ``f``'s declared range (the edges, tiny and huge values included)."""
    if f.choices:
        return draw(st.sampled_from(f.choices))
    if f.kind == "bool":
        return draw(st.booleans())
    if f.kind == "int":
        return draw(st.integers(int(f.lo), int(min(f.hi, 2**40))))
    lo = f.lo if f.lo is not None else -1e300
    hi = f.hi if f.hi is not None else 1e300
    x = draw(
        st.floats(lo, hi, exclude_min=f.lo_open, exclude_max=f.hi_open, allow_nan=False)
        | st.sampled_from([v for v in (lo, hi, f.default or 0.0, 0.0) if f.contains(v)] or [hi])
    )
    return x


@st.composite
def scenarios(draw):
    """A few keys changed from the defaults, each value within its declared range."""
    fields = draw(st.lists(st.sampled_from(SCHEMA), min_size=1, max_size=6, unique=True))
    # (a [motion] key switches to prescribed motion, as in a file)
    out = [(f.section, f.key, _value(f, draw)) for f in fields]
    isr = next((v for s, k, v in out if (s, k) == ("run", "isr_hz")), 16000.0)
    if draw(st.booleans()):  # most random excitations are refused: often pick a valid one
        out.append(("resolver", "excitation_hz", isr / draw(st.sampled_from([1, 2]))))
    out.append(("run", "duration_s", 1e-3))  # build() does not simulate; keep it small anyway
    return out


@settings(deadline=None, max_examples=200)
@given(scenarios())
def test_load_accepts_only_what_build_accepts(overrides):
    try:
        sc = load(None, overrides)
    except ScenarioError:
        return  # refused by load() already, naming a key
    build(sc)  # must not raise


def test_schema_int_ranges_are_the_compilers():
    """For keys mapped 1:1 onto an integer setting, the schema declares exactly the range
    the compiler accepts (params.INT_LIMITS): neither is wider than the other."""
    from firmware_model.params import INT_LIMITS

    for s in fm.MAP:
        if s.field in INT_LIMITS:
            keys = [s.expr] + ([s.unless] if s.unless else [])
            for key in keys:
                f, lim = field(key), INT_LIMITS[s.field]
                got = f.choices if f.choices else (f.lo, f.hi)
                assert tuple(got) == tuple(lim), (key, got, lim)
