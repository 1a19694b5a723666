"""Tests of the closed loop (rdc.sim.driver, rdc.sim.timeline): settling, the float twin, the
timeline (sample instants, carrier calibration, command latency), the plant in the loop
(disturbance observer, two-mass resonance) and determinism.

Short runs (0.02-0.15 s simulated, 2 us of wall time per ISR) so the file takes a few
seconds.  Numbers quoted as "measured" are from the tree these tests were written on.

Angle-noise yardstick used below: the default resolver gives SIN/COS envelopes of
0.5 * 7 V = 3.5 V on a 12-bit ADC of +-5 V (1 LSB = 2.44 mV), i.e. 1434 LSB, so one ADC
LSB is 1/1434 = 7.0e-4 rad of electrical angle and the uniform quantisation error of
P_RES is ~ 7.0e-4 / sqrt(12) = 2.0e-4 rad rms per ISR; the 600 Hz tracking loop filters
that to ~ 7e-5 rad rms on P_RD.  At constant speed the error is a deterministic function
of the angle: its mean over one whole revolution is ~ 0.
"""

import math

import numpy as np
import pytest

from firmware_model.params import demod_reference
from firmware_model.registers import STATE_DTYPE
from rdc.io.summary import summarize
from rdc.scenario import ScenarioError, loads
from rdc.sim import timeline
from rdc.sim.driver import build, simulate
from rdc.sim.plant import resonance_hz

RPM = 30.0 / math.pi  # rad/s -> rpm
ISR_HZ = 16000.0
T = 1.0 / ISR_HZ  # default ISR period [s]
ANGLE_LSB_RAD = 1.0 / (0.5 * 7.0 / (10.0 / 4096))  # one ADC LSB as electrical angle [rad]


def _run(text="", overrides=(), reference=False, record_regs=True):
    return simulate(build(loads(text, overrides), reference=reference), record_regs=record_regs)


@pytest.fixture(scope="module")
def default_runs():
    """The default scenario (empty file), fixed point and float twin."""
    sc = loads("")
    return simulate(build(sc)), simulate(build(sc, reference=True))


# ---- 1. the default scenario settles -----------------------------------------------------


def test_default_scenario_settles(default_runs):
    res, _ = default_runs
    sc = res.model.scenario
    tr = res.trace
    target = sc["command"]["amplitude_rpm"]
    assert target == 200.0 and sc["run"]["duration_s"] == 0.1
    w = tr["omega"] * RPM
    # Tolerance 2 % (4 rpm), the settling band of the metrics: the last 20 ms are all in it
    # (measured: settled after ~22 ms, steady ripple ~0.26 rpm rms, so 4 rpm is ~15 sigma).
    tail = tr["t"] >= tr["t"][-1] - 0.02
    assert np.all(np.abs(w[tail] - target) <= 0.02 * target), np.abs(w[tail] - target).max()
    # Before the step (start_s = 10 ms) the motor is at rest (< 0.01 rpm).
    assert np.all(np.abs(w[tr["t"] < sc["command"]["start_s"]]) < 0.01)

    s = summarize(res)
    m = s["metrics"]
    for key in (
        "rise_time_s",
        "overshoot_pct",
        "settling_time_s",
        "oscillation_cycles",
        "err_rms",
        "v_ripple_rms",
        "saturation",
        "faults",
    ):
        assert key in m, key
    assert m["faults"] == []
    assert set(m["saturation"]) == {"sat_adc", "sat_demod", "sat_vel", "sat_acc", "sat_cur"}
    assert all(isinstance(v, int) and v >= 0 for v in m["saturation"].values())
    # A 200 rpm step at ~600 Hz RDC bandwidth: rises in a few ms (measured 2.4 ms), overshoots
    # somewhat (measured ~11 %), settles well inside the run (measured ~22 ms).
    assert 0 < m["rise_time_s"] < 0.01
    assert 0 <= m["overshoot_pct"] < 30
    assert m["settling_time_s"] is not None
    assert 0 < m["settling_time_s"] < 0.08
    assert m["oscillation_cycles"] >= 0
    # The settling time is consistent with the trace: after it, every sample is in the band.
    after = tr["t"] >= sc["command"]["start_s"] + m["settling_time_s"]
    assert np.all(np.abs(w[after] / target - 1) <= 0.02)
    # Tracking error: about the P_RES quantisation (2e-4 rad rms, see the module docstring).
    assert 0 < m["err_rms"] < 1e-3
    assert 0 < m["v_ripple_rms"] < 5.0  # rad/s; measured ~0.6
    assert s["isr_count"] == 1600 and s["recorded"] == 1600


# ---- 2. fixed point vs float twin -------------------------------------------------------


def test_fixed_and_float_twin_agree(default_runs):
    """Same scenario, fixed-point firmware vs its float twin.

    Why the bound is what it is: both see the same 12-bit ADC, so while their rotor
    trajectories coincide they get identical codes and differ only by the firmware's own
    rounding (CORDIC residual ~4e-7 rad, gain quantisation ~1e-10 relative): that is the
    level before the step (measured 0 to 9e-4 rpm over firmware revisions; bound
    0.01 rpm).  Once those rounding differences have moved the rotor across one ADC code
    boundary, the two runs see different quantisation-noise realisations, and the loop
    passes that noise to the speed (each run's own steady ripple sigma ~0.25 rpm).  So the
    difference is bounded by the noise level, not by the firmware rounding: steady-state
    rms difference <= 2 sqrt(2) sigma (two independent realisations would give sqrt(2)
    sigma; measured 0.6-0.7 sigma), whole-run rms < 1 rpm (0.5 % of 200 rpm; measured
    0.17-0.23), peak < 5 rpm (2.5 %; measured 1.5-2.5, in the overshoot, where one code
    flip kicks the velocity estimate by K_P * 7e-4 rad ~ 20 rpm).
    """
    fx, fl = default_runs
    a, b = fx.trace, fl.trace
    assert np.array_equal(a["t"], b["t"])
    d = (b["omega"] - a["omega"]) * RPM
    start = fx.model.scenario["command"]["start_s"]
    assert np.abs(d[a["t"] < start]).max() < 0.01
    assert np.sqrt(np.mean(d**2)) < 1.0
    assert np.abs(d).max() < 5.0
    steady = a["t"] >= 0.05
    sigma = np.std(a["omega"][steady] * RPM)
    assert 0 < sigma < 1.0
    assert np.sqrt(np.mean(d[steady] ** 2)) <= 2 * math.sqrt(2) * sigma
    # Mean final speed: the noise averages out (sigma / sqrt(~100 independent samples)).
    assert abs(np.mean(d[steady])) < 0.2
    # Step metrics: the rise happens before decorrelation matters (|d| < 0.6 rpm there):
    # same 10-90 % instants within one ISR, overshoot within 1 percentage point.
    ma, mb = summarize(fx)["metrics"], summarize(fl)["metrics"]
    assert abs(ma["rise_time_s"] - mb["rise_time_s"]) <= T + 1e-12
    assert abs(ma["overshoot_pct"] - mb["overshoot_pct"]) < 1.0
    assert summarize(fl)["reference"] == "float" and ma["faults"] == mb["faults"] == []
    # Velocity estimates: the fixed-point one is the float one plus quantisation noise
    # (v_est ripple ~0.6 rad/s rms each); their steady means agree within 0.1 rad/s.
    assert abs(np.mean(a["v_est"][steady] - b["v_est"][steady])) < 0.1


# ---- 3. timing: what instant the estimate refers to ------------------------------------

MOTION_600 = '[motion]\nkind = "constant"\nspeed_rpm = 600.0\n[run]\nduration_s = 0.15\n'
W600 = 600.0 * math.pi / 30.0  # [rad/s]
# One revolution at 600 rpm = 0.1 s = 1600 ISRs, after 50 ms of acquisition
# (measured: |p_est - theta| < 2.6e-4 rad from 20 ms on).
REV = slice(800, 2400)
MEAN_TOL = 2e-5  # rad; the one-revolution mean of the quantisation error (measured < 1e-8)


def _motion(overrides=()):
    res = _run(MOTION_600, overrides)
    sc = res.model.scenario
    tr = res.trace
    ts = sc["adc"]["sample_time_us"] * 1e-6
    assert tr["t"].size == 2400
    return res, tr, ts


def test_position_estimate_refers_to_its_sample_instant():
    """Constant 600 rpm, pole pairs 1: p_est (the P_RD the ISR compares against this
    sample) equals theta at the sample instant, with zero steady error (the observer is
    type III, so constant speed leaves no lag).

    If p_est referred to the period start instead, the mean would be -W t_s = -2.0e-3 rad;
    if it were the estimate after the ISR (for the next sample), +W T = +3.9e-3 rad; the
    tolerance 2e-5 rad (0.3 us at 600 rpm) excludes both by two orders of magnitude.
    """
    res, tr, ts = _motion()
    k = np.arange(tr["t"].size)
    assert ts == 31.25e-6
    # The row instant is the first (only) sample: t_k + t_s, and theta = W t there.
    np.testing.assert_allclose(tr["t"], k * T + ts, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["theta"], W600 * tr["t"], rtol=1e-15, atol=0)
    assert np.all(tr["omega"] == W600) and np.all(tr["iq"] == 0)  # dynamometer: no current
    e = (tr["p_est"] - tr["theta"])[REV]
    assert abs(e.mean()) < MEAN_TOL
    # Spread: the filtered quantisation (~7e-5 rad rms), never more than one ADC LSB.
    assert e.std() < 2e-4
    assert np.abs(e).max() < ANGLE_LSB_RAD
    v = tr["v_est"][REV]
    assert abs(v.mean() / W600 - 1) < 1e-4  # measured 1e-5
    assert int(res.fw_state["faults"]) == 0


def test_trace_columns_match_the_registers_exactly():
    """p_est[k] is the P_RD that ISR k subtracts from its P_RES: bit-exact with the registers
    (pole pairs 1, atan2 error detector), and err is that register in radians."""
    res, tr, _ = _motion()
    regs = res.regs
    assert regs.dtype == STATE_DTYPE and regs.size == tr["t"].size
    scales = res.model.compiled.scales
    lsb = np.round(tr["p_est"] / scales["angle_rad_mech"]).astype(np.int64)
    assert np.array_equal(lsb * scales["angle_rad_mech"], tr["p_est"])
    # p_est of ISR k+1 is the p_mech register ISR k left behind (mod 2^32).
    assert np.array_equal(lsb[1:] % 2**32, regs["p_mech"][:-1].astype(np.int64) % 2**32)
    assert lsb[0] == 0  # reset state
    # err = wrap32(P_RES - P_RD), P_RD being this row's p_est.
    wrapped = (regs["pres"].astype(np.int64) - lsb + 2**31) % 2**32 - 2**31
    assert np.array_equal(wrapped, regs["err"].astype(np.int64))
    assert np.array_equal(tr["err"], regs["err"] * scales["angle_rad_elec"])
    assert np.array_equal(tr["v_est"], regs["v_o"] * scales["vel_rad_s"])


@pytest.mark.parametrize("dt_us", [-10.0, 10.0])
def test_moving_the_sample_instant_moves_t_theta_and_estimate_together(dt_us):
    """adc.sample_time_us = 31.25 + dt: trace t and theta move by dt and W dt exactly, the
    estimate moves by W dt (6.3e-4 rad, i.e. 30 MEAN_TOL), and p_est - theta stays ~0.
    (10 us off the carrier peak keeps cos(2 pi 8 kHz 10 us) = 88 % of the amplitude.)"""
    _, tb, _ = _motion()
    res, tr, ts = _motion([f"adc.sample_time_us={31.25 + dt_us}"])
    dt = dt_us * 1e-6
    assert ts == pytest.approx(31.25e-6 + dt, abs=1e-18)
    np.testing.assert_allclose(tr["t"] - tb["t"], dt, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["theta"] - tb["theta"], W600 * dt, rtol=0, atol=1e-13)
    assert abs((tr["p_est"] - tr["theta"])[REV].mean()) < MEAN_TOL
    shift = (tr["p_est"] - tb["p_est"])[REV].mean()
    assert abs(shift - W600 * dt) < 2 * MEAN_TOL
    assert int(res.fw_state["faults"]) == 0


def test_carrier_phase_calibration_matters_only_by_its_sign_with_one_sample():
    """With one sample per ISR the demodulator only rectifies by the sign of the reference
    carrier at the sample instant: a 30 deg calibration error changes no bit; a 180 deg one
    flips both SIN and COS, so the estimate locks to theta + pi."""
    _, tb, _ = _motion()
    _, t30, _ = _motion(["firmware.carrier_phase_deg=30"])
    for name in timeline.TRACE_COLUMNS:
        assert np.array_equal(t30[name], tb[name]), name
    _, t180, _ = _motion(["firmware.carrier_phase_deg=180"])
    e = (t180["p_est"] - t180["theta"])[REV]
    off_pi = (e % (2 * math.pi)) - math.pi  # 0 when e = pi (mod 2 pi)
    assert abs(off_pi.mean()) < MEAN_TOL
    assert np.abs(off_pi).max() < ANGLE_LSB_RAD


def _centroid_lead_s(sc):
    """Where the correlating demodulator's angle refers to, after the row instant [s].

    The N samples of an ISR at t_j = (t_s + j T/N) mod T are weighted by the reference
    carrier r_j (the firmware's Q15 table): sum_j r_j^2 sin(theta(t_j)) /
    sum_j r_j^2 cos(...) is the angle at the r^2-weighted centroid of the t_j (exact for two
    equal weights or one nonzero weight); the row instant is the earliest t_j."""
    res = build(sc)
    cfg = res.compiled.config
    ref = demod_reference(cfg).astype(float)[0]
    n = cfg.samples_per_isr
    tj = np.array([(cfg.sample_time_us * 1e-6 + j * T / n) % T for j in range(n)])
    centroid = np.sum(ref**2 * tj) / np.sum(ref**2)
    return centroid - tj.min()


@pytest.mark.parametrize(
    "n, ts_us, lead_us",
    [
        (1, 31.25, 0.0),  # one sample: the estimate is the sample instant's
        (2, 15.625, 15.625),  # samples at 15.625 and 46.875 us, equal weights sin(45 deg)
        (2, 31.25, 31.25),  # samples at 31.25 and (62.5 mod T =) 0 us: the carrier is 0 at 0 us
    ],
)
def test_correlating_demodulator_estimate_refers_to_the_weighted_centroid(n, ts_us, lead_us):
    """With N samples per ISR the trace row is at the earliest sample but the angle is that
    of the carrier-weighted centroid of the samples: p_est - theta = W * lead."""
    overrides = [f"adc.samples_per_isr={n}", f"adc.sample_time_us={ts_us}"]
    res, tr, ts = _motion(overrides)
    lead = _centroid_lead_s(res.model.scenario)
    assert lead == pytest.approx(lead_us * 1e-6, abs=1e-12)
    assert tr["t"][0] == pytest.approx(min(ts, (ts + T / n) % T), abs=1e-18)
    e = (tr["p_est"] - tr["theta"])[REV]
    assert abs(e.mean() - W600 * lead) < MEAN_TOL
    assert int(res.fw_state["faults"]) == 0


LATENCY_TS_US = 20.0  # first (only) sample at 20 us: 0.5 T = 31.25 us is a valid latency
STEP_TEXT = "[run]\nduration_s = 0.02\n[command]\nstart_s = 0.005\n"


def _latency_run(lat_periods):
    return _run(
        STEP_TEXT,
        [f"plant.latency_us={lat_periods * T * 1e6}", f"adc.sample_time_us={LATENCY_TS_US}"],
    )


def _predict_iq(cmd, ts, lat, wc, i_max):
    """iq at the row instants r T + ts from the commands: command k drives the first-order
    current loop d iq/dt = wc (clip(cmd_k) - iq) from k T + lat on (the timeline)."""
    out = np.zeros(cmd.size)
    iq, t, applied, k = 0.0, 0.0, 0.0, 0
    for r in range(cmd.size):
        t_row = r * T + ts
        while k < cmd.size and k * T + lat < t_row:
            t_sw = k * T + lat
            iq = applied + (iq - applied) * math.exp(-wc * (t_sw - t))
            t, applied, k = t_sw, min(i_max, max(-i_max, cmd[k])), k + 1
        iq = applied + (iq - applied) * math.exp(-wc * (t_row - t))
        t = t_row
        out[r] = iq
    return out


@pytest.mark.parametrize("lat_periods", [0.5, 1.0, 1.5, 2.0])
def test_command_latency_follows_the_timeline(lat_periods):
    """The current the plant sees is the command of ISR k from k T + latency on: the trace's
    iq equals the first-order current loop driven by the trace's iq_cmd delayed by exactly
    the latency (rtol 1e-9: the plant's ZOH matrix exponential is exact up to rounding)."""
    res = _latency_run(lat_periods)
    tr = res.trace
    lat = lat_periods * T
    assert res.model.schedule["delay_periods"] == math.floor(lat_periods)
    assert res.model.schedule["latency_s"] == pytest.approx(lat, abs=1e-18)
    pl = res.model.plant
    wc = 2 * math.pi * float(pl["current_bandwidth_hz"])
    pred = _predict_iq(tr["iq_cmd"], LATENCY_TS_US * 1e-6, lat, wc, float(pl["current_limit_a"]))
    np.testing.assert_allclose(tr["iq"], pred, rtol=1e-9, atol=1e-15)
    # The first row whose current has seen the step command of ISR k0:
    # the smallest r with r T + t_s > k0 T + latency.
    k0 = int(np.flatnonzero(tr["v_cmd"] != 0)[0])
    r_first = k0 + math.floor((lat - LATENCY_TS_US * 1e-6) / T) + 1
    big = np.flatnonzero(np.abs(tr["iq"]) > 0.01 * abs(tr["iq_cmd"][k0]))
    assert big[0] == r_first


def test_longer_latency_delays_the_current_by_one_isr():
    """latency 0.5 T vs 1.5 T (sample at 20 us): the first nonzero iq comes one row later
    (whatever caused it: at rest the firmware may command a few LSB from its rounding); the
    first current of the velocity step (command of ISR k0, computed at k0 T + t_s) is in row
    k0 + 1 vs k0 + 2, both with the same value i_cmd (1 - exp(-w_c (T/2 + t_s))) since
    (k0 + 1) T + t_s - (k0 T + T/2) = (k0 + 2) T + t_s - (k0 T + 3T/2); and until the step's
    current reaches the feedback the 1.5 T trace is the 0.5 T trace one row later, bit for
    bit (same interval lengths, only the pending-command slot differs)."""
    short, long_ = _latency_run(0.5).trace, _latency_run(1.5).trace
    k0 = int(np.flatnonzero(short["v_cmd"] != 0)[0])
    assert k0 == int(np.flatnonzero(long_["v_cmd"] != 0)[0])
    first = int(np.flatnonzero(short["iq"] != 0)[0])
    assert 1 <= first <= k0 + 1
    assert np.flatnonzero(long_["iq"] != 0)[0] == first + 1
    assert np.array_equal(short["iq_cmd"][: k0 + 1], long_["iq_cmd"][: k0 + 1])
    assert np.array_equal(short["iq"][: k0 + 2], long_["iq"][1 : k0 + 3])
    assert abs(short["iq"][k0]) < 1e-20 and abs(long_["iq"][k0 + 1]) < 1e-20
    wc = 2 * math.pi * 2000.0
    expect = short["iq_cmd"][k0] * (1 - math.exp(-wc * (T / 2 + LATENCY_TS_US * 1e-6)))
    assert short["iq"][k0 + 1] == pytest.approx(expect, rel=1e-9)
    assert long_["iq"][k0 + 2] == pytest.approx(expect, rel=1e-9)


def test_latency_before_the_last_sample_is_rejected():
    with pytest.raises(ScenarioError) as info:  # refused by load() already (one place)
        build(loads(STEP_TEXT, ["plant.latency_us=15.625", "adc.sample_time_us=20"]))
    assert info.value.key == "plant.latency_us"
    assert "15.625" in str(info.value) and "20" in str(info.value)


# ---- 4. the plant in the loop -----------------------------------------------------------


def test_disturbance_observer_estimates_the_load_step():
    """200 rpm, then a -1 Nm load step at 50 ms.  With the true (K_T/J)_est feed-forward the
    observer's compensator output is (T_D - B omega) / J, so td_est -> T_D - B omega
    (-1.0021 Nm; viscous 1e-4 Nm s/rad at 21 rad/s).

    Tolerances: td_est is noisy per ISR (K_IRD J * 2e-4 rad of angle quantisation ~0.08 Nm;
    if a_dist includes the compensator's K_P s part, its per-ISR difference of K_P e adds
    more, but that part telescopes in a block mean to K_P J (e_last - e_first) / (N T),
    ~0.01 Nm for N = 320).  So: 20 ms blocks (320 ISRs) from 20 ms after the step within
    3 % of |T_D| (measured <= 1.2 %), their overall mean within 1 % (measured <= 0.1 %),
    before the step within 0.03 Nm (measured 0.013).  The traditional RDC's compensator
    output is the acceleration estimate, ~0 at steady speed: < 10 % of |T_D|."""
    text = '[disturbance]\nkind = "step"\namplitude_nm = -1.0\nstart_s = 0.05\n'
    text += "[run]\nduration_s = 0.15\n"
    res = _run(text)
    tr = res.trace
    t = tr["t"]
    expect = tr["td"] - float(res.model.plant["viscous_nms"]) * tr["omega"]
    assert np.all(tr["td"][t >= 0.05] == -1.0) and np.all(tr["td"][t < 0.05] == 0.0)
    pre = (t >= 0.03) & (t < 0.05)
    assert abs(tr["td_est"][pre].mean() - expect[pre].mean()) < 0.03
    post = t >= 0.07
    assert np.count_nonzero(post) == 1280
    blocks = (tr["td_est"] - expect)[post].reshape(-1, 320).mean(axis=1)
    assert np.abs(blocks).max() < 0.03
    assert abs((tr["td_est"] - expect)[post].mean()) < 0.01
    # The speed recovers (velocity PI): back within 2 % of 200 rpm at the end.
    assert abs(tr["omega"][-160:].mean() * RPM - 200) < 4
    assert int(res.fw_state["faults"]) == 0

    trad = _run(text, ["firmware.rdc=traditional"]).trace
    assert abs(trad["td_est"][post].mean()) < 0.1


def _spectrum(tr, t0):
    """|FFT| of the first difference of omega (a high-pass: suppresses the step itself)."""
    sel = tr["t"] >= t0
    x = np.diff(tr["omega"][sel])
    x = x * np.hanning(x.size)
    return np.fft.rfftfreq(x.size, T), np.abs(np.fft.rfft(x))


def test_two_mass_resonance_shows_in_the_motor_speed():
    """J_m = J_l = 2e-4 kg m^2, k = 800 Nm/rad, no shaft damping: f_res = 450 Hz.  The
    velocity step excites it; the spectral peak of omega (above 20 Hz, away from the loop's
    own dynamics) is within 10 % of f_res (the closed loop adds some stiffness: measured
    +4 %; resolution of a 45 ms record ~22 Hz), and the rigid rotor with the same total
    inertia has < 1/10 of that magnitude there (measured 1/100)."""
    base = "[run]\nduration_s = 0.05\n[command]\nstart_s = 0.005\n"
    two = build(
        loads(base, ["plant.load_inertia_kgm2=2e-4", "plant.shaft_stiffness_nm_per_rad=800"])
    )
    f_anti, f_res = resonance_hz(two.plant)
    assert f_res == pytest.approx(450.16, rel=1e-4) and f_anti < f_res
    res = simulate(two, record_regs=False)
    f, mag = _spectrum(res.trace, 0.005)
    band = f > 20
    f_peak = f[band][np.argmax(mag[band])]
    assert abs(f_peak / f_res - 1) < 0.10, f_peak
    near = (f > 0.9 * f_res) & (f < 1.1 * f_res)
    rigid = simulate(build(loads(base, ["plant.inertia_kgm2=4e-4"])), record_regs=False)
    f_r, mag_r = _spectrum(rigid.trace, 0.005)
    assert np.array_equal(f_r, f)
    assert mag_r[near].max() < 0.1 * mag[near].max()
    assert int(res.fw_state["faults"]) == 0


# ---- 5. determinism ---------------------------------------------------------------------

NOISY = "[run]\nduration_s = 0.05\n[resolver]\nnoise_v_rms = 0.01\n"  # ~4 ADC LSB rms


def _same_bits(a, b):
    for name in timeline.TRACE_COLUMNS:
        assert np.array_equal(a.trace[name], b.trace[name]), name
    assert a.regs.dtype == b.regs.dtype
    for name in a.regs.dtype.names:
        assert np.array_equal(a.regs[name], b.regs[name]), name
    assert a.fw_state.tobytes() == b.fw_state.tobytes()


@pytest.mark.parametrize("text", ["[run]\nduration_s = 0.05\n", NOISY])
def test_same_scenario_and_seed_give_identical_bits(text):
    _same_bits(_run(text), _run(text))


def test_float_twin_is_deterministic():
    _same_bits(_run(NOISY, reference=True), _run(NOISY, reference=True))


def test_seed_changes_the_bits_only_with_noise():
    a, b = _run(NOISY, ["run.seed=0"]), _run(NOISY, ["run.seed=1"])
    assert not np.array_equal(a.trace["err"], b.trace["err"])
    assert not np.array_equal(a.trace["omega"], b.trace["omega"])
    assert not np.array_equal(a.regs["adc_sin"], b.regs["adc_sin"])
    # Without noise the seed draws nothing: identical bits.
    quiet = "[run]\nduration_s = 0.05\n"
    _same_bits(_run(quiet, ["run.seed=0"]), _run(quiet, ["run.seed=1"]))


def test_decimated_recording_is_every_nth_row_across_chunks():
    """1.2 s = 19200 ISRs > one 16000-ISR chunk, with noise: decimate = 4 records rows
    0, 4, 8, ... of the full run bit for bit (the noise stream does not depend on what is
    recorded, nor on the chunking)."""
    text = "[run]\nduration_s = 1.2\n[resolver]\nnoise_v_rms = 0.01\n"
    full, dec = _run(text), _run(text, ["run.decimate=4"])
    assert full.model.n_isr == 19200 and full.trace["t"].size == 19200
    assert dec.trace["t"].size == 4800
    for name in timeline.TRACE_COLUMNS:
        assert np.array_equal(dec.trace[name], full.trace[name][::4]), name
    for name in STATE_DTYPE.names:
        assert np.array_equal(dec.regs[name], full.regs[name][::4]), name
    assert dec.fw_state.tobytes() == full.fw_state.tobytes()


# ---- known problem ----------------------------------------------------------------------


# Fixed: one sample per ISR needs isr_hz/excitation_hz of 1 or 2 (params rejects others).
def test_default_sample_time_sees_the_carrier_in_every_isr():
    """Either the scenario is rejected (naming the key) or the default run works."""
    try:
        sc = loads("[run]\nduration_s = 0.03\n", ["resolver.excitation_hz=4000"])
        res = simulate(build(sc))
    except ScenarioError as e:
        assert e.key in ("adc.sample_time_us", "resolver.excitation_hz", "adc.samples_per_isr")
        return
    assert int(res.fw_state["faults"]) == 0
    assert res.regs["amp2"].min() > 0


def test_carrier_table_is_the_carrier_at_the_sample_instants():
    """The loop tabulates the carrier per sample instant (period isr_hz / excitation_hz
    ISRs); it equals the carrier evaluated at the true instant up to the rounding of
    2 pi f t in the direct evaluation (ulp of 2 pi 8 kHz * 60 s ~ 5e-10 rad)."""
    from rdc.sim.model import _carrier_table
    from rdc.sim.resolver import carrier

    model = build(
        loads(
            "[adc]\nsamples_per_isr = 4\n[resolver]\nharmonic = 0.1\n[plant]\nlatency_us = 60.0\n"
        )
    )
    table = _carrier_table(model)
    assert table.shape == (2, 4)
    sched = model.schedule
    T = 1.0 / model.scenario["run"]["isr_hz"]
    for k in (0, 1, 2, 3, 12345, 960_001):
        for e, kind in enumerate(sched["kinds"]):
            if kind == timeline.EV_SAMPLE:
                t = k * T + sched["offs"][e]
                got = table[k % 2, sched["args"][e]]
                assert abs(got - carrier(t, model.resolver)) < 2e-9, (k, e)
