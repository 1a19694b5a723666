"""rdc.io.vectors and build/replay: golden vectors written from the numba model replay bit for bit
through the C ISR; a changed register makes replay fail at exactly that ISR and name it; the
sanitizer build (-fsanitize=undefined,address) replays vector sets of every mode with no
report; the set is written atomically and reads back unchanged."""

import csv
import os
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_ctwin import SEGMENT_KINDS, assert_traces_equal, make_config, synth_inputs

from firmware_model import ctwin
from firmware_model import params as P
from firmware_model.registers import STATE_DTYPE, new_state
from firmware_model.runner import run_firmware
from rdc.errors import ScenarioError
from rdc.io.vectors import read_vectors, write_vectors

# One configuration per mode combination that matters to the C code paths.
VECTOR_CONFIGS = [
    {"rdc": "observer", "angle": "cordic", "cordic_iterations": 20, "error": "atan2"},
    {"rdc": "traditional", "angle": "cordic", "cordic_iterations": 3, "error": "cross"},
    {"rdc": "observer", "angle": "cmsis_q31", "error": "cross", "samples_per_isr": 4},
    {"rdc": "traditional", "angle": "cmsis_q15", "error": "atan2", "samples_per_isr": 8},
    {
        "rdc": "observer",
        "angle": "cmsis_q15",
        "error": "cross",
        "samples_per_isr": 4,
        "excitation_hz": 16000.0,
        "dc_offset_removal": True,
        "decoupling": True,
        "pole_pairs": 5,
    },
    {
        "rdc": "observer",
        "angle": "cordic",
        "cordic_iterations": 30,
        "error": "atan2",
        "dc_offset_removal": True,
        "decoupling": True,
        "pole_pairs": 8,
        "adc_bits": 16,
    },
    {
        "rdc": "traditional",
        "angle": "cmsis_q31",
        "error": "atan2",
        "adc_bits": 8,
        "excitation_hz": 16000.0,
        "decoupling": True,
        "pole_pairs": 3,
    },
    {  # the resolver compensation on (its registers in the set, its C path replayed)
        "rdc": "observer",
        "error": "cross",
        "samples_per_isr": 4,
        "comp_offset_sin": 0.0123,
        "comp_offset_cos": -0.2,
        "comp_gain_cos": 1.9,
        "comp_quadrature_deg": -8.5,
    },
]


def _make_set(tmp_path, i, n=3000, name=None):
    cfg = make_config(**VECTOR_CONFIGS[i])
    compiled = P.compile_params(cfg)
    inputs = synth_inputs(cfg, n, np.random.default_rng(100 + i), SEGMENT_KINDS)
    trace, _ = run_firmware(compiled, *inputs)
    out = write_vectors(tmp_path / (name or f"set{i}"), compiled, *inputs, trace)
    return out, compiled, inputs, trace


@pytest.fixture(scope="module")
def replay_exe():
    return str(ctwin.build_replay())


def _replay(exe, d, env=None):
    return subprocess.run([exe, str(d)], capture_output=True, text=True, env=env, check=False)


@pytest.mark.parametrize("i", range(len(VECTOR_CONFIGS)))
def test_replay_passes(tmp_path, replay_exe, i):
    d, _, _, trace = _make_set(tmp_path, i)
    res = _replay(replay_exe, d)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 1
    assert f"{len(trace)} ISRs x {len(STATE_DTYPE.names)} registers match" in lines[0]
    assert res.stderr == ""


def _edit_trace(d, k, name, delta=1):
    """Change register ``name`` of ISR ``k`` in trace.csv; return (old, new) values."""
    path = os.path.join(d, "trace.csv")
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    col = rows[0].index(name)
    old = int(rows[k + 1][col])
    new = old + delta if old < 2**31 - 1 else old - delta
    rows[k + 1][col] = str(new)
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)
    return old, new


@pytest.fixture(scope="module")
def base_set(tmp_path_factory):
    d, *_ = _make_set(tmp_path_factory.mktemp("vec"), 4, n=2000, name="base")
    return d


@settings(deadline=None, max_examples=25)
@given(k=st.integers(0, 1999), name=st.sampled_from(STATE_DTYPE.names))
def test_changed_register_fails_at_that_isr(base_set, replay_exe, tmp_path_factory, k, name):
    d = tmp_path_factory.mktemp("edit") / "v"
    shutil.copytree(base_set, d)
    old, new = _edit_trace(d, k, name)
    res = _replay(replay_exe, d)
    assert res.returncode == 1
    assert f"mismatch at ISR {k}, register {name}: expected {new}, actual {old}" in res.stderr


@pytest.mark.parametrize("name", ["prd", "v_o", "cordic_mag", "faults", "isr_count", "sat_cur"])
def test_changed_register_named(base_set, replay_exe, tmp_path, name):
    d = tmp_path / "v"
    shutil.copytree(base_set, d)
    old, new = _edit_trace(d, 1234, name, delta=-7)
    res = _replay(replay_exe, d)
    assert res.returncode == 1
    assert res.stderr.strip().endswith(
        f"mismatch at ISR 1234, register {name}: expected {new}, actual {old}"
    )


def test_sanitizer_build_replays_every_mode_clean(tmp_path):
    ok, reason = ctwin.sanitizer_supported()
    if not ok:
        pytest.skip(f"compiler lacks -fsanitize=undefined,address: {reason}")
    exe = str(ctwin.build_replay(sanitize=True))
    env = dict(os.environ)
    env["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1"
    env["ASAN_OPTIONS"] = "detect_leaks=1:halt_on_error=1"
    total = 0
    for i in range(len(VECTOR_CONFIGS)):
        d, _, _, trace = _make_set(tmp_path, i, n=4000)
        res = _replay(exe, d, env=env)
        assert res.returncode == 0 and res.stderr == "", res.stderr
        total += len(trace)
    # The mismatch path (which frees and returns early) is clean too.
    _edit_trace(d, 10, "i_cmd")
    res = _replay(exe, d, env=env)
    assert res.returncode == 1
    assert "runtime error" not in res.stderr and "Sanitizer" not in res.stderr
    assert total == 4000 * len(VECTOR_CONFIGS)


def test_read_vectors_roundtrip(tmp_path):
    d, compiled, inputs, trace = _make_set(tmp_path, 2, n=500)
    v = read_vectors(d)
    assert_traces_equal(v["trace"], trace, "read back")
    for name in compiled.params.dtype.names:
        assert v["params"][name] == compiled.params[name]
    for a, b in zip(v["tables"], compiled.tables, strict=True):
        assert np.array_equal(a, b)
    n_s = int(compiled.params["n_samples"])
    assert np.array_equal(v["adc_sin"], np.asarray(inputs[0]).reshape(-1, n_s))
    assert np.array_equal(v["v_cmd"], inputs[3])
    assert v["meta"]["n_isr"] == 500
    # The stored inputs reproduce the stored trace.
    tr, _ = run_firmware(compiled, v["adc_sin"], v["adc_cos"], v["i_fb"], v["v_cmd"])
    assert_traces_equal(tr, trace, "re-run")
    # The CSV trace has the same values as the NPZ one.
    with open(os.path.join(d, "trace.csv"), newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["isr", *STATE_DTYPE.names]
    assert [int(x) for x in rows[-1][1:]] == [int(trace[-1][n]) for n in STATE_DTYPE.names]


def test_initial_state_is_written(tmp_path, replay_exe):
    cfg = make_config(rdc="observer")
    compiled = P.compile_params(cfg)
    inputs = synth_inputs(cfg, 1500, np.random.default_rng(1), ["normal", "fast_fwd"])
    _, s0 = run_firmware(compiled, *[x[:700] for x in inputs])
    start = s0.copy()
    trace, _ = run_firmware(compiled, *[x[700:] for x in inputs], state=s0)
    d = write_vectors(tmp_path / "v", compiled, *[x[700:] for x in inputs], trace, start)
    assert _replay(replay_exe, d).returncode == 0
    # Without the initial state the replay (from reset) cannot match.
    d2 = write_vectors(tmp_path / "v2", compiled, *[x[700:] for x in inputs], trace)
    res = _replay(replay_exe, d2)
    assert res.returncode == 1 and "mismatch at ISR 0" in res.stderr


def test_atomic_write_and_replace(tmp_path):
    d, compiled, inputs, trace = _make_set(tmp_path, 0, n=300, name="v")
    first = read_vectors(d)["meta"]["sha256"]
    # Replacing an existing set with a different one.
    write_vectors(d, compiled, *[x[:100] for x in inputs], trace[:100])
    assert read_vectors(d)["meta"]["n_isr"] == 100
    assert read_vectors(d)["meta"]["sha256"] != first
    assert sorted(os.listdir(tmp_path)) == ["v"]  # no temporary directories left behind
    # A failing write (bad trace) leaves the old set untouched and no temporaries.
    with pytest.raises(ValueError, match="trace must be a STATE_DTYPE array"):
        write_vectors(d, compiled, *inputs, trace[:10])
    assert read_vectors(d)["meta"]["n_isr"] == 100
    assert sorted(os.listdir(tmp_path)) == ["v"]
    # A directory that is not a vector set, or a file, is never replaced.
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(ScenarioError, match="--out"):
        write_vectors(foreign, compiled, *inputs, trace)
    assert (foreign / "notes.txt").read_text() == "keep me"
    (tmp_path / "file").write_text("x")
    with pytest.raises(ScenarioError, match="--out"):
        write_vectors(tmp_path / "file", compiled, *inputs, trace)
    # An empty directory is fine.
    (tmp_path / "empty").mkdir()
    write_vectors(tmp_path / "empty", compiled, *inputs, trace)
    assert read_vectors(tmp_path / "empty")["meta"]["n_isr"] == 300


def test_write_vectors_input_validation(tmp_path):
    cfg = make_config()
    compiled = P.compile_params(cfg)
    a, b, c, v = synth_inputs(cfg, 50, np.random.default_rng(0), ["normal"])
    trace, _ = run_firmware(compiled, a, b, c, v)
    with pytest.raises(ValueError, match="i_fb has 49 ISRs, adc_sin has 50"):
        write_vectors(tmp_path / "x", compiled, a, b, c[:-1], v, trace)
    with pytest.raises(ValueError, match="initial_state must be a STATE_DTYPE record"):
        write_vectors(tmp_path / "x", compiled, a, b, c, v, trace, initial_state=5)
    assert not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match="not a vector set"):
        read_vectors(tmp_path)


def test_replay_reports_bad_sets(tmp_path, replay_exe):
    res = _replay(replay_exe, tmp_path / "missing")
    assert res.returncode == 2 and "cannot open" in res.stderr
    res = subprocess.run([replay_exe], capture_output=True, text=True, check=False)
    assert res.returncode == 2 and "usage" in res.stderr
    d, *_ = _make_set(tmp_path, 1, n=200, name="v")
    # Truncated trace: a length mismatch is a failure (exit 1), not a pass.
    path = os.path.join(d, "trace.csv")
    with open(path) as f:
        lines = f.readlines()
    with open(path, "w") as f:
        f.writelines(lines[:-5])
    res = _replay(replay_exe, d)
    assert res.returncode == 1 and "differ in length" in res.stderr
    # A parameter outside its range is named.
    d, *_ = _make_set(tmp_path, 1, n=50, name="w")
    path = os.path.join(d, "params.csv")
    with open(path) as f:
        text = f.read()
    with open(path, "w") as f:
        f.write(text.replace("\npole_pairs,1\n", "\npole_pairs,0\n"))
    res = _replay(replay_exe, d)
    assert res.returncode == 2 and "pole_pairs = 0" in res.stderr
    # A non-integer value is a format error naming the file and line.
    d, *_ = _make_set(tmp_path, 1, n=50, name="u")
    path = os.path.join(d, "inputs.csv")
    with open(path) as f:
        lines = f.readlines()
    lines[3] = lines[3].replace(",", ",x", 1)
    with open(path, "w") as f:
        f.writelines(lines)
    res = _replay(replay_exe, d)
    assert res.returncode == 2 and "inputs.csv:4: not an integer" in res.stderr


def test_vectors_from_c_trace_are_identical(tmp_path):
    """A vector set written from the C twin's trace is byte-identical (CSV) to one written
    from the numba trace."""
    cfg = make_config(**VECTOR_CONFIGS[5])
    compiled = P.compile_params(cfg)
    inputs = synth_inputs(cfg, 1000, np.random.default_rng(4), SEGMENT_KINDS)
    tr_py, _ = run_firmware(compiled, *inputs)
    tr_c, _ = ctwin.run_c(compiled, *inputs, state=new_state())
    a = write_vectors(tmp_path / "py", compiled, *inputs, tr_py)
    b = write_vectors(tmp_path / "c", compiled, *inputs, tr_c)
    for name in ("params.csv", "tables.csv", "state0.csv", "inputs.csv", "trace.csv"):
        with open(os.path.join(a, name), "rb") as fa, open(os.path.join(b, name), "rb") as fb:
            assert fa.read() == fb.read(), name
