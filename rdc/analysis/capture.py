"""``rdc-emu capture``: run the firmware on a capture of a resolver's SIN and COS signals.

A capture holds the SIN and COS outputs [V] over time [s], optionally the excitation [V]
and a reference angle (encoder: mechanical angle [rad]).  Formats (by file extension):

* CSV: a header row names the columns (default names ``t``, ``sin``, ``cos``,
  ``excitation``, ``angle``; ``--map sin=NAME,...`` renames);
* NumPy ``.npz``: arrays of those names;
* MDF4 ``.mf4``: channels of those names (``rdc.io.mdf_capture``; time: ``sin``'s master);
* WAV (PCM 8/16/24/32 bit): 2-4 channels in the order sin, cos, excitation, angle; time
  from the sample rate; the signals are the normalised samples (-1..1) times ``--scale``,
  the angle channel is ``pi`` times the normalised sample (a wrapped angle).

``--scale V_PER_UNIT`` multiplies the SIN, COS and excitation values (CSV, NPZ, MF4, WAV).

The firmware's ADC samples are taken at its sample instants ``t_origin + k T + t_j``
(``params.sample_offset``) by linear interpolation between capture samples (a capture
sample at exactly an instant is taken as it is; a capture with fewer than 8 samples per
carrier period is refused unless it holds every instant exactly), converted by the scenario's ADC
(``rdc.sim.adc.adc_code``) and run through the firmware-only runner (open loop: zero current
feedback and velocity command).  ``t_origin``: the first instant at which the excitation
channel's fitted carrier (at ``resolver.excitation_hz``) has phase 0, as the firmware's
reference assumes; without an excitation channel the capture's time origin is taken as
the carrier's zero phase (``firmware.carrier_phase_deg`` then calibrates the shift) and
``t_origin`` is the first whole carrier period at which every sample of ISR 0 is inside
the capture.
"""

import io
import math
import os
import wave

import numpy as np
from numba import njit

from firmware_model.params import sample_offset
from firmware_model.runner import run_firmware
from rdc.io.mdf_capture import read_mdf_columns, write_mdf_capture
from rdc.scenario import ScenarioError
from rdc.sim.adc import adc_code

COLUMNS = ("t", "sin", "cos", "excitation", "angle")
REQUIRED = ("t", "sin", "cos")
WAV_CHANNELS = ("sin", "cos", "excitation", "angle")
# A capture time within INSTANT_TOLERANCE ISR periods of a firmware sample instant is that
# instant (float rounding of how the times were written: ~1e-16 relative).
INSTANT_TOLERANCE = 1e-9
MIN_SAMPLES_PER_CARRIER = 8


def _bad(path, reason):
    return ScenarioError("capture", str(path), "a valid capture", reason)


class Capture(dict):
    """The columns of a capture (``t``, ``sin``, ``cos``, ...) and the file they came from
    (``path``), so that later checks name it."""

    def __init__(self, columns, path="capture"):
        super().__init__(columns)
        self.path = path


def _path(cap):
    return getattr(cap, "path", "capture")


def parse_map(text):
    """``"sin=A,cos=B"`` -> ``{"sin": "A", "cos": "B"}`` (capture column -> file name)."""
    out = {}
    for item in filter(None, (text or "").split(",")):
        name, sep, col = item.partition("=")
        name = name.strip()
        if not sep or name not in COLUMNS or not col.strip():
            raise ScenarioError(
                "--map", text, f"NAME=COLUMN pairs, NAME one of {', '.join(COLUMNS)}"
            )
        out[name] = col.strip()
    return out


def _read_csv(path):
    # utf-8-sig: a byte-order mark (spreadsheet and scope exports) is not part of the name
    with open(path, encoding="utf-8-sig") as f:
        header = [h.strip() for h in f.readline().strip().split(",")]
        body = f.read()
    if not body.strip():
        raise _bad(path, "has a header but no data rows")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2)
    except ValueError as e:
        raise _bad(path, f"has a row that is not numbers ({e})") from None
    if data.shape[1] != len(header):
        raise _bad(path, f"has {data.shape[1]} columns but a header of {len(header)} names")
    return {h: data[:, i] for i, h in enumerate(header)}


def _read_wav(path, scale):
    with wave.open(str(path), "rb") as w:
        nch, width, rate, n = w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()
        raw = w.readframes(n)
    if not 2 <= nch <= 4:
        raise _bad(path, f"has {nch} channels; a WAV capture has 2-4 (sin, cos, excitation, angle)")
    if width == 3:
        b = np.frombuffer(raw, np.uint8).reshape(-1, 3)
        x = (
            b[:, 0].astype(np.int32)
            | b[:, 1].astype(np.int32) << 8
            | b[:, 2].astype(np.int32) << 16
        )
        x = np.where(x >= 2**23, x - 2**24, x) / 2.0**23
    elif width == 1:
        x = (np.frombuffer(raw, np.uint8).astype(float) - 128.0) / 128.0
    else:
        x = np.frombuffer(raw, {2: "<i2", 4: "<i4"}[width]).astype(float) / 2.0 ** (8 * width - 1)
    x = x.reshape(-1, nch)
    out = {"t": np.arange(x.shape[0]) / float(rate)}
    for i, name in enumerate(WAV_CHANNELS[:nch]):
        out[name] = x[:, i] * (math.pi if name == "angle" else 1.0)
    return out, True


def read_capture(path, mapping=None, scale=1.0):
    """The capture's columns as float64 arrays: ``t``, ``sin``, ``cos`` and, when present,
    ``excitation``, ``angle``.  ScenarioError ``capture`` naming the problem: unknown
    format, missing column, different lengths, NaN or infinite values, time not strictly
    increasing, fewer than 2 samples."""
    mapping = dict(mapping or {})
    if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0):
        raise ScenarioError("--scale", scale, "a finite number > 0 [V per unit]")
    ext = os.path.splitext(str(path))[1].lower()
    if not os.path.isfile(path):
        raise _bad(path, "is not a readable file")
    try:
        if ext == ".csv":
            cols, scaled = _read_csv(path), False
        elif ext == ".npz":
            with np.load(path) as z:
                cols, scaled = {k: np.asarray(z[k], float).ravel() for k in z.files}, False
        elif ext == ".mf4":
            cols, scaled = read_mdf_columns(path, mapping), False
        elif ext == ".wav":
            cols, scaled = _read_wav(path, scale)
            mapping = {}
        else:
            raise _bad(path, "has an unknown format; use .csv, .npz, .mf4 or .wav")
    except (OSError, EOFError, wave.Error, KeyError) as e:
        raise _bad(path, f"cannot be read ({e})") from None
    out = {}
    for name in COLUMNS:
        col = mapping.get(name, name)
        if col in cols:
            out[name] = np.asarray(cols[col], float)
        elif name in REQUIRED:
            have = ", ".join(sorted(cols)) or "none"
            raise _bad(path, f"has no column {col!r} ({name}); columns: {have} (see --map)")
    n = out["t"].size
    for name, a in out.items():
        if a.size != n:
            raise _bad(path, f"column {name} has {a.size} values, t has {n}")
        if not np.all(np.isfinite(a)):
            i = int(np.nonzero(~np.isfinite(a))[0][0])
            raise _bad(path, f"column {name} has a NaN or infinite value at row {i}")
    if n < 2:
        raise _bad(path, f"has {n} samples; at least 2 are needed")
    dt = np.diff(out["t"])
    if not np.all(dt > 0):
        i = int(np.nonzero(dt <= 0)[0][0])
        raise _bad(path, f"time is not strictly increasing at row {i + 1}")
    for name in ("sin", "cos", "excitation"):
        if name in out and (scale != 1.0 or scaled):
            out[name] = out[name] * scale
    return Capture(out, path=str(path))


def sample_offsets(cfg):
    """The N sample instants within the ISR period [s] (``params.sample_offset``)."""
    T = 1.0 / cfg.isr_hz
    n = cfg.samples_per_isr
    return np.array([sample_offset(cfg.sample_time_us * 1e-6, j, n, T) for j in range(n)])


def sample_instants(cfg, n_isr, t_origin=0.0):
    """The firmware's sample instants [s], shape (n_isr, N): ``t_origin + k T + t_j``."""
    T = 1.0 / cfg.isr_hz
    k = np.arange(n_isr, dtype=float)[:, None]
    return t_origin + k * T + sample_offsets(cfg)[None, :]


def carrier_origin(cap, cfg):
    """``t_origin`` (module docstring) for the capture ``cap``."""
    t = cap["t"]
    period = round(cfg.isr_hz / cfg.excitation_hz) / cfg.isr_hz
    offs = sample_offsets(cfg)
    if "excitation" not in cap:
        # the first whole carrier period at or after the first sample (to rounding)
        return math.ceil((t[0] - offs.min()) / period - INSTANT_TOLERANCE) * period
    w = 2 * math.pi * cfg.excitation_hz
    tr = t - t[0]
    x = np.column_stack([np.sin(w * tr), np.cos(w * tr), np.ones_like(tr)])
    (a, b, _), *_ = np.linalg.lstsq(x, cap["excitation"], rcond=None)
    phi0 = math.atan2(b, a)  # excitation ~ sin(w (t - t0) + phi0)
    return t[0] + ((-phi0) % (2 * math.pi)) / w


def _instant_tolerance(cfg):
    """Capture times within this of a firmware sample instant are that instant [s]: the
    same instant written as ``k/f + t0`` or ``(k T + t0)`` differs in the last bits."""
    return INSTANT_TOLERANCE / cfg.isr_hz


def _holds_instants(t, ti, tol):
    """True if every instant of ``ti`` is a capture time (within ``tol``)."""
    idx = np.clip(np.searchsorted(t, ti), 1, t.size - 1)
    near = np.minimum(np.abs(t[idx] - ti), np.abs(t[idx - 1] - ti))
    return bool(np.all(near <= tol))


def _check_rate(t, ti, cfg, path="capture"):
    """Refuse a capture with fewer than MIN_SAMPLES_PER_CARRIER samples per carrier period
    (linear interpolation of the carrier would be meaningless), unless it holds every
    sample instant of the firmware (then nothing is interpolated).  Both comparisons allow
    float rounding: a capture at exactly 8 samples per period is accepted however its
    times were written."""
    rate = (t.size - 1) / (t[-1] - t[0])
    need = MIN_SAMPLES_PER_CARRIER * cfg.excitation_hz
    if rate < need * (1.0 - 1e-9) and not _holds_instants(t, ti, _instant_tolerance(cfg)):
        raise _bad(
            path,
            f"is sampled at {rate:.4g} S/s, fewer than {MIN_SAMPLES_PER_CARRIER} samples per "
            f"carrier period ({cfg.excitation_hz:g} Hz needs at least {need:.4g} S/s) and "
            "does not hold the firmware's sample instants",
        )


@njit(cache=True)
def _codes(v, bits, full_scale_v):
    out = np.empty(v.shape, np.int32)
    flat_v = v.ravel()
    flat = out.ravel()
    for i in range(flat_v.size):
        flat[i] = adc_code(flat_v[i], bits, full_scale_v)
    return out


def interpolate(t, y, ti, tol=0.0):
    """Linear interpolation of ``y(t)`` at ``ti`` (inside ``[t[0], t[-1]]``); an instant
    within ``tol`` of a capture time gives that sample exactly."""
    idx = np.clip(np.searchsorted(t, ti, side="right") - 1, 0, t.size - 2)
    t0, t1 = t[idx], t[idx + 1]
    y0, y1 = y[idx], y[idx + 1]
    frac = (ti - t0) / (t1 - t0)
    v = y0 + frac * (y1 - y0)
    v = np.where(np.abs(ti - t0) <= tol, y0, v)
    return np.where((frac == 1.0) | (np.abs(t1 - ti) <= tol), y1, v)


def firmware_inputs(cap, sc, compiled):
    """The firmware's ADC codes from a capture: ``(adc_sin, adc_cos, t_first, theta)`` with
    codes of shape (n_isr, N), the first sample instant of each ISR [s] and the reference
    angle there [rad, mechanical] (NaN without an angle column)."""
    cfg = compiled.config
    t = cap["t"]
    t_origin = carrier_origin(cap, cfg)
    offs = sample_offsets(cfg)
    T = 1.0 / cfg.isr_hz
    # (instants within the tolerance of the capture's end count as inside it)
    n_isr = int(math.floor((t[-1] + _instant_tolerance(cfg) - t_origin - offs.max()) / T)) + 1
    tol = _instant_tolerance(cfg)
    while n_isr > 0 and sample_instants(cfg, n_isr, t_origin)[-1].max() > t[-1] + tol:
        n_isr -= 1
    if n_isr < 1:
        raise _bad(
            _path(cap),
            f"is too short for one ISR: it spans {t[-1] - t[0]:.4g} s, one ISR's samples "
            f"need {T + offs.max():.4g} s from the carrier origin at {t_origin:.6g} s",
        )
    ti = sample_instants(cfg, n_isr, t_origin)
    _check_rate(t, ti, cfg, _path(cap))
    adc = sc["adc"]
    codes = [
        _codes(interpolate(t, cap[ch], ti, tol), adc["bits"], adc["full_scale_v"])
        for ch in ("sin", "cos")
    ]
    t_first = ti.min(axis=1)
    if "angle" in cap:
        theta = interpolate(t, np.unwrap(cap["angle"]), t_first)
    else:
        theta = np.full(n_isr, np.nan)
    return codes[0], codes[1], t_first, theta


def run_capture(cap, sc, compiled):
    """Run the firmware over a capture; ``(trace, regs)``: SI trace columns as
    ``rdc-emu run`` writes them (those without meaning open loop are 0, ``theta``/``omega``
    NaN without a reference angle) and every register after every ISR."""
    adc_sin, adc_cos, t_first, theta = firmware_inputs(cap, sc, compiled)
    n = t_first.size
    regs, _ = run_firmware(compiled, adc_sin, adc_cos, np.zeros(n), np.zeros(n))
    return trace_from_registers(regs, compiled, t_first, theta), regs


def trace_from_registers(regs, compiled, t, theta):
    """SI trace columns from a register trace (as the closed loop records them: ``p_est`` is
    the unwrapped mechanical estimate before each ISR, at its first sample instant)."""
    sc = compiled.scales
    n = regs.size
    pm = regs["p_mech"].astype(np.int64)
    # wrapped int32 differences (qmath.angle_diff), from the reset value 0
    steps = (np.diff(pm, prepend=0) + 2**31) % 2**32 - 2**31
    p_before = np.concatenate([[0], np.cumsum(steps)[:-1]]).astype(float)[:n]
    omega = np.gradient(theta, t) if n > 1 else np.full(n, np.nan)
    zero = np.zeros(n)
    return {
        "t": t,
        "theta": theta,
        "omega": omega,
        "alpha": zero,
        "td": zero,
        "iq": zero,
        "iq_cmd": regs["i_cmd"] * sc["cur_a"],
        "v_cmd": zero,
        "p_est": p_before * sc["angle_rad_mech"],
        "v_est": regs["v_o"] * sc["vel_rad_s"],
        "a_est": regs["a_o"] * sc["acc_rad_s2"],
        "td_est": regs["a_dist"] * sc["td_nm"],
        "err": regs["err"] * sc["angle_rad_elec"],
    }


def example_capture(n_isr=1600, rate_hz=1.0e6, speed_rpm=600.0):
    """A small synthetic capture (default scenario's resolver and carrier, constant speed):
    the columns of :func:`read_capture`."""
    t = np.arange(int(n_isr / 16000.0 * rate_hz)) / rate_hz
    w = 2 * math.pi * 8000.0
    theta = speed_rpm / 60.0 * 2 * math.pi * t
    amp = 0.5 * 7.0 * np.sin(w * t)
    return {
        "t": t,
        "sin": amp * np.sin(theta),
        "cos": amp * np.cos(theta),
        "excitation": 7.0 * np.sin(w * t),
        "angle": (theta + math.pi) % (2 * math.pi) - math.pi,
    }


def write_capture(path, cap, wav_full_scale_v=8.0):
    """Write a capture as CSV, NPZ, MF4 or WAV (16-bit PCM; signals divided by
    ``wav_full_scale_v``, the angle by pi; read it back with ``--scale wav_full_scale_v``)."""
    ext = os.path.splitext(str(path))[1].lower()
    names = [c for c in COLUMNS if c in cap]
    if ext == ".csv":
        data = np.column_stack([cap[c] for c in names])
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    elif ext == ".npz":
        np.savez(path, **{c: cap[c] for c in names})
    elif ext == ".mf4":
        write_mdf_capture(path, {c: cap[c] for c in names})
    elif ext == ".wav":
        chans = [c for c in WAV_CHANNELS if c in cap]
        x = np.column_stack(
            [cap[c] / (math.pi if c == "angle" else wav_full_scale_v) for c in chans]
        )
        pcm = np.clip(np.round(x * 32768), -32768, 32767).astype("<i2")
        rate = round(1.0 / (cap["t"][1] - cap["t"][0]))
        with wave.open(str(path), "wb") as w:
            w.setnchannels(len(chans))
            w.setsampwidth(2)
            w.setframerate(rate)
            w.writeframes(pcm.tobytes())
    else:
        raise ValueError(f"write_capture: unknown format {ext!r}")


def refuse_input_inside(path, out_dir):
    """The output set replaces ``out_dir`` whole: an input file inside it would be deleted
    (exit 2 before anything runs)."""
    d = os.path.realpath(out_dir)
    f = os.path.realpath(path)
    if f.startswith(d.rstrip(os.sep) + os.sep):
        raise ScenarioError(
            "--out",
            str(out_dir),
            f"a directory that does not hold the input {path} (the output replaces it whole)",
        )


def write_examples(out_dir, force=False):
    """``rdc-emu capture --write-example DIR``: ``example.csv``, ``example.npz`` and
    ``example.wav`` (read with ``--scale 8``) of :func:`example_capture`."""
    from rdc.io.output import check_out_dir, output_dir

    check_out_dir(out_dir, force)
    cap = example_capture()
    with output_dir(out_dir, "capture-examples", force) as tmp:
        for ext in ("csv", "npz", "wav"):
            write_capture(os.path.join(tmp, f"example.{ext}"), cap)
    print(f"rdc-emu capture -> {out_dir}/  example.csv, example.npz, example.wav (--scale 8)")
    print(f"  try: rdc-emu capture {out_dir}/example.csv --out out/capture")
    return 0


def capture_command(
    path, scenario, out_dir, mapping="", scale=1.0, overrides=(), force=False, write_example=None
):
    """``rdc-emu capture FILE [SCENARIO] --out DIR``: trace.npz, summary.json, plot.png."""
    from firmware_model.registers import STATE_NAMES
    from rdc import scenario as scn
    from rdc.analysis.calibrate import angle_error_stats, settle_s
    from rdc.io.output import check_out_dir, output_dir, write_json
    from rdc.io.plots import run_plot
    from rdc.scenario.firmware_map import compile_firmware

    if write_example is not None:
        return write_examples(write_example, force)
    if path is None:
        raise ScenarioError("capture", "", "a capture file (CSV, NPZ or WAV) or --write-example")
    sc = scn.load(scenario, overrides)
    cap = read_capture(path, parse_map(mapping), scale)
    check_out_dir(out_dir, force)
    refuse_input_inside(path, out_dir)
    compiled = compile_firmware(sc)
    trace, regs = run_capture(cap, sc, compiled)
    pp = sc["resolver"]["pole_pairs"]
    stats = angle_error_stats(trace, pp, settle_s(trace)) if "angle" in cap else None
    summary = {
        "scenario": sc,
        "capture": {
            "file": str(path),
            "samples": int(cap["t"].size),
            "rate_hz": float((cap["t"].size - 1) / (cap["t"][-1] - cap["t"][0])),
            "columns": [c for c in COLUMNS if c in cap],
        },
        "gains": compiled.gains,
        "isr_count": int(regs.size),
        "angle_error": stats,
        "faults": int(regs["faults"][-1]),
    }
    with output_dir(out_dir, "capture", force) as tmp:
        arrays = dict(trace)
        for name in STATE_NAMES:
            arrays["reg_" + name] = regs[name]
        np.savez(os.path.join(tmp, "trace.npz"), **arrays)
        write_json(os.path.join(tmp, "summary.json"), summary)
        plot_trace = dict(trace)
        if "angle" not in cap:  # nothing to compare with: plot the estimates alone
            plot_trace["theta"] = trace["p_est"]
            plot_trace["omega"] = trace["v_est"]
        run_plot(
            plot_trace, f"capture {os.path.basename(str(path))}", os.path.join(tmp, "plot.png")
        )
    print(f"rdc-emu capture -> {out_dir}/  ({regs.size} ISRs from {cap['t'].size} samples)")
    if stats is not None:
        print(
            f"  angle error (elec): rms {stats['rms_arcmin']:.3g} arcmin, 1st harmonic "
            f"{stats['h1_arcmin']:.3g}, 2nd {stats['h2_arcmin']:.3g} arcmin"
        )
    return 0
