"""Frequency responses measured through the emulator against their analytic models."""

import numpy as np
import pytest

from rdc import scenario as scn
from rdc.analysis import freqresp as fr
from rdc.analysis import loop_models as lm
from rdc.analysis import margins as mg
from rdc.analysis.signals import fit_phasor
from rdc.sim.driver import build


def test_fit_phasor_recovers_a_sine():
    t = np.arange(4000) / 16000.0
    y = 0.3 + 2.0 * np.sin(2 * np.pi * 50 * t + 0.7)
    h = fit_phasor(t, y, 50.0)
    assert abs(abs(h) - 2.0) < 1e-12 and abs(np.angle(h) - 0.7) < 1e-12


def test_margins_of_an_integrator_with_delay():
    # L = w0/s * exp(-s tau): crossover w0, phase margin 90 deg - w0 tau
    f = np.geomspace(1, 1000, 400)
    s = 2j * np.pi * f
    w0, tau = 2 * np.pi * 100, 1e-3
    fc, pm, gm = mg.margins(f, w0 / s * np.exp(-s * tau))
    assert abs(fc - 100) < 0.5
    assert abs(pm - (90 - np.degrees(w0 * tau))) < 0.5
    # -180 deg at w tau = pi/2 -> 250 Hz; |L| there = 100/250 -> GM = 7.96 dB
    assert abs(gm - 20 * np.log10(2.5)) < 0.1


@pytest.mark.parametrize("mode", ["traditional", "observer"])
def test_velocity_open_loop_matches_the_analytic_model(mode):
    """Measured L against KVP (1 + KVI/s) w_c/(s+w_c) K_T/(Js+B) S(s) exp(-s tau).

    With a 16-bit ADC (so that angle quantisation does not limit the measurement) the
    tolerance is 0.3 dB and 1.5 deg up to 600 Hz (|L| > -20 dB there); the model is exact
    for a rigid plant except for the sampled current feedback and the ADC quantisation.
    """
    sc = scn.load(None, [f"firmware.rdc={mode}", "adc.bits=16"])
    f = np.geomspace(20, 600, 10)
    r = fr.measure(sc, "velocity-open", f)
    loop, _, _ = lm.velocity_loop_model(sc, f, build(sc).compiled.gains)
    dmag = mg.db(r["h"]) - mg.db(loop)
    dph = np.degrees(np.angle(r["h"] / loop))
    assert np.max(np.abs(dmag)) < 0.3, dmag
    assert np.max(np.abs(dph)) < 1.5, dph


def test_unreliable_points_are_flagged_at_12_bits():
    """At 12 bits the open loop above ~500 Hz moves the rotor by less than the angle
    resolution: those points must be flagged (and the well-measured ones not)."""
    sc = scn.load(None, ["firmware.rdc=traditional"])
    f = np.array([50.0, 100.0, 1500.0, 2000.0])
    r = fr.measure(sc, "velocity-open", f, check=True)
    assert list(r["reliable"]) == [True, True, False, False], r["rel_err"]


def test_sensor_position_matches_the_implemented_loop():
    """p_est / theta of the traditional RDC equals the forward-Euler loop to 0.05 dB and
    0.5 deg (the measurement is exact up to the 12-bit angle noise of a 2 deg motion)."""
    sc = scn.load(None, ["firmware.rdc=traditional", "motion.kind=sine"])
    f = np.geomspace(10, 1500, 8)
    r = fr.measure(sc, "sensor-position", f)
    g = build(sc).compiled.gains
    hd = lm.discrete_tracking_response(f, g["kp"], g["ki"], 0.0, sc["run"]["isr_hz"])
    assert np.max(np.abs(mg.db(r["h"]) - mg.db(hd))) < 0.05
    assert np.max(np.abs(np.degrees(np.angle(r["h"] / hd)))) < 0.5


def test_bad_response_name():
    with pytest.raises(scn.ScenarioError, match="--response"):
        fr.measure(scn.load(None), "speed", [10.0])


def test_observer_velocity_feedback_has_no_rdc_lag_in_operation():
    """v_est / omega in closed loop at 150 and 200 Hz: the traditional RDC lags like its
    tracking loop (about -12 and -20 deg, > 10 deg asserted), the observer's estimate
    follows the true speed within 4 deg and 0.5 dB (its feed-forward carries the
    current)."""
    f = np.array([150.0, 200.0])
    trad = fr.measure(scn.load(None, ["firmware.rdc=traditional"]), "velocity-estimate", f)["h"]
    obs = fr.measure(scn.load(None, ["firmware.rdc=observer"]), "velocity-estimate", f)["h"]
    assert np.all(np.degrees(np.angle(trad)) < -10)
    assert np.all(np.abs(np.degrees(np.angle(obs))) < 4)
    assert np.all(np.abs(mg.db(obs)) < 0.5)


def test_velocity_divider_in_the_measured_loop_and_the_model():
    """With the velocity loop every 4th ISR the command is held 4 periods: the measured open
    loop matches the analytic model with the longer hold (0.3 dB / 2 deg to 400 Hz, 16-bit),
    and it lags the full-rate loop by the extra 1.5 T of hold: 6.75 deg at 200 Hz."""
    f = np.geomspace(20, 400, 8)
    sc4 = scn.load(None, ["firmware.rdc=traditional", "adc.bits=16", "firmware.velocity_divider=4"])
    r4 = fr.measure(sc4, "velocity-open", f)
    loop4, _, _ = lm.velocity_loop_model(sc4, f, build(sc4).compiled.gains)
    assert np.max(np.abs(mg.db(r4["h"]) - mg.db(loop4))) < 0.3
    assert np.max(np.abs(np.degrees(np.angle(r4["h"] / loop4)))) < 2.0
    sc1 = scn.load(None, ["firmware.rdc=traditional", "adc.bits=16"])
    r1 = fr.measure(sc1, "velocity-open", np.array([200.0]))
    lag = np.degrees(
        np.angle(r1["h"][0] / fr.measure(sc4, "velocity-open", np.array([200.0]))["h"][0])
    )
    assert 5.5 < lag < 8.0, lag


@pytest.mark.parametrize("mode", ["traditional", "observer"])
def test_sensor_velocity_matches_the_forward_difference_model(mode):
    """v_est / omega under prescribed motion equals the implemented tracking loop times the
    forward difference (z-1)/(sT) to 0.05 dB and 0.5 deg up to 1.5 kHz (exact model; the
    2 deg motion is far above the 12-bit angle resolution)."""
    sc = scn.load(None, [f"firmware.rdc={mode}", "motion.kind=sine"])
    f = np.geomspace(10, 1500, 8)
    r = fr.measure(sc, "sensor-velocity", f)
    hm = lm.velocity_estimate_model(sc, f, build(sc).compiled.gains, in_operation=False)
    assert np.max(np.abs(mg.db(r["h"]) - mg.db(hm))) < 0.05
    assert np.max(np.abs(np.degrees(np.angle(r["h"] / hm)))) < 0.5
