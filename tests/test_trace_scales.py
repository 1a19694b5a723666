"""Every SI trace column is the true quantity for any number of pole pairs (1..8).

The firmware's ``p_mech`` is already mechanical (2^32 LSB per mechanical turn), ``err``
is electrical, ``v_o``/``a_o``/``a_dist`` count electrical LSB per ISR (per ISR^2) and
are reported mechanical.  A scale off by the pole pairs shows as a factor pp between a
column and the truth, far outside the bounds below (pp >= 2).
"""

import functools
import math

import numpy as np
import pytest

from rdc import scenario
from rdc.analysis.freqresp import measure
from rdc.analysis.signals import fit_phasor
from rdc.sim.driver import build, simulate

POLE_PAIRS = range(1, 9)
SPEED = 600 * math.pi / 30  # mean speed [rad/s]
F = 20.0  # oscillation [Hz], far below the 600 Hz tracking bandwidth
ELEC_AMPLITUDE_DEG = 20.0  # the same electrical excursion for every pp
# Resolver amplitude in ADC codes: r A / FS * 2^(bits-1) = 0.5 * 7 / 5 * 2048 = 1434;
# half a code on each channel moves the measured angle by at most sqrt(2)/2 / 1434
# = 4.9e-4 rad (electrical) at 12 bits.  Bound: twice that.


def angle_tol(bits=12):
    return 2 * math.sqrt(2) / 2 / (0.5 * 7.0 / 5.0 * 2 ** (bits - 1))


def _run(sets):
    return simulate(build(scenario.load(None, sets)), record_regs=False).trace


@functools.cache
def _prescribed(pp):
    return _run(
        [
            "run.duration_s=0.15",
            f"resolver.pole_pairs={pp}",
            "motion.kind=sine",
            "motion.speed_rpm=600",
            f"motion.amplitude_deg={ELEC_AMPLITUDE_DEG / pp!r}",
            f"motion.frequency_hz={F}",
        ]
    )


def _responses(tr):
    """v_est / omega and a_est / alpha at F after the start-up transient."""
    late = tr["t"] >= 0.05
    t = tr["t"][late]
    return [
        fit_phasor(t, tr[est][late], F) / fit_phasor(t, tr[true][late], F)
        for est, true in (("v_est", "omega"), ("a_est", "alpha"))
    ]


@pytest.mark.parametrize("pp", POLE_PAIRS)
def test_prescribed_motion_columns(pp):
    amp_mech = math.radians(ELEC_AMPLITUDE_DEG) / pp
    tr = _prescribed(pp)
    t = tr["t"]
    w = 2 * math.pi * F
    # the truth columns are the profile at the sample instants (mechanical)
    np.testing.assert_allclose(tr["theta"], SPEED * t + amp_mech * np.sin(w * t), atol=1e-12)
    np.testing.assert_allclose(
        tr["omega"], SPEED + amp_mech * w * np.cos(w * t), rtol=1e-12, atol=1e-9
    )
    np.testing.assert_allclose(tr["alpha"], -amp_mech * w * w * np.sin(w * t), atol=1e-6)
    late = t >= 0.05  # after the observer's start-up transient
    # err is electrical: the wrapped pp-fold difference of the truth and the estimate
    # that the ISR compares with (p_est is p_mech before the ISR)
    elec = np.angle(np.exp(1j * pp * (tr["theta"] - tr["p_est"])))
    assert np.max(np.abs(elec - tr["err"])[late]) < angle_tol()
    # p_est is mechanical and advances with theta: off by the electrical error / pp only
    assert (
        np.max(np.abs(tr["p_est"] - tr["theta"])[late])
        < (np.max(np.abs(tr["err"][late])) + angle_tol()) / pp
    )
    # velocity and acceleration estimates are mechanical: the observer sees the same
    # electrical motion for every pp, so its response (v_est / omega, a_est / alpha at F)
    # is the pp = 1 response, where no pole-pair scale enters, within 2 % (angle
    # quantisation; a scale off by pp would be off by a factor pp); v_est ~ 1 at F, a_est
    # ~ 1.1 (the slow third integrator near 0.125 omega_n peaks the acceleration path)
    for h, h1 in zip(_responses(tr), _responses(_prescribed(1)), strict=True):
        assert abs(h / h1 - 1.0) < 0.02, (h, h1)
    assert abs(_responses(tr)[0] - 1.0) < 0.02
    assert np.mean(tr["v_est"][late]) == pytest.approx(SPEED, rel=1e-3)
    # no drive under prescribed motion
    assert np.all(tr["v_cmd"] == 0.0) and np.all(tr["iq"] == 0.0) and np.all(tr["td"] == 0.0)


@pytest.mark.parametrize("pp", POLE_PAIRS)
def test_closed_loop_columns(pp):
    """A 200 rpm step, then a 0.2 Nm load step: speed, command, current and the
    observed disturbance in SI, whatever the pole pairs."""
    td = 0.2
    tr = _run(
        [
            "run.duration_s=0.2",
            f"resolver.pole_pairs={pp}",
            "adc.bits=16",  # 16x less angle quantisation noise than the default 12 bits
            "disturbance.kind=step",
            f"disturbance.amplitude_nm={td}",
            "disturbance.start_s=0.08",
        ]
    )
    t = tr["t"]
    target = 200 * (math.pi / 30)  # the command as the loop computes it: rpm * (pi/30)
    assert np.all(tr["v_cmd"][t >= 0.01] == target) and np.all(tr["v_cmd"][t < 0.01] == 0)
    before = (t > 0.06) & (t < 0.08)
    assert np.max(np.abs(tr["omega"][before] - target)) < 0.02 * target
    # v_est carries the angle-quantisation noise of the estimate (~1 rad/s at pp = 1):
    # its mean over 20 ms
    assert np.mean(tr["v_est"][before]) == pytest.approx(target, rel=0.01)
    end = t > 0.18
    # the load the observer sees: T_D less the viscous torque (B = 1e-4 Nm s/rad); the
    # observed disturbance is noisy (sigma 0.16 Nm at pp = 1 with a 16-bit ADC, less for
    # more pole pairs), so its mean over the last 20 ms: within 5 % of T_D (sigma /
    # sqrt(320) = 0.009 Nm at pp = 1; a scale off by pp >= 2 is off by >= 50 %)
    load = td - 1e-4 * tr["omega"][end]
    assert abs(np.mean(tr["td_est"][end]) - np.mean(load)) < 0.05 * td
    # the current holds the load: mean K_T iq = -load within 1 % (the velocity loop's
    # quantisation ripple, a few % peak, averages out); the mean command equals it
    assert 0.5 * np.mean(tr["iq"][end]) == pytest.approx(-np.mean(load), rel=0.01)
    assert np.mean(tr["iq_cmd"][end]) == pytest.approx(np.mean(tr["iq"][end]), rel=0.01)
    assert np.all(tr["td"][end] == td)
    # the mechanical position estimate follows the rotor
    elec = np.angle(np.exp(1j * pp * (tr["theta"] - tr["p_est"])))
    assert np.max(np.abs(elec - tr["err"])[t > 0.05]) < angle_tol(16)
    assert np.max(np.abs(tr["p_est"] - tr["theta"])[t > 0.05]) < 0.05 / pp


def test_bode_sensor_position_does_not_depend_on_pole_pairs():
    """p_est / theta (mechanical over mechanical): the same response for pp = 1 and 4
    (the same electrical loop; 2 deg mechanical moves 30+ ADC codes either way), within
    1 % (quantisation; the old trace gave 1/pp)."""
    h = [
        measure(scenario.load(None, [f"resolver.pole_pairs={pp}"]), "sensor-position", [30.0])["h"][
            0
        ]
        for pp in (1, 4)
    ]
    assert abs(h[1] / h[0] - 1.0) < 0.01, h
