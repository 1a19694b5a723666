"""Hostile input to the analysis commands: captures, calibration, datasheet, a C ISR's
outputs, overlays.  Each refusal exits 2 with a message naming the problem and writes
nothing (an existing ``--out`` is left byte for byte as it was)."""

import json
import os
import pickle
import wave

import numpy as np
import pytest

from rdc.analysis import capture_io, capture_resample
from rdc.analysis.capture_io import example_capture, write_capture
from rdc.cli import main


def _tree(path):
    """Every file under ``path`` with its bytes (None when ``path`` does not exist)."""
    if not os.path.exists(path):
        return None
    out = {}
    for root, _, files in os.walk(path):
        for f in files:
            p = os.path.join(root, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, path)] = fh.read()
    return out


def _refused(capsys, argv, out, *words):
    """``argv --out out`` exits 2, its message holds every one of ``words`` and ``out`` is
    as it was."""
    before = _tree(out)
    capsys.readouterr()
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, (w, err)
    assert "Traceback" not in err
    assert _tree(out) == before
    return err


@pytest.fixture
def out(tmp_path):
    """An existing output directory of an earlier capture run, to be left as it was."""
    d = tmp_path / "out"
    src = tmp_path / "ok.csv"
    write_capture(src, example_capture(n_isr=400))
    assert main(["capture", str(src), "--out", str(d)]) == 0
    return d


def _csv(tmp_path, text, name="c.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


# ---- captures: bounds ----------------------------------------------------------------


def test_capture_larger_than_the_bound(tmp_path, capsys, out):
    p = tmp_path / "big.csv"
    with open(p, "wb") as f:
        f.write(b"t,sin,cos\n")
        f.truncate(capture_io.MAX_CAPTURE_BYTES + 1)  # sparse: no disk, nothing read
    _refused(capsys, ["capture", str(p)], out, "larger than", str(capture_io.MAX_CAPTURE_BYTES))


def test_capture_of_nul_bytes(tmp_path, capsys, out):
    p = tmp_path / "nul.csv"
    with open(p, "wb") as f:
        f.write(b"t,sin,cos\n")
        f.truncate(2**20)
    _refused(capsys, ["capture", str(p)], out, "NUL bytes")


def test_capture_with_more_rows_than_the_bound(tmp_path, capsys, out, monkeypatch):
    monkeypatch.setattr(capture_io, "MAX_CAPTURE_SAMPLES", 100)
    for ext in ("csv", "npz", "wav"):
        p = tmp_path / f"long.{ext}"
        write_capture(p, example_capture(n_isr=400))
        _refused(capsys, ["capture", str(p)], out, "more than 100 samples per channel")


def test_capture_with_more_isrs_than_the_bound(tmp_path, capsys, out, monkeypatch):
    monkeypatch.setattr(capture_resample, "MAX_CAPTURE_ISRS", 100)
    p = tmp_path / "c.npz"
    write_capture(p, example_capture(n_isr=400))
    _refused(capsys, ["capture", str(p)], out, "more than the 100 a capture may run")


def test_capture_with_time_in_nanoseconds(tmp_path, capsys, out):
    """Time in ns spans 1e9 times the capture: refused by its rate before the sample
    instants of 1e9 times the ISRs are allocated."""
    cap = example_capture(n_isr=400)
    cap["t"] = cap["t"] * 1e9
    p = tmp_path / "ns.npz"
    write_capture(p, cap)
    _refused(capsys, ["capture", str(p)], out, "S/s", "fewer than 8 samples per carrier")


def test_wav_at_1_hz(tmp_path, capsys, out):
    p = tmp_path / "slow.wav"
    with wave.open(str(p), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(1)
        w.writeframes(np.zeros((3600, 2), "<i2").tobytes())
    _refused(capsys, ["capture", str(p)], out, "is sampled at 1 S/s")


def test_npz_of_datetime64_time(tmp_path, capsys, out):
    cap = example_capture(n_isr=400)
    p = tmp_path / "dt.npz"
    t = (cap["t"] * 1e9).astype("datetime64[ns]")
    np.savez(p, t=t, sin=cap["sin"], cos=cap["cos"])
    _refused(capsys, ["capture", str(p)], out, "'t' is datetime64[ns]", "seconds")


# ---- captures: what cannot be read ---------------------------------------------------


def test_npz_of_object_arrays_and_a_pickle(tmp_path, capsys, out):
    cap = example_capture(n_isr=400)
    p = tmp_path / "obj.npz"
    np.savez(p, t=cap["t"], sin=cap["sin"].astype(object), cos=cap["cos"])
    _refused(capsys, ["capture", str(p)], out, "array 'sin' cannot be read", "object arrays")
    q = tmp_path / "pickle.npz"
    q.write_bytes(pickle.dumps({"t": [0.0, 1.0]}))
    _refused(capsys, ["capture", str(q)], out, "pickled data")
    r = tmp_path / "single.npz"
    with open(r, "wb") as f:
        np.save(f, cap["t"])
    _refused(capsys, ["capture", str(r)], out, "single NumPy array")


@pytest.mark.parametrize(
    "convert",
    [
        lambda a: a > 0,
        lambda a: np.round(a).astype(np.int8),
        lambda a: a.astype(str),
        lambda a: a + 1j,
    ],
    ids=["bool", "int8", "str", "complex"],
)
def test_npz_of_arrays_that_are_not_real_numbers(tmp_path, capsys, out, convert):
    cap = example_capture(n_isr=400)
    p = tmp_path / "bad.npz"
    np.savez(p, t=cap["t"], sin=convert(cap["sin"]), cos=cap["cos"])
    _refused(capsys, ["capture", str(p)], out, "array 'sin' is", "real numbers")


def test_npz_of_two_dimensional_arrays(tmp_path, capsys, out):
    cap = example_capture(n_isr=400)
    p = tmp_path / "2d.npz"
    np.savez(p, t=cap["t"], sin=np.stack([cap["sin"], cap["cos"]]), cos=cap["cos"])
    _refused(capsys, ["capture", str(p)], out, "array 'sin' has the shape", "one axis")


def test_csv_with_a_duplicate_column_name(tmp_path, capsys, out):
    cap = example_capture(n_isr=400)
    rows = "\n".join(
        f"{t!r},{s!r},{s!r},{c!r},{a!r}"
        for t, s, c, a in zip(cap["t"], cap["sin"], cap["cos"], cap["angle"], strict=True)
    )
    p = _csv(tmp_path, "t,sin,sin,cos,angle\n" + rows + "\n")
    _refused(capsys, ["capture", p], out, "column name 'sin' more than once")


def test_empty_csv(tmp_path, capsys, out):
    _refused(capsys, ["capture", _csv(tmp_path, "")], out, "is empty")
    _refused(capsys, ["capture", _csv(tmp_path, "\n\n", "blank.csv")], out, "is empty")
    _refused(capsys, ["capture", _csv(tmp_path, "t,sin,cos\n", "h.csv")], out, "header but no data")


def test_semicolon_and_decimal_comma_csv(tmp_path, capsys, out):
    p = _csv(tmp_path, "t;sin;cos\n0;0.1;0.2\n1;0.1;0.2\n")
    _refused(capsys, ["capture", p], out, "separated by semicolons (';')")
    q = _csv(tmp_path, "t;sin;cos\n0,0;0,1;0,2\n1,0;0,1;0,2\n", "dc.csv")
    _refused(capsys, ["capture", q], out, "separated by semicolons", "'.' decimal point")
    r = _csv(tmp_path, "t,sin,cos\n0;0.1;0.2\n1;0.1;0.2\n", "rows.csv")
    _refused(capsys, ["capture", r], out, "separated by semicolons")
    s = _csv(tmp_path, "t\tsin\tcos\n0\t0.1\t0.2\n", "tab.csv")
    _refused(capsys, ["capture", s], out, "separated by tabs")


def test_csv_that_is_not_utf8_or_not_numbers(tmp_path, capsys, out):
    p = tmp_path / "latin1.csv"
    p.write_bytes(b"t,sin,cos\n0,0.1,0.2\n1,\xe9,0.2\n")
    _refused(capsys, ["capture", str(p)], out, "is not UTF-8 text")
    q = _csv(tmp_path, "t,sin,cos\n0,0.1,0.2\n1,x,0.2\n", "x.csv")
    _refused(capsys, ["capture", q], out, "has a row that is not numbers")


@pytest.mark.parametrize(
    "mapping, words",
    [
        ("sin=cos", ["sin and cos would both read the column 'cos'"]),
        ("sin=sin,sin=cos", ["maps sin twice"]),
        ("sin=a,cos=a", ["sin and cos would both read the column 'a'"]),
    ],
)
def test_map_onto_one_column_refused(tmp_path, capsys, out, mapping, words):
    p = tmp_path / "c.csv"
    write_capture(p, example_capture(n_isr=400))
    _refused(capsys, ["capture", str(p), "--map", mapping], out, "--map", *words)


def test_mdf_channel_of_bytes(tmp_path, capsys, out):
    asammdf = pytest.importorskip("asammdf")
    cap = example_capture(n_isr=400)
    t = cap["t"]
    sigs = [
        asammdf.Signal(np.round(cap["sin"]).astype(np.int8), t, name="sin"),
        asammdf.Signal(cap["cos"], t, name="cos"),
    ]
    mdf = asammdf.MDF(version="4.10")
    mdf.append(sigs, common_timebase=True)
    p = tmp_path / "s.mf4"
    with open(p, "wb+") as f:
        mdf.save(f)
    mdf.close()
    _refused(capsys, ["capture", str(p)], out, "channel 'sin' of", "real numbers")


# ---- calibrate -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "setting", ["resolver.fault=cos_open", "resolver.ratio=1e-9"], ids=["cos_open", "zero"]
)
def test_calibrate_without_an_ellipse(tmp_path, capsys, setting):
    err = _refused(
        capsys, ["calibrate", "--set", setting], tmp_path / "cal", "do not (sin_res spans"
    )
    assert "nothing to calibrate" in err


def test_calibrate_a_clipped_capture(tmp_path, capsys):
    cap = example_capture(n_isr=400)
    for k in ("sin", "cos"):
        m = 0.8 * np.abs(cap[k]).max()
        cap[k] = np.clip(cap[k], -m, m)
    p = tmp_path / "clip.npz"
    write_capture(p, cap)
    _refused(
        capsys,
        ["calibrate", "--capture", str(p)],
        tmp_path / "cal",
        "sin samples at exactly its maximum",
        "clipped",
    )


def _clipped_flat(tmp_path):
    cap = example_capture(n_isr=400)
    for k in ("sin", "cos"):
        m = 0.8 * np.abs(cap[k]).max()
        cap[k] = np.clip(cap[k], -m, m)
    write_capture(tmp_path / "clip.npz", cap)
    return [str(tmp_path / "clip.npz")]


def _clipped_at_the_adc(tmp_path):
    write_capture(tmp_path / "loud.npz", example_capture(n_isr=400))
    return [str(tmp_path / "loud.npz"), "--scale", "3"]  # 3x the volts: codes at the rails


@pytest.mark.parametrize(
    "make, words",
    [(_clipped_flat, "sin samples at exactly its maximum"), (_clipped_at_the_adc, "at a rail")],
    ids=["flat-tops", "adc-rails"],
)
def test_capture_flags_what_calibrate_refuses(tmp_path, capsys, make, words):
    """One clipping rule (rdc.analysis.capture.clipping): capture flags a clipped capture
    (a warning line, summary.json's clipping), calibrate --capture refuses the same file."""
    args = make(tmp_path)
    out = tmp_path / "cap"
    assert main(["capture", *args, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rdc-emu capture: warning: "), err
    assert words in err and "clipped" in err
    clip = json.loads((out / "summary.json").read_text())["clipping"]
    assert clip["clipped"] is True
    assert bool(clip["flat_tops"]) == (make is _clipped_flat)
    assert (clip["adc_rail_samples"] > 0) == (make is _clipped_at_the_adc)
    cal = ["calibrate", "--capture", args[0], *args[1:]]
    _refused(capsys, cal, tmp_path / "cal", words, "clipped")


def test_an_unclipped_capture_is_not_flagged(tmp_path, capsys):
    write_capture(tmp_path / "ok.npz", example_capture(n_isr=400))
    assert main(["capture", str(tmp_path / "ok.npz"), "--out", str(tmp_path / "cap")]) == 0
    assert "warning" not in capsys.readouterr().err
    clip = json.loads((tmp_path / "cap" / "summary.json").read_text())["clipping"]
    assert clip == {
        "clipped": False,
        "flat_tops": [],
        "adc_rail_samples": 0,
        "saturated_demodulations": 0,
    }


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--map", "sin=a"], ["--map", "applies only to a capture (--capture FILE)"]),
        (["--scale", "8"], ["--scale", "applies only to a capture"]),
        (["--set", "run.duration_s=5"], ["run.duration_s = 5.0: does not apply to calibrate"]),
        (["--set", "motion.kind=ramp"], ['motion.kind = "ramp": does not apply to calibrate']),
        (["--set", "disturbance.kind=step"], ["disturbance.kind", "does not apply to calibrate"]),
    ],
)
def test_calibrate_refuses_what_it_would_ignore(tmp_path, capsys, argv, words):
    _refused(capsys, ["calibrate", *argv], tmp_path / "cal", *words)


# ---- datasheet -----------------------------------------------------------------------


def test_datasheet_refuses_noise_that_drowns_the_signal(tmp_path, capsys):
    _refused(
        capsys,
        ["datasheet", "--set", "resolver.noise_v_rms=5"],
        tmp_path / "ds",
        "resolver.noise_v_rms = 5.0: must be at most 0.35 V rms",
    )


# ---- overlays ------------------------------------------------------------------------


def test_overlay_unknown_key_names_the_file(tmp_path, capsys):
    ov = tmp_path / "cal.toml"
    ov.write_text("[firmware]\nbandwith_hz = 500\n")
    _refused(
        capsys,
        ["run", "--overlay", str(ov)],
        tmp_path / "run",
        "firmware.bandwith_hz = 500: unknown key",
        f"(in the overlay {ov})",
    )
    ov.write_text("[firmwar]\nbandwidth_hz = 500\n")
    _refused(capsys, ["run", "--overlay", str(ov)], tmp_path / "run", f"(in the overlay {ov})")


def _overlay_commands():
    """Every command that takes ``--overlay``, with the positionals it needs."""
    import argparse

    from rdc.cli.parser import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(n for n, p in sub.choices.items() if "--overlay" in p._option_string_actions)


def test_every_command_with_overlays_is_checked_below():
    assert _overlay_commands() == [
        "bode", "calibrate", "capture", "datasheet", "ranges", "run", "sil-header", "tune",
        "vectors",
    ]  # fmt: skip


@pytest.mark.parametrize("command", _overlay_commands())
@pytest.mark.parametrize(
    "text, words",
    [
        (
            "[firmware]\nbandwidth_hz = 1e9\n",
            "bandwidth_hz = 1000000000.0: must be a number in 10..4000",
        ),
        ('[firmware]\nbandwidth_hz = "fast"\n', "got a string"),
        ('[firmware]\nrdc = "observr"\n', "did you mean"),
        ("[run]\nduration_s = true\n", "run.duration_s = true: must be"),
    ],
    ids=["out-of-range", "wrong-type", "bad-choice", "bool"],
)
def test_overlay_bad_value_names_the_file(tmp_path, capsys, command, text, words):
    ov = tmp_path / "cal.toml"
    ov.write_text(text)
    extra = {"bode": ["--response", "tracking"], "tune": ["--phase-margin", "45"]}.get(command, [])
    if command == "capture":
        src = tmp_path / "ok.csv"
        write_capture(src, example_capture(n_isr=400))
        extra = [str(src)]
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    argv = [command, *extra, "--overlay", str(ov)]
    err = _refused(capsys, argv, out, words, f"(in the overlay {ov})")
    assert err.count("\n") == 1, err


# ---- a C ISR's outputs ---------------------------------------------------------------

OUT_OF_RANGE = """#include "rdc_sil.h"
size_t rdc_sil_state_size(void) { return 8; }
void rdc_sil_reset(void *s) { (void)s; }
void rdc_sil_isr(void *s, const rdc_sil_in *in, rdc_sil_out *out)
{
    (void)s;
    out->i_cmd = in->isr_count >= 5 ? INT32_MIN : 0;
    out->faults = -1;
}
"""


def test_c_isr_i_cmd_out_of_q15_is_an_output_fault(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RDC_SIL_CACHE", str(tmp_path / "sil-cache"))
    src = tmp_path / "fw.c"
    src.write_text(OUT_OF_RANGE)
    out = tmp_path / "run"
    argv = ["run", "--set", "run.duration_s=0.002", "--firmware-c", str(src), "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "0xffffffff, 0xffffffff" in text and "0x-1" not in text
    n = round(0.002 * 16000)  # the default run.isr_hz
    assert f"i_cmd outside Q15 -32768..32767 in {n - 5} ISRs from ISR 5" in text
    fw = json.loads((out / "summary.json").read_text())["firmware_c"]
    assert fw["i_cmd_out_of_range"] == n - 5
    assert fw["first_i_cmd_out_of_range_isr"] == 5
    assert fw["faults"] == -1 and fw["faults_any"] == -1
