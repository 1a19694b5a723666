"""Software in the loop (rdc.sil): the C twin behind rdc_sil.h reproduces the
model's closed loop bit for bit; a foreign firmware closes the loop; crash, hang, compile
error, missing symbol and wrong ABI are reported with the right exit codes."""

import ctypes
import json
import os
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from firmware_model.ctwin import find_compiler
from rdc import scenario as scn
from rdc.cli import main
from rdc.scenario import ScenarioError
from rdc.sil import FirmwareCrash
from rdc.sil import kernel as kn
from rdc.sil.build import HEADER, INCLUDE_DIR, prepare
from rdc.sil.header import example_source
from rdc.sil.loop import simulate
from rdc.sim.driver import build

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ATAN2F = os.path.join(ROOT, "examples", "sil", "atan2f_isr.c")
HEAD = '#include "rdc_sil.h"\n'
# A firmware with a zero current command, whose ISR runs BODY (isr_count in k).
STUB = (
    HEAD
    + """
typedef struct { int64_t n; } st_t;
size_t rdc_sil_state_size(void) { return sizeof(st_t); }
void rdc_sil_reset(void *s) { ((st_t *)s)->n = 0; }
void rdc_sil_isr(void *s, const rdc_sil_in *in, rdc_sil_out *out)
{
    int64_t k = in->isr_count;
    ((st_t *)s)->n++;
    BODY
    out->i_cmd = 0;
}
"""
)


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("RDC_SIL_CACHE", str(tmp_path_factory.getbasetemp() / "sil-cache"))


def _firmware(tmp_path, text, name="fw.c", **kw):
    p = tmp_path / name
    p.write_text(text)
    return prepare([p], **kw)


def _stub(tmp_path, body, name="fw.c"):
    p = tmp_path / name
    p.write_text(STUB.replace("BODY", body))
    return str(p)


def _short(*extra):
    return ["--set", "run.duration_s=0.02", *extra]


def assert_same_run(model, sil):
    """Every column of the SIL trace equals the model's bit for bit; the metrics too."""
    assert list(sil.trace) == list(kn.SIL_COLUMNS)
    for name, col in sil.trace.items():
        ref = model.trace[name]
        if not np.array_equal(col, ref, equal_nan=True):
            i = int(np.flatnonzero(~((col == ref) | (np.isnan(col) & np.isnan(ref))))[0])
            pytest.fail(f"column {name} differs first at row {i}: {col[i]!r} != {ref[i]!r}")
    for key, v in model.metrics.items():
        if key != "err_rms":
            assert sil.metrics[key] == v, key


@st.composite
def scenarios(draw):
    """Overrides in the spirit of tests/test_ctwin.py's configurations, closed loop."""
    isr_hz = draw(st.sampled_from([8000.0, 10000.0, 16000.0, 20000.0]))
    n_samp = draw(st.sampled_from([1, 2, 4, 8]))
    ratio = draw(st.sampled_from([1, 2]))
    T_us = 1e6 / isr_hz
    o = {
        "run.duration_s": 0.02,
        "run.isr_hz": isr_hz,
        "run.decimate": draw(st.sampled_from([1, 1, 3])),
        "run.seed": draw(st.integers(0, 2**32)),
        "resolver.excitation_hz": isr_hz / ratio,
        "resolver.pole_pairs": draw(st.integers(1, 4)),
        "resolver.noise_v_rms": draw(st.sampled_from([0.0, 0.002, 0.02])),
        "resolver.offset_sin_v": draw(st.floats(-0.05, 0.05)),
        "adc.samples_per_isr": n_samp,
        "adc.bits": draw(st.sampled_from([8, 10, 12, 14, 16])),
        "adc.sample_time_us": draw(st.floats(0.0, T_us * 0.999)),
        "firmware.rdc": draw(st.sampled_from(["traditional", "observer"])),
        "firmware.angle": draw(st.sampled_from(["cordic", "cmsis_q31", "cmsis_q15"])),
        "firmware.cordic_iterations": draw(st.integers(8, 30)),
        "firmware.error": draw(st.sampled_from(["atan2", "cross"])),
        "firmware.bandwidth_hz": draw(st.floats(100.0, 1500.0)),
        "firmware.velocity_divider": draw(st.sampled_from([1, 1, 2, 4])),
        "firmware.decoupling": draw(st.booleans()),
        "firmware.dc_offset_removal": draw(st.booleans()),
        "firmware.velocity_kvp": draw(st.floats(0.05, 0.5)),
        "firmware.carrier_phase_deg": draw(st.floats(-20.0, 20.0)),
        "command.kind": draw(st.sampled_from(["velocity_step", "velocity_sine", "velocity_ramp"])),
        "command.amplitude_rpm": draw(st.floats(-3000.0, 3000.0)),
        "command.frequency_hz": 50.0,
        "command.start_s": 0.002,
        "plant.coulomb_nm": draw(st.sampled_from([0.0, 0.0, 0.02])),
        "plant.latency_us": draw(st.sampled_from([None, T_us, 1.5 * T_us, 2.5 * T_us])),
    }
    # A key the drawn settings make inert is refused (rdc.scenario.rules.EFFECTS): keep it
    # at its default there.
    if o["firmware.angle"] != "cordic":
        o["firmware.cordic_iterations"] = None
    if o["command.kind"] != "velocity_sine":
        o["command.frequency_hz"] = None
    if draw(st.booleans()):
        o["disturbance.kind"] = "step"
        o["disturbance.amplitude_nm"] = draw(st.floats(-0.5, 0.5))
        o["disturbance.start_s"] = 0.01
    return o


def _load(overrides):
    sets = [f"{k}={json.dumps(v)}" for k, v in overrides.items() if v is not None]
    return scn.loads("", sets)


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(overrides=scenarios())
def test_c_twin_behind_abi_equals_model(tmp_path, overrides):
    """example_isr.c (the C twin, generated for the scenario) in the closed loop, through
    the child process: every trace column identical to the numba model's."""
    try:
        model = build(_load(overrides))
    except ScenarioError:
        assume(False)
    ref = simulate(model, record_regs=False)
    fw = _firmware(tmp_path, example_source(model.compiled, "test"), "example_isr.c")
    assert_same_run(ref, simulate(build(model.scenario), firmware=fw))


def test_cli_run_example_and_summary(tmp_path, capsys):
    """sil-header writes the package's header and an example; run --firmware-c on it
    writes the model's columns bit for bit and records the firmware in summary.json."""
    hdr = tmp_path / "sil"
    assert main(["sil-header", "--out", str(hdr), *_short()]) == 0
    assert (hdr / "rdc_sil.h").read_text() == HEADER.read_text()
    out_c, out_m = tmp_path / "c", tmp_path / "m"
    argv = ["run", *_short(), "--firmware-c", str(hdr / "example_isr.c"), "--out", str(out_c)]
    assert main(argv) == 0
    assert "ns per ISR" in capsys.readouterr().out
    assert main(["run", *_short(), "--out", str(out_m)]) == 0
    a, b = np.load(out_c / "trace.npz"), np.load(out_m / "trace.npz")
    assert sorted(a.files) == sorted(kn.SIL_COLUMNS)
    for name in a.files:
        assert np.array_equal(a[name], b[name]), name
    s = json.loads((out_c / "summary.json").read_text())
    fw = s["firmware_c"]
    assert (
        fw["source_sha256"]
        == __import__("hashlib").sha256((hdr / "example_isr.c").read_bytes()).hexdigest()
    )
    assert "-O2" in fw["compiler"] and "-shared" in fw["compiler"]
    assert fw["ns_per_isr"] > 0 and fw["timed_isrs"] == 320
    assert s["metrics"]["err_rms"] is None and (out_c / "plot.png").is_file()


def test_foreign_firmware_closes_the_loop():
    """The float atan2f + PLL firmware of examples/ holds the 200 rpm step: the speed
    settles within the 2 % band and the position estimate follows the rotor."""
    sc = scn.loads("", ["run.duration_s=0.06"])
    res = simulate(build(sc), firmware=prepare([ATAN2F]))
    assert res.metrics["settling_time_s"] is not None
    tail = res.trace["t"] > 0.04
    omega = res.trace["omega"][tail] * 30 / np.pi
    assert np.all(np.abs(omega - 200.0) < 4.0)
    # angle estimate within 0.1 deg of the rotor once settled (12-bit ADC: ~0.03 deg)
    err = np.angle(np.exp(1j * (res.trace["p_est"][tail] - res.trace["theta"][tail])))
    assert np.max(np.abs(err)) < np.radians(0.1)


def test_crash_names_isr_exit_3(tmp_path, capsys):
    src = _stub(tmp_path, "if (k == 123) { volatile int *p = 0; *p = 1; }")
    out = tmp_path / "out"
    assert main(["run", *_short(), "--firmware-c", src, "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "crashed (SIGSEGV) in ISR 123 " in err and "nothing written" in err
    assert not out.exists()


def test_abort_names_isr(tmp_path):
    fw = prepare([_stub(tmp_path, "if (k == 7) __builtin_trap();")])
    with pytest.raises(FirmwareCrash, match=r"crashed \(SIG(ILL|TRAP)\) in ISR 7 "):
        simulate(build(scn.loads("", ["run.duration_s=0.01"])), firmware=fw)


def test_hang_killed_after_time_limit(tmp_path, capsys):
    src = _stub(tmp_path, "if (k == 42) { for (;;) { ((volatile st_t *)s)->n++; } }")
    out = tmp_path / "out"
    argv = ["run", *_short(), "--firmware-c", src, "--isr-timeout", "0.5", "--out", str(out)]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "did not return within 0.5 s in ISR 42 " in err
    assert not out.exists()


def test_compile_error_shows_compiler_message(tmp_path, capsys):
    src = _stub(tmp_path, "this is not C;")
    out = tmp_path / "out"
    assert main(["run", *_short(), "--firmware-c", src, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--firmware-c" in err and "compiling failed" in err and "fw.c:" in err
    assert not out.exists()


def test_missing_symbol_exit_2(tmp_path, capsys):
    src = tmp_path / "fw.c"
    src.write_text(STUB.replace("BODY", "").replace("void rdc_sil_reset", "void other_reset"))
    out = tmp_path / "out"
    assert main(["run", *_short(), "--firmware-c", str(src), "--out", str(out)]) == 2
    assert "missing symbol rdc_sil_reset" in capsys.readouterr().err
    assert not out.exists()


def test_wrong_abi_version_exit_2(tmp_path):
    """A firmware built against another version of the header (its own copy, found
    before rdc-emu's) is refused when loaded."""
    other = HEADER.read_text().replace("#define RDC_SIL_ABI 1", "#define RDC_SIL_ABI 2")
    (tmp_path / "rdc_sil.h").write_text(other)
    fw = _firmware(tmp_path, STUB.replace("BODY", ""))
    with pytest.raises(ScenarioError, match="wrong ABI version 2: .*RDC_SIL_ABI 1"):
        simulate(build(scn.loads("", ["run.duration_s=0.01"])), firmware=fw)


def test_undefined_function_is_a_link_error(tmp_path):
    with pytest.raises(ScenarioError, match="no_such_function"):
        prepare([_stub(tmp_path, "extern void no_such_function(void); no_such_function();")])


def test_cache_keyed_by_sources_and_flags(tmp_path):
    src = _stub(tmp_path, "")
    a = prepare([src])
    assert not a.cache_hit and prepare([src]).cache_hit
    b = prepare([src], cflags="-DX=1")
    assert not b.cache_hit and b.library != a.library
    # a prebuilt .so runs as it is
    res = simulate(build(scn.loads("", ["run.duration_s=0.005"])), firmware=prepare([a.library]))
    assert "p_est" not in res.trace and np.all(res.trace["iq_cmd"] == 0.0)


def test_abi_structs_match_dtypes(tmp_path):
    """offsetof/sizeof of rdc_sil_in/out as the compiler lays them out == the dtypes."""
    fields = {"rdc_sil_in": kn.SIL_IN_DTYPE, "rdc_sil_out": kn.SIL_OUT_DTYPE}
    lines = [HEAD, "#include <stddef.h>"]
    for struct, dt in fields.items():
        lines.append(f"size_t {struct}_size(void) {{ return sizeof({struct}); }}")
        for f in dt.names:
            lines.append(f"size_t {struct}_{f}(void) {{ return offsetof({struct}, {f}); }}")
    (tmp_path / "lay.c").write_text("\n".join(lines) + "\n")
    so = tmp_path / "lay.so"
    cmd = [*find_compiler(), "-shared", "-fPIC", f"-I{INCLUDE_DIR}", str(tmp_path / "lay.c")]
    subprocess.run([*cmd, "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))
    for struct, dt in fields.items():
        get = getattr(lib, f"{struct}_size")
        get.restype = ctypes.c_size_t
        assert get() == dt.itemsize, struct
        for f in dt.names:
            get = getattr(lib, f"{struct}_{f}")
            get.restype = ctypes.c_size_t
            assert get() == dt.fields[f][1], (struct, f)


@pytest.fixture(scope="module")
def example_isr(tmp_path_factory):
    """example_isr.c of the default scenario (its parameters: every test below keeps
    the firmware keys at their defaults)."""
    p = tmp_path_factory.mktemp("example") / "example_isr.c"
    p.write_text(example_source(build(scn.loads("")).compiled, "default"))
    return str(p)


def test_bode_with_c_twin_equals_model(example_isr, tmp_path):
    common = ["--response", "velocity-closed", "--from", "50", "--to", "400", "--points", "2"]
    c, m = tmp_path / "c", tmp_path / "m"
    assert main(["bode", *common, "--firmware-c", example_isr, "--out", str(c)]) == 0
    assert main(["bode", *common, "--out", str(m)]) == 0
    assert (c / "bode.csv").read_text() == (m / "bode.csv").read_text()
    assert "firmware_c" in json.loads((c / "bode.json").read_text())


SWEEP = """
[sweep]
samples = 1
[set]
"run.duration_s" = 0.02
[axes]
"command.amplitude_rpm" = [100.0, 300.0]
"disturbance.kind" = ["none", "step"]
"""


def test_sweep_with_c_twin_equals_model(example_isr, tmp_path):
    """The firmware travels with the sweep to the worker processes; the metrics equal
    the model's sweep (C firmware: no saturation counters, fault names or err rms); the
    store's fingerprint includes the firmware, so another firmware does not resume it."""
    from rdc.exec.sweep import run_sweep
    from rdc.exec.sweep_parse import loads_sweep
    from rdc.exec.sweep_spec import SweepError

    model_rows = run_sweep(loads_sweep(SWEEP), tmp_path / "m", processes=1).to_pylist()
    sw = loads_sweep(SWEEP)
    sw.firmware = prepare([example_isr])
    c_rows = run_sweep(sw, tmp_path / "c", processes=2).to_pylist()
    for a, b in zip(c_rows, model_rows, strict=True):
        for k in ("rise_time_s", "overshoot_pct", "settling_time_s", "v_ripple_rms"):
            assert a[k] == b[k], k
        assert a["sat_cur"] is None and a["err_rms"] is None
    other = loads_sweep(SWEEP)
    other.firmware = prepare([ATAN2F])
    with pytest.raises(SweepError, match="holds a different sweep"):
        run_sweep(other, tmp_path / "c", processes=1)


@pytest.mark.parametrize("command", ["tune", "vectors", "paper"])
def test_model_only_commands_refuse_firmware_c(command, tmp_path, capsys):
    argv = [command, "--firmware-c", "x.c", "--out", str(tmp_path / "o")]
    if command == "tune":
        argv += ["--phase-margin", "45"]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert "unrecognized arguments: --firmware-c" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit):  # --help says why, and what to run instead
        main([command, "--help"])
    assert f"{command} does not run C firmware" in capsys.readouterr().out


def test_prescribed_motion_equals_model(tmp_path):
    """Under prescribed motion (the dynamometer path of the kernel) the twin behind the
    ABI gives the model's estimates too; one LSB off in one ISR is caught."""
    sc = scn.loads(
        "",
        [
            "run.duration_s=0.02",
            "motion.kind=sine",
            "motion.speed_rpm=300.0",
            "motion.amplitude_deg=20.0",
            "motion.frequency_hz=40.0",
            "disturbance.kind=none",
        ],
    )
    model = build(sc)
    src = example_source(model.compiled, "motion")
    ref = simulate(model, record_regs=False)
    assert_same_run(ref, simulate(build(sc), firmware=_firmware(tmp_path, src)))
    bad = src.replace(
        "out->p_mech = s->p_mech;", "out->p_mech = s->p_mech + (in->isr_count == 50);"
    )
    res = simulate(build(sc), firmware=_firmware(tmp_path, bad, "bad.c"))
    with pytest.raises(pytest.fail.Exception, match="column p_est differs first at row 51"):
        assert_same_run(ref, res)


def test_sigterm_kills_the_child(tmp_path):
    """SIGTERM to rdc-emu during a hanging ISR: exit 143 and the child is gone."""
    import signal
    import sys
    import time

    marker = tmp_path / "pid"
    body = (
        f'if (k == 10) {{ FILE *f = fopen("{marker}", "w"); fprintf(f, "%d", (int)getpid()); '
        "fclose(f); for (;;) { ((volatile st_t *)s)->n++; } }"
    )
    src = tmp_path / "fw.c"
    src.write_text(
        "#define _POSIX_C_SOURCE 200809L\n#include <stdio.h>\n#include <unistd.h>\n"
        + STUB.replace("BODY", body)
    )
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rdc.cli", "run", *_short(), "--firmware-c", str(src)]
    proc = subprocess.Popen([*cmd, "--isr-timeout", "600", "--out", str(out)], cwd=ROOT)
    try:
        t0 = time.monotonic()
        while not (marker.exists() and marker.read_text()):
            assert proc.poll() is None and time.monotonic() - t0 < 60
            time.sleep(0.05)
        child = int(marker.read_text())
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 143
    finally:
        if proc.poll() is None:
            proc.kill()
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)
    assert not out.exists()
