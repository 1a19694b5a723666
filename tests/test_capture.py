"""rdc.analysis.capture / ``rdc-emu capture``: a capture at the firmware's own sample instants gives
the simulated run's registers bit for bit; a 1 MS/s capture stays within the linear
interpolation error; bad captures exit 2 naming the problem, nothing written."""

import math
import wave

import numpy as np
import pytest

from rdc import scenario as scn
from rdc.analysis.capture import run_capture
from rdc.analysis.capture_io import read_capture, write_capture
from rdc.analysis.capture_resample import sample_instants
from rdc.cli import main
from rdc.scenario.firmware_map import compile_firmware
from rdc.sim.adc import adc_code_to_volts, adc_lsb
from rdc.sim.driver import build, simulate

MOTION = "[motion]\nkind = 'constant'\nspeed_rpm = 900.0\n"
IMPERFECT = [
    "resolver.quadrature_deg=4",
    "resolver.amplitude_imbalance=0.03",
    "resolver.envelope_offset_sin=0.01",
    "resolver.noise_v_rms=0.003",
]


def _simulated(overrides):
    sc = scn.loads(MOTION, ["run.duration_s=0.03", *overrides])
    res = simulate(build(sc), record_regs=True, record_inputs=True)
    return sc, res


@pytest.mark.parametrize("n_samples", [1, 4])
def test_capture_at_the_firmware_instants_is_bit_exact(tmp_path, n_samples):
    """The simulated run's ADC inputs as volts at exactly the firmware's sample instants,
    written as CSV and read back through ``capture``: every register of every ISR equal."""
    sc, res = _simulated([*IMPERFECT, f"adc.samples_per_isr={n_samples}"])
    ins = res.extra["inputs"]
    assert not np.any(ins["v_cmd"]) and not np.any(ins["i_fb"])  # open loop, as capture runs
    compiled = compile_firmware(sc)
    n_isr = ins["adc_sin"].shape[0]
    t = sample_instants(compiled.config, n_isr).ravel()
    bits, fs = sc["adc"]["bits"], sc["adc"]["full_scale_v"]
    volts = [
        np.array([adc_code_to_volts(c, bits, fs) for c in ins[k].ravel()])
        for k in ("adc_sin", "adc_cos")
    ]
    order = np.argsort(t, kind="stable")
    cap = {"t": t[order], "sin": volts[0][order], "cos": volts[1][order]}
    path = tmp_path / "cap.csv"
    write_capture(path, cap)
    _, regs = run_capture(read_capture(path), sc, compiled)
    assert regs.shape == res.regs.shape
    for name in regs.dtype.names:
        assert np.array_equal(regs[name], res.regs[name]), name


def _analytic(sc, t):
    """The resolver's signals (rdc.sim.resolver formula, no noise) at times t [s]."""
    rs = sc["resolver"]
    w = 2 * math.pi * rs["excitation_hz"]
    theta = sc["motion"]["speed_rpm"] * 2 * math.pi / 60 * t * rs["pole_pairs"]
    amp = rs["ratio"] * rs["excitation_v"] * np.sin(w * t + math.radians(rs["phase_shift_deg"]))
    q = math.radians(rs["quadrature_deg"])
    return amp * np.sin(theta), amp * (1 + rs["amplitude_imbalance"]) * np.cos(theta + q)


def test_one_megasample_capture_within_interpolation_error():
    """Linear interpolation between samples h apart errs by at most h^2/8 max|v''|, and
    |v''| <= (w_ex + w_el)^2 r A (1 + |x|) for the modulated carrier: at 1 MS/s and 8 kHz
    about 1.2 mV, half an LSB of the default ADC.  So each ADC code differs from the exact
    instant's by at most floor(d / LSB) + 1 (one rounding boundary), and the measured angle
    (a function of one ISR's codes) by at most sqrt(2) (that many LSB) / envelope
    amplitude, plus the atan2's own resolution (2^-18 rad for 20 CORDIC iterations)."""
    sc = scn.loads(MOTION, ["run.duration_s=0.02", "resolver.quadrature_deg=3"])
    compiled = compile_firmware(sc)
    rs = sc["resolver"]
    h = 1e-6
    t = np.arange(0, 0.02, h)
    s, c = _analytic(sc, t)
    _, regs_1m = run_capture({"t": t, "sin": s, "cos": c}, sc, compiled)
    n = regs_1m.size
    ti = sample_instants(compiled.config, n).ravel()
    order = np.argsort(ti)
    se, ce = _analytic(sc, ti[order])
    _, regs_x = run_capture({"t": ti[order], "sin": se, "cos": ce}, sc, compiled)
    assert regs_x.size >= n - 1
    w = 2 * math.pi * rs["excitation_hz"] + sc["motion"]["speed_rpm"] * 2 * math.pi / 60
    ra = rs["ratio"] * rs["excitation_v"] * (1 + abs(rs["amplitude_imbalance"]))
    d = h * h / 8 * w * w * ra
    lsb = adc_lsb(sc["adc"]["bits"], sc["adc"]["full_scale_v"])
    codes = math.floor(d / lsb) + 1
    a = regs_1m[: regs_x.size - 1]
    b = regs_x[: regs_x.size - 1]
    q15 = 2 ** (16 - sc["adc"]["bits"])  # one ADC code in the Q15 sample
    assert np.max(np.abs(a["adc_sin"] - b["adc_sin"])) <= codes * q15
    assert np.max(np.abs(a["adc_cos"] - b["adc_cos"])) <= codes * q15
    env = rs["ratio"] * rs["excitation_v"] * (1 - abs(rs["amplitude_imbalance"]))
    bound = math.sqrt(2) * codes * lsb / env + 2.0**-18
    dp = ((a["pres"].astype(np.int64) - b["pres"]) + 2**31) % 2**32 - 2**31
    assert np.max(np.abs(dp)) * 2 * math.pi / 2**32 <= bound
    assert np.max(np.abs(dp)) > 0  # the two captures do differ: the bound is not vacuous


def _good(n=4000, rate=1e6):
    t = np.arange(n) / rate
    return {"t": t, "sin": np.sin(2 * math.pi * 8000 * t), "cos": np.cos(2 * math.pi * 8000 * t)}


def _csv(tmp_path, cap, name="c.csv"):
    p = tmp_path / name
    write_capture(p, cap)
    return p


def _refused(tmp_path, path, *words, extra=()):
    out = tmp_path / "out"
    rc = main(["capture", str(path), "--out", str(out), *extra])
    assert rc == 2
    assert not out.exists()
    return words


def _check(capsys, tmp_path, path, *words, extra=()):
    _refused(tmp_path, path, extra=extra)
    err = capsys.readouterr().err
    for w in words:
        assert w in err, err


def test_bad_missing_column(tmp_path, capsys):
    cap = _good()
    del cap["cos"]
    _check(capsys, tmp_path, _csv(tmp_path, cap), "no column 'cos'")


def test_bad_non_monotonic_time(tmp_path, capsys):
    cap = _good()
    cap["t"][100] = cap["t"][99]
    _check(capsys, tmp_path, _csv(tmp_path, cap), "not strictly increasing at row 100")


def test_bad_nan(tmp_path, capsys):
    cap = _good()
    cap["sin"][7] = np.nan
    _check(capsys, tmp_path, _csv(tmp_path, cap), "column sin has a NaN", "row 7")


def test_bad_too_short(tmp_path, capsys):
    _check(capsys, tmp_path, _csv(tmp_path, _good(n=20)), "too short for one ISR")


def test_bad_too_slow_for_the_carrier(tmp_path, capsys):
    _check(capsys, tmp_path, _csv(tmp_path, _good(n=400, rate=40000.0)), "fewer than 8 samples")


@pytest.mark.parametrize("channels", [1, 5])
def test_bad_wav_channel_count(tmp_path, capsys, channels):
    p = tmp_path / "c.wav"
    with wave.open(str(p), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(1000000)
        w.writeframes(np.zeros(100 * channels, "<i2").tobytes())
    _check(capsys, tmp_path, p, f"has {channels} channels", "2-4")


def test_map_and_examples_round_trip(tmp_path):
    """--write-example writes each format; all three read back to the same capture (WAV
    to 16-bit resolution) and --map renames columns."""
    ex = tmp_path / "ex"
    assert main(["capture", "--write-example", str(ex)]) == 0
    a = read_capture(ex / "example.csv")
    b = read_capture(ex / "example.npz")
    c = read_capture(ex / "example.wav", scale=8.0)
    for k in ("t", "sin", "cos", "excitation", "angle"):
        assert np.array_equal(a[k], b[k])
        half_lsb = (8.0 if k != "angle" else math.pi) / 65536
        assert np.max(np.abs(a[k] - c[k])) <= half_lsb * (1 + 1e-9)
    np.savez(tmp_path / "m.npz", time=a["t"], S=a["sin"], C=a["cos"])
    m = read_capture(tmp_path / "m.npz", {"t": "time", "sin": "S", "cos": "C"})
    assert np.array_equal(m["sin"], a["sin"])
    out = tmp_path / "run"
    assert main(["capture", str(ex / "example.csv"), "--out", str(out)]) == 0
    z = np.load(out / "trace.npz")
    assert "reg_sin_res" in z.files and np.all(np.isfinite(z["theta"]))


# ---- found in review: float rounding of instants, file names, BOM, inputs inside --out


def test_instants_written_another_way_are_still_the_firmware_instants(tmp_path):
    """The same instants written as ``k / f + t0`` instead of ``k * (1/f) + t0`` differ in
    the last bits; the capture must still be taken sample for sample (bit-exact)."""
    sc, res = _simulated([*IMPERFECT])
    ins = res.extra["inputs"]
    compiled = compile_firmware(sc)
    n_isr = ins["adc_sin"].shape[0]
    t_exact = sample_instants(compiled.config, n_isr).ravel()
    t_other = np.arange(n_isr) / 16000 + 31.25e-6
    assert not np.array_equal(t_exact, t_other) and np.allclose(t_exact, t_other, rtol=1e-12)
    bits, fs = sc["adc"]["bits"], sc["adc"]["full_scale_v"]
    cap = {
        "t": t_other,
        "sin": np.array([adc_code_to_volts(c, bits, fs) for c in ins["adc_sin"].ravel()]),
        "cos": np.array([adc_code_to_volts(c, bits, fs) for c in ins["adc_cos"].ravel()]),
    }
    _, regs = run_capture(read_capture(_csv(tmp_path, cap)), sc, compiled)
    assert np.array_equal(regs["pres"], res.regs["pres"])


@pytest.mark.parametrize("n", [1000, 1234, 4001, 19999])
def test_exactly_eight_samples_per_carrier_period_is_accepted(n):
    from rdc.analysis.capture_resample import _check_rate

    cfg = compile_firmware(scn.loads("")).config
    for t in (np.arange(n) / 64000, np.arange(n) * (1 / 64000), np.linspace(0, (n - 1) / 64000, n)):
        _check_rate(t, t[:1], cfg)  # no exception


def test_messages_name_the_file(tmp_path, capsys):
    path = _csv(tmp_path, _good(n=400, rate=40000.0), name="slow.csv")
    _check(capsys, tmp_path, path, "slow.csv", "fewer than 8 samples")
    _check(capsys, tmp_path, _csv(tmp_path, _good(n=20), name="short.csv"), "short.csv")


def test_bom_and_header_only_csv(tmp_path, capsys):
    p = tmp_path / "bom.csv"
    cap = _good()
    write_capture(p, cap)
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    assert read_capture(p)["t"].size == cap["t"].size
    h = tmp_path / "header.csv"
    h.write_text("t,sin,cos\n")
    _check(capsys, tmp_path, h, "no data rows")


def test_input_inside_out_is_refused(tmp_path, capsys):
    ex = tmp_path / "ex"
    assert main(["capture", "--write-example", str(ex)]) == 0
    assert main(["capture", str(ex / "example.npz"), "--out", str(ex)]) == 2
    assert "does not hold the input" in capsys.readouterr().err
    assert (ex / "example.npz").exists()
