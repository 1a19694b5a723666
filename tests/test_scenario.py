"""Tests of rdc.scenario: schema, defaults, validation errors, overrides, generated docs."""

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rdc import scenario
from rdc.scenario import (
    DEFAULT_SCENARIO_TEXT,
    SCHEMA,
    SECTIONS,
    ScenarioError,
    isr_count,
    load,
    loads,
    parse_override,
    schema_markdown,
)

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenario.md"


def _error(text, overrides=()):
    with pytest.raises(ScenarioError) as info:
        loads(text, overrides)
    return info.value


def _assert_names(err, key, value_text, *allowed_bits):
    """The message contains the key, the value and what is allowed."""
    msg = str(err)
    assert err.key == key
    assert msg.startswith(f"{key} = {value_text}: "), msg
    assert err.allowed and err.allowed in msg, msg
    for bit in allowed_bits:
        assert bit in msg, msg


# ---- defaults ------------------------------------------------------------------------


def test_empty_file_is_the_default_scenario():
    sc = loads("")
    assert list(sc) == [s for s in SECTIONS if s != "motion"]
    assert sc["run"] == {
        "duration_s": 0.1,
        "isr_hz": 16000.0,
        "seed": 0,
        "decimate": 1,
        "record": True,
        "ranges": False,
    }
    assert sc["firmware"]["rdc"] == "observer"
    assert sc["command"]["kind"] == "velocity_step"
    assert sc["command"]["amplitude_rpm"] == 200.0
    # Optional values that other modules derive are None ...
    for section, key in [
        ("firmware", "kp"),
        ("firmware", "ki"),
        ("firmware", "kii"),
        ("firmware", "kt_over_j_est"),
        ("firmware", "pole_pairs"),
        ("plant", "latency_us"),
    ]:
        assert sc[section][key] is None
    # ... and the carrier-peak sample time is resolved: 1/(4 * 8 kHz) = 31.25 us.
    assert sc["adc"]["sample_time_us"] == 31.25
    # Every key of the schema is present, floats are floats.
    for f in SCHEMA:
        if f.section == "motion":
            continue
        value = sc[f.section][f.key]
        if f.kind == "float" and value is not None:
            assert type(value) is float, f.name
    assert load() == sc
    assert isr_count(sc) == 1600


def test_load_returns_fresh_dicts():
    a = loads("")
    a["run"]["seed"] = 99
    assert loads("")["run"]["seed"] == 0


def test_default_scenario_text_equals_empty_file():
    assert loads(DEFAULT_SCENARIO_TEXT) == loads("")
    # Every key is mentioned in it (optional keys and [motion] commented out).
    for f in SCHEMA:
        assert f"{f.key} = " in DEFAULT_SCENARIO_TEXT, f.name


def test_default_text_uncommented_examples_are_valid():
    # "# key = value" and "# [motion]" are the commented-out settings; uncomment them all.
    setting = re.compile(r"^# (\[motion\]|[a-z_]+ = .*)$")
    lines = [setting.sub(r"\1", line) for line in DEFAULT_SCENARIO_TEXT.splitlines()]
    # motion.max_speed_rpm's example has an effect only on a ramp (kind = "constant" refuses it).
    with pytest.raises(ScenarioError) as e:
        loads("\n".join(lines))
    assert e.value.key == "motion.max_speed_rpm" and 'motion.kind = "ramp"' in str(e.value)
    sc = loads("\n".join(lines), ["motion.kind=ramp"])
    assert sc["motion"] == {
        "kind": "ramp",
        "speed_rpm": 0.0,
        "amplitude_deg": 0.0,
        "frequency_hz": 0.0,
        "acceleration_rps2": 0.0,
        "max_speed_rpm": 3000.0,
        "start_s": 0.0,
    }
    assert sc["firmware"]["kp"] == 5000.0
    assert sc["plant"]["latency_us"] == 62.5


def test_sample_time_derived_from_carrier_ratio():
    # n = isr_hz / excitation_hz; carrier peak = n/4 ISR periods, modulo one period.
    for n, expected in [(1, 15.625), (2, 31.25)]:
        sc = loads(f"[resolver]\nexcitation_hz = {16000 / n!r}\n[adc]\nsamples_per_isr = 4")
        assert sc["adc"]["sample_time_us"] == expected, n
    assert loads("[adc]\nsample_time_us = 10")["adc"]["sample_time_us"] == 10.0


def test_isr_count():
    text = "[run]\nduration_s = 0.25\nisr_hz = 32000\n[resolver]\nexcitation_hz = 16000"
    assert isr_count(loads(text)) == 8000
    assert isr_count(loads("[run]\nduration_s = 1e-9")) == 1


# ---- motion presence -------------------------------------------------------------------


def test_motion_present_only_when_given():
    assert "motion" not in loads("")
    sc = loads("[motion]\n")
    assert sc["motion"]["kind"] == "constant"
    sc = loads("[motion]\nkind = 'sine'\namplitude_deg = 10\nfrequency_hz = 5")
    assert sc["motion"] == {
        "kind": "sine",
        "speed_rpm": 0.0,
        "amplitude_deg": 10.0,
        "frequency_hz": 5.0,
        "acceleration_rps2": 0.0,
        "max_speed_rpm": None,
        "start_s": 0.0,
    }
    sc = load(overrides=["motion.kind=sine"])
    assert sc["motion"]["kind"] == "sine"
    assert "motion" not in load(overrides=["command.kind=none"])


# ---- bad input: one test per kind ------------------------------------------------------


def test_unknown_section():
    err = _error("[rnu]\nseed = 1")
    _assert_names(err, "rnu", "{ seed = 1 }", "unknown section", "[run]", "[disturbance]")
    assert "did you mean [run]?" in str(err)
    err = _error("[bogus]")
    _assert_names(err, "bogus", "{}", "unknown section")


def test_key_outside_any_section():
    err = _error("duration_s = 1.0")
    _assert_names(err, "duration_s", "1.0", "run.duration_s", "[run]")


def test_section_that_is_not_a_table():
    err = _error("run = 5")
    _assert_names(err, "run", "5", "a table [run]")
    err = _error("[[run]]\nseed = 1")
    _assert_names(err, "run", "[{ seed = 1 }]", "a table [run]")


def test_unknown_key_suggests_closest():
    err = _error("[firmware]\nbandwith_hz = 600")
    _assert_names(err, "firmware.bandwith_hz", "600", "unknown key", "bandwidth_hz")
    assert "did you mean firmware.bandwidth_hz?" in str(err)
    # A key that belongs to another section is pointed there.
    err = _error("[run]\npole_pairs = 2")
    assert "did you mean resolver.pole_pairs?" in str(err)
    assert err.key == "run.pole_pairs"
    # Nothing close: no suggestion, still lists the allowed keys.
    err = _error("[adc]\nzzzzzz = 1")
    _assert_names(err, "adc.zzzzzz", "1", "bits", "sample_time_us")
    assert "did you mean" not in str(err)


def test_wrong_type():
    err = _error("[run]\nduration_s = 'long'")
    _assert_names(err, "run.duration_s", '"long"', "a number > 0 and <= 3600 [s]", "string")
    err = _error("[run]\nseed = 1.5")  # a float is not an int
    _assert_names(err, "run.seed", "1.5", "an integer in 0..2^63-1", "float")
    err = _error("[firmware]\ndecoupling = 1")
    _assert_names(err, "firmware.decoupling", "1", "true or false")
    err = _error("[firmware]\nrdc = 1")
    _assert_names(err, "firmware.rdc", "1", '"traditional", "observer"')
    err = _error("[plant]\ninertia_kgm2 = [1, 2]")
    _assert_names(err, "plant.inertia_kgm2", "[1, 2]", "a number", "array")


def test_bool_is_not_a_number():
    err = _error("[firmware]\nbandwidth_hz = true")
    _assert_names(err, "firmware.bandwidth_hz", "true", "a number in 10..4000 [Hz]", "bool")
    err = _error("[adc]\nbits = false")
    _assert_names(err, "adc.bits", "false", "an integer in 8..16 [bit]", "bool")


def test_int_accepted_for_float():
    sc = loads("[firmware]\nbandwidth_hz = 800\n[plant]\ncoulomb_nm = 0")
    assert sc["firmware"]["bandwidth_hz"] == 800.0
    assert type(sc["firmware"]["bandwidth_hz"]) is float
    assert type(sc["plant"]["coulomb_nm"]) is float


def test_out_of_range_low_and_high():
    err = _error("[firmware]\nbandwidth_hz = -5")
    assert str(err) == "firmware.bandwidth_hz = -5: must be a number in 10..4000 [Hz]"
    assert err.value == -5
    assert err.allowed == "a number in 10..4000 [Hz]"
    err = _error("[firmware]\nbandwidth_hz = 4000.5")
    _assert_names(err, "firmware.bandwidth_hz", "4000.5", "10..4000")
    err = _error("[run]\nduration_s = 0")  # open bound
    _assert_names(err, "run.duration_s", "0", "> 0 and <= 3600 [s]")
    err = _error("[adc]\nsamples_per_isr = 3")
    _assert_names(err, "adc.samples_per_isr", "3", "one of 1, 2, 4, 8, 16")
    err = _error("[run]\nduration_s = nan")
    _assert_names(err, "run.duration_s", "nan", "non-finite")
    err = _error("[plant]\ncurrent_limit_a = inf")
    _assert_names(err, "plant.current_limit_a", "inf", "> 0")


@pytest.mark.parametrize(
    "field", [f for f in SCHEMA if f.kind in ("float", "int")], ids=lambda f: f.name
)
def test_every_numeric_bound_is_enforced(field):
    """Just outside each static bound fails, the bound itself (if closed) passes."""
    cases = []
    step = 1 if field.kind == "int" else 1e-6 * max(1.0, abs(field.lo or 0), abs(field.hi or 0))
    if field.lo is not None:
        cases.append((field.lo - step, False))
        cases.append((field.lo, not field.lo_open))
    if field.hi is not None:
        cases.append((field.hi + step, False))
        cases.append((field.hi, not field.hi_open))
    for value, ok in cases:
        value = int(value) if field.kind == "int" else float(value)
        text = f"[{field.section}]\n{field.key} = {value!r}"
        if ok:
            try:
                loads(text)
            except ScenarioError as e:
                # A closed bound may still fail a cross-check (e.g. bandwidth 4000 >= isr/4).
                # Or the firmware cannot use it with the other defaults (the loop gains'
                # declared bounds are only necessary for stability at the fastest ISR).
                compiler = "stable" in str(e) or "K_P T" in str(e)
                assert e.key != field.name or scenario.rules_for(field.name) or compiler, str(e)
        else:
            err = _error(text)
            assert err.key == field.name
            assert field.allowed() in str(err)
            bool_err = _error(f"[{field.section}]\n{field.key} = true")
            assert bool_err.key == field.name and "bool" in str(bool_err)


def test_bad_enum():
    err = _error("[firmware]\nrdc = 'observr'")
    _assert_names(err, "firmware.rdc", '"observr"', '"traditional", "observer"')
    assert 'did you mean "observer"?' in str(err)
    err = _error("[command]\nkind = 'Velocity_Step'")  # case matters
    _assert_names(err, "command.kind", '"Velocity_Step"', '"velocity_step"')


def test_cross_field_excitation_ratio():
    err = _error("[resolver]\nexcitation_hz = 7000")
    _assert_names(err, "resolver.excitation_hz", "7000.0", "run.isr_hz", "N = 1 or 2", "16000")
    err = _error("[resolver]\nexcitation_hz = 20000")  # above isr_hz: ratio < 1
    _assert_names(err, "resolver.excitation_hz", "20000.0", "run.isr_hz")
    err = _error("[resolver]\nexcitation_hz = 200")  # below isr_hz / 2 for any isr_hz
    _assert_names(err, "resolver.excitation_hz", "200", "500..100000")
    # Integer ratios the compiler cannot demodulate (4, 64) are refused by load() already
    # (the old rule "an integer in 1..64" accepted them and build() failed).
    err = _error("[resolver]\nexcitation_hz = 4000")
    _assert_names(err, "resolver.excitation_hz", "4000.0", "N = 1 or 2")
    err = _error("[resolver]\nexcitation_hz = 250")
    _assert_names(err, "resolver.excitation_hz", "250", "500..100000")
    assert loads("[resolver]\nexcitation_hz = 16000")["resolver"]["excitation_hz"] == 16000.0
    sc = loads("[run]\nisr_hz = 20000\n[resolver]\nexcitation_hz = 10000")
    assert sc["adc"]["sample_time_us"] == 25.0


def test_cross_field_others():
    text = (
        "[run]\nisr_hz = 10000\n[resolver]\nexcitation_hz = 5000\n[firmware]\nbandwidth_hz = 3000"
    )
    err = _error(text)
    _assert_names(err, "firmware.bandwidth_hz", "3000.0", "run.isr_hz / 4 = 2500", "10000")
    err = _error("[adc]\nsample_time_us = 62.5")
    _assert_names(err, "adc.sample_time_us", "62.5", "run.isr_hz", "62.5 [us]")
    err = _error("[firmware]\namp_low_fraction = 0.5\namp_high_fraction = 0.5")
    _assert_names(err, "firmware.amp_high_fraction", "0.5", "firmware.amp_low_fraction = 0.5")
    err = _error("[plant]\nload_inertia_kgm2 = 1e-3")
    _assert_names(
        err, "plant.shaft_stiffness_nm_per_rad", "0.0", "> 0", "plant.load_inertia_kgm2 = 0.001"
    )
    assert loads("[plant]\nload_inertia_kgm2 = 1e-3\nshaft_stiffness_nm_per_rad = 500")
    err = _error("[plant]\nlatency_us = 126")
    _assert_names(err, "plant.latency_us", "126.0", "125 [us]", "run.isr_hz")
    assert loads("[plant]\nlatency_us = 125")["plant"]["latency_us"] == 125.0
    err = _error("[command]\nfrequency_hz = 8000")
    _assert_names(err, "command.frequency_hz", "8000.0", "run.isr_hz / 2 = 8000")
    err = _error("[motion]\nfrequency_hz = 9000")
    _assert_names(err, "motion.frequency_hz", "9000.0", "run.isr_hz / 2 = 8000")
    # A pole-pair mismatch is allowed: it is a fault users study.
    sc = loads("[resolver]\npole_pairs = 3\n[firmware]\npole_pairs = 2")
    assert (sc["resolver"]["pole_pairs"], sc["firmware"]["pole_pairs"]) == (3, 2)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError) as info:
        load(path)
    _assert_names(info.value, "file", f'"{path}"', "existing, readable TOML file")
    with pytest.raises(ScenarioError) as info:
        load(tmp_path)  # a directory
    assert info.value.key == "file"


def test_toml_syntax_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[run]\nduration_s = = 1\n")
    with pytest.raises(ScenarioError) as info:
        load(path)
    _assert_names(info.value, "file", f'"{path}"', "valid TOML", "line 2")
    path.write_bytes(b"[run]\nx = '\xff'\n")  # not UTF-8
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert info.value.key == "file"
    err = _error("[run\n")
    _assert_names(err, "file", '"<string>"', "valid TOML")


def test_load_from_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[firmware]\nrdc = 'traditional'\n")
    assert load(path)["firmware"]["rdc"] == "traditional"
    assert load(str(path))["firmware"]["rdc"] == "traditional"


def test_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)
    with pytest.raises(ValueError):
        loads("[run]\nseed = -1")


# ---- overrides -------------------------------------------------------------------------


def test_parse_override_values_are_toml():
    assert parse_override("firmware.rdc=traditional") == ("firmware", "rdc", "traditional")
    assert parse_override('firmware.rdc="observer"') == ("firmware", "rdc", "observer")
    assert parse_override("plant.inertia_kgm2=2e-4") == ("plant", "inertia_kgm2", 2e-4)
    assert parse_override("firmware.decoupling=true") == ("firmware", "decoupling", True)
    assert parse_override("run.seed=0x10") == ("run", "seed", 16)
    assert parse_override("run.seed = 7") == ("run", "seed", 7)
    assert parse_override("a.b= two words ") == ("a", "b", "two words")
    section, key, value = parse_override("run.duration_s=inf")
    assert math.isinf(value)
    # Types survive: 800 is an int, 800.0 a float; "true" in quotes is a string.
    assert type(parse_override("firmware.bandwidth_hz=800")[2]) is int
    assert parse_override('firmware.rdc="true"')[2] == "true"


@pytest.mark.parametrize(
    "text",
    ["nodot=1", "firmware.bandwidth_hz", "run.seed=", "run.seed=  ", ".b=1", "a.b.c=1", "=1"],
)
def test_malformed_override(text):
    with pytest.raises(ScenarioError) as info:
        parse_override(text)
    err = info.value
    _assert_names(err, "override", f'"{text}"', "section.key=value")
    with pytest.raises(ScenarioError):
        load(overrides=[text])


def test_overrides_take_precedence_over_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[firmware]\nbandwidth_hz = 400\nrdc = 'traditional'\n")
    sc = load(path, ["firmware.bandwidth_hz=800", "firmware.bandwidth_hz=900"])
    assert sc["firmware"]["bandwidth_hz"] == 900.0  # later wins
    assert sc["firmware"]["rdc"] == "traditional"  # untouched keys stay
    sc = load(path, [("firmware", "rdc", "observer")])  # tuples work too
    assert sc["firmware"]["rdc"] == "observer"


def test_overrides_are_validated_like_the_file():
    err = _error("", ["firmware.bandwith_hz=800"])
    assert err.key == "firmware.bandwith_hz" and "bandwidth_hz" in str(err)
    err = _error("", ["firmware.bandwidth_hz=true"])
    assert err.key == "firmware.bandwidth_hz" and "bool" in str(err)
    err = _error("", ["firmware.rdc=observr"])
    _assert_names(err, "firmware.rdc", '"observr"', '"observer"')
    err = _error("", ["nosuch.key=1"])
    assert err.key == "nosuch"
    err = _error("run = 5", ["run.seed=1"])
    assert err.key == "run"
    # Override fixes a file value that alone would fail a cross-check.
    sc = loads("[run]\nisr_hz = 20000", ["resolver.excitation_hz=10000"])
    assert sc["resolver"]["excitation_hz"] == 10000.0


# ---- generated documentation -----------------------------------------------------------


def test_docs_scenario_md_is_up_to_date():
    expected = schema_markdown()
    actual = DOCS.read_text(encoding="utf-8") if DOCS.exists() else ""
    assert actual == expected, (
        "docs/scenario.md is stale: regenerate with "
        "`.venv/bin/python -m rdc.scenario > docs/scenario.md`"
    )


def test_python_m_rdc_scenario_writes_the_page_and_the_defaults():
    env = {**os.environ, "PYTHONPATH": str(DOCS.parents[1])}
    run = [sys.executable, "-m", "rdc.scenario"]
    page = subprocess.run(run, capture_output=True, text=True, env=env, check=True).stdout
    assert page == schema_markdown()
    defaults = subprocess.run(
        [*run, "--defaults"], capture_output=True, text=True, env=env, check=True
    ).stdout
    assert defaults == DEFAULT_SCENARIO_TEXT


def test_the_package_face_is_its_modules_names():
    from rdc.scenario import overrides, reader, resolve, rules

    assert scenario.load is resolve.load and scenario.derive is resolve.derive
    assert scenario.RULES is rules.RULES and scenario.parse_override is overrides.parse_override
    assert scenario.MAX_FILE_BYTES == reader.MAX_FILE_BYTES == 2**20
    assert not hasattr(scenario, "__getattr__")


def test_latency_rule_uses_the_firmware_sample_instants():
    from firmware_model.sampling import sample_offsets

    # 4 samples from 40 us in a 62.5 us period: 40, 55.625, then 8.75 and 24.375 (wrapped
    # into the same period), so the last instant is the second sample's.
    offs = sample_offsets(16000.0, 4, 40.0)
    assert [round(t * 1e6, 9) for t in offs] == [40.0, 55.625, 8.75, 24.375]
    last = max(offs) * 1e6
    base = "[run]\nisr_hz = 16000\n[adc]\nsamples_per_isr = 4\nsample_time_us = 40.0\n"
    loads(base + f"[plant]\nlatency_us = {last + 1e-3}\n")
    err = _error(base + f"[plant]\nlatency_us = {last - 1e-3}\n")
    assert err.key == "plant.latency_us"
    assert f"{last:.4g} [us]" in str(err)


def test_schema_markdown_lists_every_key():
    md = schema_markdown()
    rows = [line for line in md.splitlines() if line.startswith("| ") and "`" in line]
    assert len(rows) == len(SCHEMA)
    for f, row in zip(SCHEMA, rows, strict=True):
        cells = [c.strip() for c in row.strip("|").split(" | ")]
        assert cells[0] == f.section and cells[1] == f"`{f.key}`", row
        assert len(cells) == 7, row


def test_schema_is_consistent():
    names = [f.name for f in SCHEMA]
    assert len(names) == len(set(names))
    assert SECTIONS == (
        "run",
        "resolver",
        "adc",
        "firmware",
        "plant",
        "command",
        "motion",
        "disturbance",
    )
    for f in SCHEMA:
        if f.optional:
            assert f.absent and f.example is not None, f.name
            # motion.max_speed_rpm acts on a ramp only (rdc.scenario.rules.EFFECTS)
            acting = ["motion.kind=ramp"] if f.name == "motion.max_speed_rpm" else []
            sc = loads("", [*acting, (f.section, f.key, f.example)])
            assert sc[f.section][f.key] == f.example
        assert f.meaning.endswith("."), f.name
    assert scenario.Field is type(SCHEMA[0])


def test_dumps_round_trips_every_key_and_numpy_scalars():
    import numpy as np

    from rdc.scenario import dumps, loads

    sc = loads('[motion]\nkind = "sine"\nfrequency_hz = 5.0\n[firmware]\nkp = 3000.0\n')
    assert loads(dumps(sc)) == sc
    sc["resolver"]["ratio"] = np.float64(0.1263309363339438)
    sc["adc"]["bits"] = np.int64(14)
    back = loads(dumps(sc, header="x"))
    assert back["resolver"]["ratio"] == 0.1263309363339438 and back["adc"]["bits"] == 14
