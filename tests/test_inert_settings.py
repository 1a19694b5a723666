"""Settings that do nothing are refused: a key set (to other than its default) where the
rest of the scenario makes it inert exits 2 naming the key and the setting that makes it
inert, for every command, the Python API and sweeps; a sweep axis over such a key is an
error even when it includes the default (its rows would be identical)."""

from __future__ import annotations

import pytest

from rdc import api
from rdc import scenario as scn
from rdc.cli import main
from rdc.errors import ScenarioError, SweepError
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_spec import validate_all
from rdc.scenario.rules import EFFECTS, EFFECTS_BY_KEY, inert_because

# key: (value, overrides that make it inert, overrides under which it acts)
CASES = {
    "motion.amplitude_deg": (5.0, ["motion.kind=constant"], ["motion.kind=sine"]),
    "motion.frequency_hz": (5.0, ["motion.kind=step"], ["motion.kind=chirp"]),
    "motion.acceleration_rps2": (5.0, ["motion.kind=sine"], ["motion.kind=ramp"]),
    "motion.max_speed_rpm": (
        100.0,
        ["motion.kind=constant"],
        ["motion.kind=ramp", "motion.acceleration_rps2=5"],
    ),
    "motion.start_s": (0.01, ["motion.kind=chirp"], ["motion.kind=step"]),
    "command.amplitude_rpm": (100.0, ["command.kind=none"], ["command.kind=velocity_step"]),
    "command.frequency_hz": (5.0, ["command.kind=velocity_step"], ["command.kind=velocity_sine"]),
    "command.start_s": (0.02, ["command.kind=none"], ["command.kind=velocity_ramp"]),
    "command.ramp_rpm_per_s": (
        5000.0,
        ["command.kind=velocity_chirp"],
        ["command.kind=velocity_ramp"],
    ),
    "disturbance.amplitude_nm": (0.1, ["disturbance.kind=none"], ["disturbance.kind=step"]),
    "disturbance.frequency_hz": (5.0, ["disturbance.kind=step"], ["disturbance.kind=sine"]),
    "disturbance.start_s": (0.02, ["disturbance.kind=none"], ["disturbance.kind=chirp"]),
    "resolver.fault_start_s": (0.05, ["resolver.fault=none"], ["resolver.fault=cos_open"]),
    "firmware.kii": (1e9, ["firmware.rdc=traditional"], ["firmware.rdc=observer"]),
    "firmware.kii_fraction": (0.2, ["firmware.kii=1e9"], ["firmware.rdc=observer"]),
    "firmware.feedforward": (0.5, ["firmware.rdc=traditional"], ["firmware.rdc=observer"]),
    "firmware.cordic_iterations": (16, ["firmware.angle=cmsis_q31"], ["firmware.angle=cordic"]),
    "firmware.dc_shift": (
        8,
        ["firmware.dc_offset_removal=false"],
        ["firmware.dc_offset_removal=true"],
    ),
    "firmware.decoupling_filter_hz": (
        300.0,
        ["firmware.decoupling=false"],
        ["firmware.decoupling=true"],
    ),
}


def _set(key, value):
    return f"{key}={value}"


def test_every_effect_has_a_case():
    assert set(CASES) == {e.key for e in EFFECTS}


@pytest.mark.parametrize("key", sorted(CASES))
def test_inert_key_is_refused_naming_key_and_setting(key):
    value, inert, acting = CASES[key]
    with pytest.raises(ScenarioError) as e:
        scn.load(None, [*inert, _set(key, value)])
    err = e.value
    assert err.key == key
    msg = str(err)
    assert msg.startswith(f"{key} = ")
    assert EFFECTS_BY_KEY[key].when in msg  # what would make it act
    for k in EFFECTS_BY_KEY[key].by:
        assert f"{k} = " in msg.split("with ", 1)[1]  # the setting that makes it inert
    assert "no effect" in msg


@pytest.mark.parametrize("key", sorted(CASES))
def test_key_is_accepted_where_it_acts_and_at_its_default(key):
    value, inert, acting = CASES[key]
    sc = scn.load(None, [*acting, _set(key, value)])
    assert inert_because(sc, key) is None
    section, k = key.split(".")
    assert sc[section][k] == pytest.approx(value)
    # At its default the key is accepted under the inert setting too (nothing is set).
    sc = scn.load(None, inert)
    assert inert_because(sc, key) is not None


@pytest.mark.parametrize("key", sorted(CASES))
def test_reference_page_states_the_condition(key):
    assert EFFECTS_BY_KEY[key].when in scn.rules_for(key)


def test_the_python_api_refuses_too():
    with pytest.raises(ScenarioError) as e:
        api.load({"firmware": {"angle": "cmsis_q15", "cordic_iterations": 24}})
    assert e.value.key == "firmware.cordic_iterations"
    assert 'firmware.angle = "cmsis_q15"' in str(e.value)


def test_derive_refuses_too():
    sc = scn.load(None, ["firmware.rdc=traditional"])
    with pytest.raises(ScenarioError) as e:
        scn.derive(sc, {"firmware": {"feedforward": 0.5}})
    assert e.value.key == "firmware.feedforward"


# Every command that reads a scenario: exit 2 before anything is written.
COMMANDS = [
    ["run"],
    ["vectors"],
    ["bode", "--response", "sensor-position"],
    ["tune", "--phase-margin", "45"],
    ["calibrate"],
    ["datasheet"],
    ["ranges"],
    ["sil-header"],
]


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda a: a[0])
def test_every_command_exits_2_and_writes_nothing(argv, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main([*argv, "--set", "firmware.dc_shift=3", "--out", str(out)])
    assert rc == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "firmware.dc_shift = 3" in err and "firmware.dc_offset_removal = false" in err


SWEEP = """
[set]
"run.duration_s" = 0.01
"firmware.angle" = "{angle}"
[axes]
"firmware.cordic_iterations" = [20, 24]
"""


def test_sweep_axis_over_an_inert_key_is_an_error():
    # 20 is the default: the per-scenario check alone would pass scenario 0.
    sw = loads_sweep(SWEEP.format(angle="cmsis_q31"))
    with pytest.raises(SweepError) as e:
        validate_all(sw)
    err = e.value
    assert err.key == "axes.firmware.cordic_iterations"
    assert 'firmware.angle = "cmsis_q31"' in str(err) and "identical" in str(err)


def test_sweep_axis_inert_in_some_scenarios_is_an_error():
    text = """
[set]
"run.duration_s" = 0.01
[axes]
"firmware.angle" = ["cordic", "cmsis_q15"]
"firmware.cordic_iterations" = [20]
"""
    with pytest.raises(SweepError) as e:
        validate_all(loads_sweep(text))
    assert e.value.key == "axes.firmware.cordic_iterations"
    assert "scenario 1 " in str(e.value)


def test_sweep_axis_over_an_acting_key_is_accepted():
    validate_all(loads_sweep(SWEEP.format(angle="cordic")))


def test_cli_sweep_exits_2_and_writes_nothing(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP.format(angle="cmsis_q31"))
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out)]) == 2
    assert not out.exists()
    assert "axes.firmware.cordic_iterations" in capsys.readouterr().err


def test_sweep_set_of_an_inert_key_is_refused():
    text = """
[set]
"run.duration_s" = 0.01
"firmware.rdc" = "traditional"
"firmware.kii" = 1e9
"""
    with pytest.raises(SweepError) as e:
        validate_all(loads_sweep(text))
    assert e.value.key == "firmware.kii"


# ---- scenarios the commands derive set nothing inert --------------------------------


def _inert_keys_at_defaults(sc):
    """Every key the rest of ``sc`` makes inert holds its default."""
    from rdc.scenario.schema import FIELDS

    for e in EFFECTS:
        section, key = e.key.split(".")
        if inert_because(sc, e.key) is not None:
            assert sc[section][key] == FIELDS[section][key].default, e.key
    return True


@pytest.mark.parametrize(
    "overrides",
    [
        ["firmware.feedforward=0.5"],
        ["firmware.kii_fraction=0.2"],
        ["firmware.kii=1e9", "firmware.feedforward=2"],
        ["firmware.rdc=traditional"],
    ],
)
def test_datasheet_match_resets_what_the_traditional_loop_does_not_read(overrides):
    from rdc.analysis.datasheet import matched_scenario

    base = scn.load(None, overrides)
    sc = matched_scenario(base, 12)
    assert sc["firmware"]["rdc"] == "traditional"
    assert _inert_keys_at_defaults(sc)


@pytest.mark.parametrize(
    "overrides",
    [
        ["motion.kind=ramp", "motion.acceleration_rps2=5", "motion.max_speed_rpm=100"],
        ["motion.kind=step", "motion.start_s=0.01", "motion.amplitude_deg=5"],
        ["motion.kind=chirp", "motion.amplitude_deg=5", "motion.frequency_hz=30"],
        [],
    ],
)
def test_calibrate_motion_leaves_no_motion_key_unused(overrides):
    from rdc.analysis import calibrate as cal

    sc = scn.load(None, overrides)
    cal_sc = scn.load(None, [*overrides, *cal.motion_overrides(sc), *cal.neutral_overrides()])
    assert cal_sc["motion"]["kind"] == "constant" and cal_sc["motion"]["speed_rpm"] > 0
    assert _inert_keys_at_defaults(cal_sc)
