"""Hostile scenario input (endless or oversized files, deep nesting, huge integers, hostile
``--set`` values, duplicate keys): every case exits 2 naming the key
(or ``file``), nothing reads without bound, no traceback."""

import pytest

from rdc.cli import main
from rdc.scenario import MAX_FILE_BYTES, ScenarioError, load, loads

DEEP = 5000  # far beyond the parser's recursion limit
BIG = "1" + "0" * 5000  # more digits than Python converts (4300)


def _err(fn, *args):
    with pytest.raises(ScenarioError) as info:
        fn(*args)
    return info.value


# ---- item 4: the size of a scenario file -----------------------------------------------


def test_dev_zero_is_refused_at_once(capsys):
    """/dev/zero never ends: read at most 1 MiB + 1 byte, then refuse (exit 2)."""
    assert main(["run", "/dev/zero", "--out", "/nonexistent/never-written"]) == 2
    err = capsys.readouterr().err
    assert 'file = "/dev/zero"' in err and "1 MiB" in err


def test_file_size_limit(tmp_path):
    path = tmp_path / "big.toml"
    path.write_bytes(b"# " + b"x" * (MAX_FILE_BYTES - 3) + b"\n")  # exactly the limit
    assert load(path) == loads("")
    path.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    err = _err(load, path)
    assert err.key == "file" and "at most 1 MiB" in str(err)


# ---- item 7: deep nesting, huge integers -----------------------------------------------


def test_deeply_nested_array_in_file_names_the_key(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("[run]\nseed = " + "[" * DEEP + "]" * DEEP + "\n")
    err = _err(load, path)
    assert err.key == "run.seed" and "nested too deeply" in str(err)
    assert str(err).startswith("run.seed = ") and ": must be " in str(err)


def test_deeply_nested_inline_table_without_a_key_line_is_a_file_error(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "{a=" * DEEP + "1" + "}" * DEEP + "\n")
    err = _err(load, path)
    assert err.key in ("file", "x") and "nested too deeply" in str(err)


def test_huge_integer_in_file_names_the_key(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(f"[run]\nduration_s = 0.1\nseed = {BIG}\n")
    err = _err(load, path)
    assert err.key == "run.seed" and "5001 digits" in str(err) and "line 3" in str(err)


def test_huge_hex_integer_is_out_of_range_not_a_traceback():
    """Hex integers have no digit limit: a 6000-digit one parses, then is out of range
    (the message shows it in hex, since str() of it would raise)."""
    err = _err(loads, "[run]\nseed = 0x" + "f" * 6000)
    assert err.key == "run.seed" and "0..2^63-1" in str(err)
    err = _err(loads, "[run]\nduration_s = 0x" + "f" * 300)  # beyond the float range
    assert err.key == "run.duration_s"


@pytest.mark.parametrize(
    "value,what", [("[" * DEEP, "nested too deeply"), (BIG, "digits"), ("[" * 300 + "]" * 300, "")]
)
def test_set_with_hostile_value_names_the_key(value, what):
    err = _err(load, None, [f"run.seed={value}"])
    assert err.key == "run.seed" and what in str(err), str(err)[:300]


def test_cli_hostile_set_exits_2(capsys):
    assert main(["run", "--set", "run.seed=" + "[" * DEEP, "--out", "/nonexistent/x"]) == 2
    assert "run.seed = " in capsys.readouterr().err


# ---- item 11: duplicate keys, byte-order mark ------------------------------------------


def test_duplicate_key_names_the_key(tmp_path):
    path = tmp_path / "dup.toml"
    path.write_text("[run]\nseed = 1\nduration_s = 0.2\nseed = 2\n")
    err = _err(load, path)
    assert err.key == "run.seed" and "given twice" in str(err) and "line 4" in str(err)
    assert str(err).startswith("run.seed = 2: ")
    err = _err(loads, "[firmware]\nrdc = 'observer'\n\n[plant]\ninertia_kgm2 = 1e-4\n"
               "[firmware]\nangle = 'cordic'\n")  # fmt: skip
    assert err.key == "file" and "twice" in str(err)  # a table declared twice: tomllib says so
    err = _err(loads, "[plant]\ninertia_kgm2 = 1e-4\ninertia_kgm2 = 2e-4  # again\n")
    assert err.key == "plant.inertia_kgm2" and err.value == 2e-4


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf[run]\nseed = 3\n")
    assert load(path)["run"]["seed"] == 3
    assert loads("\ufeff[run]\nseed = 4\n")["run"]["seed"] == 4


# ---- item 12: silently ignored or unbounded settings -----------------------------------


def test_command_under_motion_is_refused_like_a_disturbance():
    err = _err(load, None, ["motion.kind=sine", "command.amplitude_rpm=100"])
    assert err.key == "command.amplitude_rpm" and "prescribed motion" in str(err)
    err = _err(load, None, ["motion.kind=sine", "command.kind=velocity_sine"])
    assert err.key == "command.kind"
    err = _err(load, None, ["motion.kind=sine", "disturbance.kind=step"])
    assert err.key == "disturbance.kind" and "load torque" in str(err)
    # The defaults (as a resolved scenario written back to TOML carries them) are fine.
    sc = load(None, ["motion.kind=sine", "command.kind=velocity_step", "disturbance.kind=none"])
    assert sc["motion"]["kind"] == "sine"


def test_disturbance_frequency_below_nyquist():
    sine = "disturbance.kind=sine"  # the frequency acts on a sine or chirp only
    err = _err(load, None, [sine, "disturbance.frequency_hz=1e9"])
    assert err.key == "disturbance.frequency_hz" and "run.isr_hz / 2 = 8000" in str(err)
    sc = load(None, [sine, "disturbance.frequency_hz=7999"])
    assert sc["disturbance"]["frequency_hz"] == 7999


@pytest.mark.parametrize(
    "key,bad,good",
    [
        ("run.decimate", 2**63, 2**31 - 1),
        ("run.decimate", 2**31, 1),
        ("run.seed", 2**63, 2**63 - 1),
    ],
)
def test_integer_bounds(key, bad, good):
    err = _err(load, None, [f"{key}={bad}"])
    assert err.key == key
    assert load(None, [f"{key}={good}"])[key.split(".")[0]][key.split(".")[1]] == good
