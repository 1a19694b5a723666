"""rdc.analysis.calibrate / ``rdc-emu calibrate`` and ``--overlay``: the ellipse fit recovers known
envelope offsets, imbalance, quadrature and carrier phase within bounds derived from the
noise and the ADC resolution, and the compensated run's 2nd-harmonic angle error falls by
at least 10x (20x without noise)."""

import json
import math
import tomllib

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rdc import scenario as scn
from rdc.analysis.calibrate import (
    estimate,
    measure,
    motion_overrides,
    neutral_overrides,
)
from rdc.analysis.signals import angle_error_stats
from rdc.cli import main
from rdc.config import CAL_SETTLE_S as SETTLE_S


def _scenario(over):
    base = scn.loads("", over)
    return scn.loads("", [*over, *motion_overrides(base), *neutral_overrides()])


def _bounds(sc, n_points):
    """1-sigma scatter of one demodulated value (fraction of ADC full scale): the noise
    through the demodulator (rectify: one sample; correlate over N samples: the 2/N-scaled
    sum, variance 2/N of a sample's) and the ADC's quantisation (LSB^2/12, LSB = 2/2^bits
    of full scale, the same way).  A centre fitted to n points of a full turn scatters by
    sigma sqrt(2/n); the deterministic part of the quantisation (its correlation with the
    angle) biases a fitted offset by at most half an LSB.  Allowed: 6 sigma plus that."""
    n_s = sc["adc"]["samples_per_isr"]
    fs = sc["adc"]["full_scale_v"]
    lsb = 2.0 / 2 ** sc["adc"]["bits"]
    k = 1.0 if n_s == 1 else 2.0 / n_s
    sigma = math.sqrt(k * ((sc["resolver"]["noise_v_rms"] / fs) ** 2 + lsb * lsb / 12))
    return 6 * sigma * math.sqrt(2.0 / n_points) + lsb / 2


@settings(deadline=None, max_examples=8)
@given(
    e_s=st.floats(-0.03, 0.03),
    e_c=st.floats(-0.03, 0.03),
    imbalance=st.floats(0.02, 0.08) | st.floats(-0.08, -0.02),
    quad=st.floats(2.0, 8.0) | st.floats(-8.0, -2.0),
    phase=st.floats(-30.0, 30.0),
    noise=st.sampled_from([0.0, 0.003, 0.01]),
    n_samp=st.sampled_from([1, 4]),
)
def test_calibration_recovers_known_imperfections(e_s, e_c, imbalance, quad, phase, noise, n_samp):
    over = [
        f"resolver.envelope_offset_sin={e_s!r}",
        f"resolver.envelope_offset_cos={e_c!r}",
        f"resolver.amplitude_imbalance={imbalance!r}",
        f"resolver.quadrature_deg={quad!r}",
        f"resolver.phase_shift_deg={phase!r}",
        f"resolver.noise_v_rms={noise!r}",
        f"adc.samples_per_isr={n_samp}",
    ]
    sc = _scenario(over)
    fit, settings_, data = estimate(sc)
    rs = sc["resolver"]
    amp = rs["ratio"] * rs["excitation_v"] / sc["adc"]["full_scale_v"]
    demod = math.cos(math.radians(phase))  # the envelope seen through the phase error
    tol = _bounds(sc, fit["points"])
    a = amp * demod
    assert abs(fit["offset_sin"] - e_s * a) <= tol
    assert abs(fit["offset_cos"] - e_c * a) <= tol
    # relative errors of the amplitudes and the angle: the same scatter over the radius
    rel = 2 * tol / (a * (1 - abs(imbalance)))
    assert abs(fit["gain_cos"] * (1 + imbalance) - 1) <= rel
    assert abs(math.radians(fit["quadrature_deg"] - quad)) <= rel
    if n_samp > 1:
        # the phase regression: the same relative scatter (over 2 n N raw samples)
        assert abs(math.radians(fit["carrier_phase_deg"] - phase)) <= rel
    else:
        assert "carrier_phase_deg" not in fit  # one carrier phase per ISR: not observable
    # the compensated run: the 2nd electrical harmonic of the angle error falls
    pp = rs["pole_pairs"]
    before = angle_error_stats(data[1], pp, SETTLE_S)
    applied = scn.loads(
        "", [*over, *motion_overrides(sc)] + [("firmware", k, v) for k, v in settings_.items()]
    )
    after = angle_error_stats(measure(applied)[1], pp, SETTLE_S)
    factor = 10.0 if noise else 20.0
    assert after["h2_arcmin"] * factor <= before["h2_arcmin"], (before, after)
    # the 1st harmonic (offsets) falls too, down to the scatter of a harmonic fitted to n
    # angles of noise sigma / a each (6 sigma sqrt(2/n), plus the quantisation's half LSB)
    floor = (_bounds(sc, fit["points"]) / a) * 180 / math.pi * 60
    assert after["h1_arcmin"] <= before["h1_arcmin"] / factor + floor, (before, after)


def test_calibrate_command_apply_and_overlay(tmp_path, capsys):
    """``calibrate --apply`` writes calibration.toml/.json/.png; ``run --overlay`` applies
    the toml (later overlays win, ``--set`` over all)."""
    out = tmp_path / "cal"
    imperfect = ["--set", "resolver.quadrature_deg=5", "--set", "resolver.envelope_offset_cos=0.02"]
    assert main(["calibrate", *imperfect, "--apply", "--out", str(out)]) == 0
    toml = tomllib.loads((out / "calibration.toml").read_text())["firmware"]
    assert abs(toml["comp_quadrature_deg"] - 5) < 0.05
    rep = json.loads((out / "calibration.json").read_text())
    assert rep["angle_error_after"]["h2_arcmin"] * 20 < rep["angle_error_before"]["h2_arcmin"]
    assert (out / "calibration.png").stat().st_size > 0
    other = tmp_path / "o.toml"
    other.write_text("[firmware]\ncomp_gain_cos = 1.5\ncomp_offset_sin = 0.1\n")
    paths = [out / "calibration.toml", other]
    sc = scn.load(None, ["firmware.comp_offset_sin=0.2"], overlays=paths)
    assert sc["firmware"]["comp_quadrature_deg"] == toml["comp_quadrature_deg"]
    assert sc["firmware"]["comp_gain_cos"] == 1.5  # the later overlay wins
    assert sc["firmware"]["comp_offset_sin"] == 0.2  # --set wins over every overlay
    bad = tmp_path / "bad.toml"
    bad.write_text("[firmware]\ncomp_gain_cos = 9\n")
    run_out = tmp_path / "run"
    assert main(["run", "--overlay", str(bad), "--out", str(run_out)]) == 2
    assert "firmware.comp_gain_cos = 9" in capsys.readouterr().err
    assert not run_out.exists()
    assert main(["run", "--overlay", str(tmp_path / "missing.toml"), "--out", str(run_out)]) == 2


def test_calibrate_from_a_capture(tmp_path):
    """``calibrate --capture``: the example capture with a quadrature error written into
    it is calibrated from the file alone (excitation channel for the carrier origin)."""
    from rdc.analysis.capture_io import example_capture, write_capture

    cap = example_capture(n_isr=3200)
    q = math.radians(4.0)
    theta = np.unwrap(cap["angle"])
    car = cap["excitation"] / 7.0
    cap["cos"] = 0.5 * 7.0 * car * np.cos(theta + q)
    path = tmp_path / "q.npz"
    write_capture(path, cap)
    out = tmp_path / "cal"
    assert main(["calibrate", "--capture", str(path), "--apply", "--out", str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    assert abs(rep["firmware"]["comp_quadrature_deg"] - 4.0) < 0.02
    assert rep["angle_error_after"]["h2_arcmin"] * 20 < rep["angle_error_before"]["h2_arcmin"]


# ---- found in review: carrier phase after dropped rows, circular mean, clipped data


def test_carrier_phase_counts_the_rows_left_out():
    """isr/excitation = 2 and an odd number of settle rows left out: the estimate must not
    turn by 180 deg (it did: carrier_phase counted rows from the first kept one)."""
    from rdc import scenario as scn
    from rdc.analysis.calibrate import estimate, motion_overrides, neutral_overrides

    over = [
        "adc.samples_per_isr=4",
        "resolver.phase_shift_deg=30",
        "run.isr_hz=17550",
        "resolver.excitation_hz=8775",
        "resolver.quadrature_deg=3",
    ]
    base = scn.load(None, over)
    sc = scn.load(None, [*over, *motion_overrides(base), *neutral_overrides()])
    fit, settings, _ = estimate(sc)
    assert abs(settings["carrier_phase_deg"] - 30.0) < 1.0, settings


def test_angle_error_mean_is_circular():
    """A reference half an electrical turn from the resolver's zero: the error is a
    constant near +-pi plus ripple, not split across the wrap."""

    t = np.linspace(0, 1, 4000)
    theta = 2 * np.pi * t
    ripple = 1e-4 * np.sin(2 * theta)
    tr = {"t": t, "theta": theta, "p_est": theta + np.pi + ripple}
    s = angle_error_stats(tr, 1)
    assert s["rms_arcmin"] < 1.0 and abs(s["h2_arcmin"] - 1e-4 * 60 * 180 / np.pi) < 0.01


def test_clipped_envelopes_are_refused(tmp_path, capsys):
    from rdc.cli import main

    args = [
        "calibrate",
        "--set",
        "resolver.quadrature_deg=45",
        "--set",
        "resolver.amplitude_imbalance=0.5",
        "--set",
        "resolver.envelope_offset_cos=0.3",
        "--out",
        str(tmp_path / "c"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "clipped" in err and "at a rail" in err
    assert not (tmp_path / "c").exists()
