"""``rdc-emu datasheet``: each measurement against what the loop's gains and closed forms say,
the AD2S1210 column against its formulas, and the command's files (short runs: QUICK)."""

import json
import math

import control
import numpy as np
import pytest

from rdc import config
from rdc import scenario as scn
from rdc.analysis import ad2s1210, ds_accuracy, ds_common, ds_ka, ds_noise, ds_rate, ds_steps
from rdc.analysis import datasheet as ds
from rdc.analysis.datasheet_report import fmt
from rdc.cli import datasheet as datasheet_cli
from rdc.cli import main
from rdc.cli.parser import parse_args

PLAN = ds_common.QUICK
TRAD = ["firmware.rdc=traditional"]


def _measure(overrides, jobs, figures, plan=PLAN):
    base = ds_common.converter_scenario(scn.load(None, overrides))
    loop = ds_common.loop_of(base)
    res = ds_common.run_batch(jobs(base, loop, plan), processes=1)
    out = figures(base, loop, plan, res)
    return base, loop, (out[0] if isinstance(out, tuple) else out)


@pytest.mark.parametrize(
    "overrides, bound",
    [
        (TRAD, 0.03),
        ([*TRAD, "firmware.bandwidth_hz=300"], 0.03),
        # four samples per ISR: the reference is the true angle at the correlation's centroid
        # (against the first sample the lag would grow with the speed: no steady lag)
        ([*TRAD, "adc.samples_per_isr=4"], 0.03),
        # a 20 arcmin 1st-harmonic error: the worst-case bound grows with it
        ([*TRAD, "resolver.offset_sin_v=0.02"], 0.25),
    ],
)
def test_ka_equals_ki_within_the_derived_error(overrides, bound):
    """Type II: Ka = a / steady lag equals the quantised K_I within the measurement's derived
    error (l1 norm of the loop's impulse response x the largest error of the measured angle,
    over the lag); the bound itself is tight enough to mean something."""
    _, loop, figs = _measure(overrides, ds_ka.ka_jobs, ds_ka.ka_figures)
    ka = figs["ka_per_s2"]
    assert ka["implied"] == loop.ki
    assert 0 < ka["bound_rel"] < bound
    assert abs(ka["value"] / loop.ki - 1) <= ka["bound_rel"]
    assert figs["jerk_per_s3"]["value"] is None
    a5 = figs["max_accel_rps2_5deg"]["value"]
    assert a5 == pytest.approx(ka["value"] * math.radians(5) / (2 * math.pi), rel=1e-12)


def test_type3_has_no_ka_and_its_jerk_constant_is_kii():
    """The observer with K_IIRD: Ka is None (the lag decays to zero) and the jerk error
    constant a / integral(lag) equals K_IIRD within its derived error."""
    _, loop, figs = _measure([], ds_ka.ka_jobs, ds_ka.ka_figures)
    assert loop.type3
    assert figs["ka_per_s2"]["value"] is None
    assert "type III" in figs["ka_per_s2"]["conditions"]
    j = figs["jerk_per_s3"]
    assert 0 < j["bound_rel"] < 0.5
    assert abs(j["value"] / loop.kii - 1) <= j["bound_rel"]


def _settle_closed_form(loop, step_deg, band_rad):
    """The implemented loop's step response (H(z) from params.tracking_loop), settling time
    [s] into ``band_rad`` of its final value, computed here independently of the run."""
    n = int(loop.settle_s * loop.isr_hz * 8)
    y = loop.step(n, math.radians(step_deg))
    out = np.flatnonzero(np.abs(y - math.radians(step_deg)) > band_rad)
    return (out[-1] + 1) / loop.isr_hz


@pytest.mark.parametrize("overrides", [[], TRAD, [*TRAD, "firmware.bandwidth_hz=250"]])
def test_small_step_settling_matches_the_closed_form(overrides):
    """The 1 deg step at rest settles (both bands) when the loop's closed-form step response
    does, within one ISR (the measured step is the quantised angle, not exactly 1 deg)."""
    _, loop, figs = _measure(overrides, ds_steps.settling_jobs, ds_steps.settling_figures)
    got = figs["settling_1deg_ms"]["value"]
    for name, band in zip(ds_steps.BAND_KEYS, ds_steps.BANDS, strict=True):
        want = _settle_closed_form(loop, 1.0, band) * 1e3
        assert got[name] == pytest.approx(want, abs=1e3 / loop.isr_hz), name
    # With the atan2 detector the 179 deg step is linear too.
    big = figs["settling_179_ms"]
    assert big["value"]["1_lsb16"] == pytest.approx(big["closed_form"]["1_lsb16"], abs=0.07)


def test_settling_is_none_when_noise_exceeds_the_band():
    _, _, figs = _measure(
        ["resolver.noise_v_rms=0.002"], ds_steps.settling_jobs, ds_steps.settling_figures
    )
    v = figs["settling_1deg_ms"]["value"]
    assert v["1_lsb16"] is None and v["0.1_deg"] is not None
    assert "noise" in figs["settling_1deg_ms"]["conditions"]


def _rate(overrides, plan=PLAN):
    base = ds_common.converter_scenario(scn.load(None, overrides))
    loop = ds_common.loop_of(base)
    first = ds_common.run_batch(ds_rate.rate_jobs(base, loop, plan), processes=1)
    lo, hi, fail, trials = ds_rate.bisect_rate(
        base, loop, plan, first[("rate", loop.isr_hz / 2)], processes=1
    )
    return loop, ds_rate.rate_figure(base, loop, plan, lo, hi, fail, trials)["max_tracking_rps"]


@pytest.mark.parametrize("overrides", [[], TRAD])
def test_max_tracking_rate_is_the_velocity_clamp(overrides):
    """With the default limits the velocity register's clamp binds: a quarter electrical turn
    per ISR (isr_hz / 4), below the atan2 detector's and the sampling's half turn; the
    bisection brackets it to its tolerance."""
    loop, fig = _rate(overrides)
    tol = PLAN.rate_tol * loop.isr_hz / 2
    assert loop.vel_limit_rps == loop.isr_hz / 4 == fig["limit_rps"]
    assert loop.vel_limit_rps - tol <= fig["value"] <= loop.vel_limit_rps
    assert "velocity register's clamp binds" in fig["conditions"]


def test_max_tracking_rate_follows_the_isr_rate():
    loop, fig = _rate(["run.isr_hz=8000", "resolver.excitation_hz=4000"])
    assert fig["value"] == pytest.approx(2000.0, abs=PLAN.rate_tol * 4000)


def test_accuracy_harmonics_of_offset_and_imbalance():
    """A SIN offset o gives a 1st-harmonic error o / R (R the signal amplitude), an amplitude
    imbalance x a 2nd-harmonic error x / 2 (to first order; the ADC quantum of a 12-bit
    converter is far below both).  One sample per carrier period (excitation = ISR rate):
    with the default peak-and-trough sampling the offset would alternate in sign and cancel."""
    r = 7.0 * 0.5
    o, x = 0.035, 0.02
    ov = [f"resolver.offset_sin_v={o}", f"resolver.amplitude_imbalance={x}"]
    ov.append("resolver.excitation_hz=16000")
    _, _, figs = _measure(ov, ds_accuracy.accuracy_jobs, ds_accuracy.accuracy_figures)
    h1 = figs["accuracy_h1_arcmin"]["value"]
    h2 = figs["accuracy_h2_arcmin"]["value"]
    assert h1 == pytest.approx(o / r * config.ARCMIN_PER_RAD, rel=0.03)
    assert h2 == pytest.approx(x / 2 * config.ARCMIN_PER_RAD, rel=0.03)
    assert figs["accuracy_arcmin"]["value"] >= max(h1, h2)


@pytest.mark.parametrize("bits", sorted(ad2s1210.TABLE_29))
def test_ad2s1210_column_equals_its_formulas(bits):
    """Published values from the tables; analytic ones from Ka/s^2 (1 + s t1)/(1 + s t2),
    recomputed here with python-control."""
    t1, t2, ka = ad2s1210.TABLE_29[bits]
    figs = ad2s1210.figures(bits)
    assert set(figs) >= set(ds.KEYS)
    assert figs["ka_per_s2"]["value"] == ka
    a5 = figs["max_accel_rps2_5deg"]
    assert a5["analytic"] == pytest.approx(ka * 5 / 360, rel=1e-12)
    if bits == 12:  # the data sheet's worked example, equation (20)
        assert a5["published"] == 90300.0
        assert a5["analytic"] == pytest.approx(90300.0, rel=1e-3)
    assert figs["max_tracking_rps"]["value"] == ad2s1210.TRACKING_RPS[bits]
    lsb = figs["velocity_lsb_rpm"]["value"]
    assert lsb == pytest.approx(2 * ad2s1210.TRACKING_RPS[bits] / 2**bits * 60, rel=1e-12)
    s = control.tf([1.0, 0.0], [1.0])
    h = control.feedback(ka / s**2 * (1 + s * t1) / (1 + s * t2), 1)
    f3 = control.bandwidth(h) / (2 * math.pi)
    assert figs["bandwidth_hz"]["value"] == pytest.approx(f3, rel=1e-3)
    w = np.geomspace(0.01, 100, 20001) * math.sqrt(ka)
    peak = 20 * np.log10(np.max(np.abs(h(1j * w))))
    assert figs["peaking_db"]["value"] == pytest.approx(peak, abs=1e-3)
    lsb_deg = 360 / 65536
    for name, band in (("1_lsb16", lsb_deg), ("0.1_deg", 0.1)):
        # a fine grid over 3x the settling time (step_info's own grid is coarse)
        t = np.linspace(0.0, 3e-3 * figs["settling_1deg_ms"]["value"]["1_lsb16"], 30001)
        info = control.step_info(h, T=t, SettlingTimeThreshold=band)
        want = info["SettlingTime"] * 1e3
        assert figs["settling_1deg_ms"]["value"][name] == pytest.approx(want, rel=2e-3), name
    assert figs["settling_179_ms"]["value"] is None


def test_sample_delay_is_the_correlation_centroid():
    """Four samples over half a carrier period from its zero crossing: the squared reference
    weights 0, 1/2, 1, 1/2 put the centroid half an ISR period after the first sample."""
    base = ds_common.converter_scenario(scn.load(None, ["adc.samples_per_isr=4"]))
    loop = ds_common.loop_of(base)
    assert loop.sample_delay_s == pytest.approx(0.5 / 16000, rel=1e-3)
    assert ds_common.loop_of(ds_common.converter_scenario(scn.load(None))).sample_delay_s == 0.0


def test_resolution_for_adc_bits():
    assert [ad2s1210.resolution_for(b) for b in (8, 10, 11, 12, 13, 14, 16)] == [
        10, 10, 12, 12, 14, 14, 16
    ]  # fmt: skip


def test_matched_scenario_has_the_same_ka_and_zero():
    base = ds_common.converter_scenario(scn.load(None))
    loop = ds_common.loop_of(ds.matched_scenario(base, 12))
    t1, _, ka = ad2s1210.TABLE_29[12]
    assert (loop.kii, loop.ki) == (0.0, pytest.approx(ka, rel=1e-6))
    assert loop.kp / loop.ki == pytest.approx(t1, rel=1e-6)


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["run.duration_s=1"], "run.duration_s"),
        (["motion.kind=constant"], "motion"),
        (["command.kind=velocity_ramp"], "command.kind"),
        (["disturbance.amplitude_nm=0.1"], "disturbance.amplitude_nm"),
        (["resolver.fault=cos_open"], "resolver.fault"),
        (["firmware.pole_pairs=2"], "firmware.pole_pairs"),
    ],
)
def test_ignored_or_meaningless_settings_are_refused(overrides, key, tmp_path, capsys):
    argv = ["datasheet", "--out", str(tmp_path / "d")] + [f"--set={o}" for o in overrides]
    assert main(argv) == 2
    assert key in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_unknown_part_is_refused(tmp_path, capsys):
    assert main(["datasheet", "--compare", "ad2s1200", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert "--compare" in err and "ad2s1210" in err
    assert main(["datasheet", "--match", "x", "--out", str(tmp_path / "d")]) == 2


def test_command_writes_the_sheet(tmp_path, capsys):
    """--match (implies the compare column): the files, the figure keys with value and
    conditions in each column, the table on stdout."""
    out = tmp_path / "sheet"
    args = parse_args(["datasheet", "--out", str(out), "--match", "ad2s1210"])
    rc = datasheet_cli.run(args, plan=PLAN, processes=2)
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert {"datasheet.md", "datasheet.json", ".rdc-emu"} <= names
    assert {"accuracy.png", "ramp.png", "steps.png", "bandwidth.png"} <= names
    obj = json.loads((out / "datasheet.json").read_text())
    required = {
        "resolution_bits", "accuracy_arcmin", "ka_per_s2", "max_accel_rps2_5deg",
        "max_tracking_rps", "settling_179_ms", "settling_1deg_ms", "bandwidth_hz",
        "velocity_noise_rpm_rms",
    }  # fmt: skip
    columns = [obj["figures"], obj["compare"]["ad2s1210"], obj["match"]["ad2s1210"]["figures"]]
    for figs in columns:
        assert required <= set(figs)
        for fig in figs.values():
            assert {"value", "conditions"} <= set(fig) and fig["conditions"]
    assert obj["figures"]["ka_per_s2"]["value"] is None  # the default observer: type III
    matched = obj["match"]["ad2s1210"]["figures"]["ka_per_s2"]
    assert abs(matched["value"] / 6.5e6 - 1) <= matched["bound_rel"]
    md = (out / "datasheet.md").read_text()
    printed = capsys.readouterr().out
    assert "| Max tracking rate |" in md and "| Max tracking rate |" in printed
    assert md.count("\n| ") == len(ds.ROWS) + 1


def test_noise_gives_a_spread_over_seeds():
    plan = ds_common.Plan(turn_s=0.1, seeds=3, window_s=0.02)
    ov = ["resolver.noise_v_rms=0.01"]
    _, _, figs = _measure(ov, ds_noise.noise_jobs, ds_noise.noise_figures, plan)
    fig = figs["velocity_noise_rpm_rms"]
    assert fig["value"]["standstill"] > 0 and "spread over 3 seeds" in fig["conditions"]
    assert "6 runs" in fig["conditions"]


def test_table_format():
    assert (
        fmt(None) == "n/a" and fmt(90278.0) == "90,280" and fmt({"a": 1.0, "b": 2.5}) == "1 / 2.5"
    )
    assert fmt(6.5e6) == "6,500,000" and fmt(3.2e8) == "3.200e+08" and fmt(32) == "32"


def test_match_that_the_firmware_cannot_realise_is_refused(tmp_path, capsys):
    """The 10-bit loop (K_P = 15840 1/s) needs K_P T < 2: not at a 4 kHz ISR; exit 2 naming
    --match before anything is measured."""
    argv = ["datasheet", "--match", "ad2s1210", "--out", str(tmp_path / "d")]
    argv += ["--set", "adc.bits=10", "--set", "run.isr_hz=4000"]
    argv += ["--set", "resolver.excitation_hz=2000", "--set", "firmware.bandwidth_hz=200"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--match" in err and "firmware.kp" in err
    assert not (tmp_path / "d").exists()
