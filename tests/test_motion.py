"""Prescribed-motion tests: values, and derivatives against central finite differences.

Central difference error bound: |f'(t) - (f(t+h) - f(t-h)) / (2h)| <= M3 h^2 / 6 + R, with M3 a
bound on the third derivative of f near t and R the rounding part: the values' own rounding
eps |f| / h, the phase argument's rounding eps |A| |phase| S / h (S = 1 for theta, the phase rate
for omega) and the rounding of t +- h, eps |t| |f'| / h.  We assert twice that bound.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdc.sim import motion as M

EPS = 2.2e-16


def rounding(t, h, f, fprime, a, phase, rate):
    return EPS / h * (abs(f) + 1 + abs(a) * (abs(phase) + 1) * rate + abs(t) * abs(fprime))


def fd(kind, t, args, h):
    """(d theta/dt, d omega/dt) by central differences."""
    tp = M.motion_state(kind, t + h, *args)
    tm = M.motion_state(kind, t - h, *args)
    return (tp[0] - tm[0]) / (2 * h), (tp[1] - tm[1]) / (2 * h)


def test_constant():
    assert M.motion_state(M.MOTION_CONSTANT, 0.5, 100.0, 1.0, 50.0, 1.0) == (50.0, 100.0, 0.0)
    assert M.motion_state(M.MOTION_CONSTANT, 0.0, -3.0, 0.0, 0.0, 0.0) == (0.0, -3.0, 0.0)


def test_sine_values():
    a, f, w = 0.02, 40.0, 10.0
    t = 1 / (4 * f)  # quarter period: sin = 1, cos = 0
    th, om, al = M.motion_state(M.MOTION_SINE, t, w, a, f, 0.0)
    assert th == pytest.approx(w * t + a, rel=1e-14)
    assert om == pytest.approx(w, abs=1e-12)
    assert al == pytest.approx(-a * (2 * math.pi * f) ** 2, rel=1e-14)
    th, om, al = M.motion_state(M.MOTION_SINE, 0.0, w, a, f, 0.0)
    assert (th, al) == (0.0, 0.0) and om == pytest.approx(w + a * 2 * math.pi * f, rel=1e-15)


@settings(deadline=None, max_examples=200)
@given(
    kind=st.sampled_from([M.MOTION_CONSTANT, M.MOTION_SINE]),
    t=st.floats(0.0, 2.0),
    w=st.floats(-500.0, 500.0),
    a=st.floats(-0.5, 0.5),
    f=st.floats(0.0, 500.0),
)
def test_sine_derivatives_by_finite_differences(kind, t, w, a, f):
    h = 1e-6
    args = (w, a, f, 0.0)
    th, om, al = M.motion_state(kind, t, *args)
    d_th, d_om = fd(kind, t, args, h)
    ww = 2 * math.pi * f
    ph = ww * t
    bound_om = abs(a) * ww**3 * h * h / 6 + rounding(t, h, th, om, a, ph, 1.0)
    bound_al = abs(a) * ww**4 * h * h / 6 + rounding(t, h, om, al, a, ph, ww)
    assert abs(d_th - om) <= 2 * bound_om
    assert abs(d_om - al) <= 2 * bound_al


def test_chirp_values_and_instantaneous_frequency():
    a, f1, T, w = 0.01, 200.0, 0.5, 5.0
    args = (w, a, f1, T)
    assert M.motion_state(M.MOTION_CHIRP, 0.0, *args) == (0.0, 5.0, 0.0)
    assert M.motion_state(M.MOTION_CHIRP, -0.1, *args) == (-0.5, 5.0, 0.0)
    # theta - W t = A sin(pi f1 t^2 / T)
    for t in [0.01, 0.1, 0.3, 0.5]:
        th, _, _ = M.motion_state(M.MOTION_CHIRP, t, *args)
        assert th - w * t == pytest.approx(a * math.sin(math.pi * f1 * t * t / T), abs=1e-15)
    # Instantaneous frequency from zero crossings of the oscillating part: f1 t / T.
    ts = np.linspace(0.2, 0.4, 100001)
    y = np.array([M.motion_state(M.MOTION_CHIRP, t, 0.0, 1.0, f1, T)[0] for t in ts])
    idx = np.nonzero(np.sign(y[:-1]) != np.sign(y[1:]))[0]
    tc = ts[idx] - y[idx] * (ts[idx + 1] - ts[idx]) / (y[idx + 1] - y[idx])
    f_inst = 0.5 / np.diff(tc)  # two crossings per period
    t_mid = 0.5 * (tc[1:] + tc[:-1])
    np.testing.assert_allclose(f_inst, f1 * t_mid / T, rtol=1e-4)
    # After T: steady sine at f1, phase continuous.
    ph_T = math.pi * f1 * T
    th, om, al = M.motion_state(M.MOTION_CHIRP, T + 0.01, *args)
    ph = ph_T + 2 * math.pi * f1 * 0.01
    assert th == pytest.approx(w * (T + 0.01) + a * math.sin(ph), abs=1e-15)
    assert al == pytest.approx(-a * (2 * math.pi * f1) ** 2 * math.sin(ph), rel=1e-9, abs=1e-9)


@settings(deadline=None, max_examples=300)
@given(
    t=st.floats(1e-4, 1.0),
    w=st.floats(-200.0, 200.0),
    a=st.floats(-0.2, 0.2),
    f1=st.floats(1.0, 300.0),
    T=st.floats(0.05, 0.8),
)
def test_chirp_derivatives_by_finite_differences(t, w, a, f1, T):
    h = 1e-6
    if abs(t - T) < 2 * h:  # alpha steps at T; skip its neighbourhood
        return
    args = (w, a, f1, T)
    th, om, al = M.motion_state(M.MOTION_CHIRP, t, *args)
    d_th, d_om = fd(M.MOTION_CHIRP, t, args, h)
    w1 = 2 * math.pi * f1
    k = w1 / T
    m3 = abs(a) * (w1**3 + 3 * w1 * k)  # |d^3/dt^3 A sin(phi)|, phi' <= w1, phi'' <= k
    m4 = abs(a) * (w1**4 + 6 * w1**2 * k + 3 * k * k)
    ph = 0.5 * k * t * t if t <= T else 0.5 * w1 * T + w1 * (t - T)
    bound_om = m3 * h * h / 6 + rounding(t, h, th, om, a, ph, 1.0)
    bound_al = m4 * h * h / 6 + rounding(t, h, om, al, a, ph, w1)
    assert abs(d_th - om) <= 2 * bound_om
    assert abs(d_om - al) <= 2 * bound_al


def test_chirp_continuity_at_ends():
    a, f1, T = 0.05, 100.0, 0.2
    args = (3.0, a, f1, T)
    lo = M.motion_state(M.MOTION_CHIRP, T * (1 - 1e-12), *args)
    hi = M.motion_state(M.MOTION_CHIRP, T * (1 + 1e-12), *args)
    assert hi[0] == pytest.approx(lo[0], abs=1e-10)
    assert hi[1] == pytest.approx(lo[1], abs=1e-7)
    k = 2 * math.pi * f1 / T
    # Documented acceleration step at T: -A cos(phi(T)) k.
    assert hi[2] - lo[2] == pytest.approx(-a * math.cos(math.pi * f1 * T) * k, abs=1e-5)
    # At t = 0+: theta, omega continuous; alpha = A k.
    z = M.motion_state(M.MOTION_CHIRP, 1e-12, *args)
    assert z[1] == pytest.approx(3.0, abs=1e-9) and z[2] == pytest.approx(a * k, rel=1e-9)


def test_unknown_kind_gives_nan():
    assert all(math.isnan(v) for v in M.motion_state(7, 0.1, 1.0, 1.0, 1.0, 1.0))


# --------------------------------------------------------------------------------------
# Ramp and step (closed forms; the schema's rules; through the closed-loop kernel)
# --------------------------------------------------------------------------------------


def ramp_closed_form(t, w0, a, w_max, s):
    """theta, omega, alpha of a ramp, written from the definition piece by piece."""
    if t < s:
        return w0 * t, w0, 0.0
    u_end = (w_max - w0) / a if (a != 0 and math.isfinite(w_max)) else math.inf
    u = t - s
    if u <= u_end:
        return w0 * s + w0 * u + a * u * u / 2, w0 + a * u, a
    theta_end = w0 * s + w0 * u_end + a * u_end * u_end / 2
    return theta_end + w_max * (u - u_end), w_max, 0.0


@settings(deadline=None, max_examples=300)
@given(
    t=st.floats(-0.1, 3.0),
    w0=st.floats(-300.0, 300.0),
    a=st.floats(-5e4, 5e4),
    dw=st.floats(0.0, 2000.0),
    s=st.floats(0.0, 1.0),
    limited=st.booleans(),
)
def test_ramp_matches_closed_form(t, w0, a, dw, s, limited):
    w_max = w0 + math.copysign(dw, a) if limited else math.inf
    got = M.motion_state(M.MOTION_RAMP, t, w0, 0.0, 0.0, 1.0, a, w_max, s)
    want = ramp_closed_form(t, w0, a, w_max, s)
    scale = abs(w0) * 3 + abs(a) * 16 + abs(w_max if limited else 0) * 3 + 1
    assert got[0] == pytest.approx(want[0], rel=1e-12, abs=1e-12 * scale)
    assert got[1] == pytest.approx(want[1], rel=1e-12, abs=1e-12 * scale)
    assert got[2] == want[2]


def test_ramp_values_and_continuity():
    w0, a, w_max, s = 10.0, 100.0, 30.0, 0.5  # reaches w_max 0.2 s after s
    assert M.motion_state(M.MOTION_RAMP, 0.25, w0, 0, 0, 1, a, w_max, s) == (2.5, 10.0, 0.0)
    th, om, al = M.motion_state(M.MOTION_RAMP, 0.6, w0, 0, 0, 1, a, w_max, s)
    assert (th, om, al) == pytest.approx((6.0 + 0.5, 20.0, 100.0), rel=1e-14)
    lo = M.motion_state(M.MOTION_RAMP, 0.7 - 1e-12, w0, 0, 0, 1, a, w_max, s)
    hi = M.motion_state(M.MOTION_RAMP, 0.7 + 1e-12, w0, 0, 0, 1, a, w_max, s)
    assert hi[0] == pytest.approx(lo[0], abs=1e-9) and hi[1] == pytest.approx(lo[1], abs=1e-8)
    assert (lo[2], hi[2]) == (100.0, 0.0)  # the acceleration steps back to 0 at the top speed
    # Without a top speed (inf) or with a = 0 it never ends / never starts.
    assert M.motion_state(M.MOTION_RAMP, 10.0, 0.0, 0, 0, 1, 2.0, math.inf, 0.0)[1] == 20.0
    assert M.motion_state(M.MOTION_RAMP, 10.0, 3.0, 0, 0, 1, 0.0, 5.0, 0.0) == (30.0, 3.0, 0.0)
    # A top speed behind the start speed (refused by the schema): at it from s on, continuous.
    assert M.motion_state(M.MOTION_RAMP, 2.0, 10.0, 0, 0, 1, 5.0, 4.0, 1.0) == (14.0, 4.0, 0.0)


@settings(deadline=None, max_examples=200)
@given(t=st.floats(0.0, 2.0), w=st.floats(-500.0, 500.0), a=st.floats(-3.0, 3.0))
def test_ramp_derivatives_by_finite_differences(t, w, a):
    """Away from the two corners (s and s + u_m), omega and alpha are the derivatives."""
    h = 1e-6
    args = (w, 0.0, 0.0, 1.0, 2000.0 * a, w + 2000.0 * a * 0.5, 0.7)  # corners at 0.7, 1.2
    if min(abs(t - 0.7), abs(t - 1.2)) < 3 * h:
        return
    th, om, al = M.motion_state(M.MOTION_RAMP, t, *args)
    d_th, d_om = fd(M.MOTION_RAMP, t, args, h)
    # theta is a quadratic: its central difference is exact up to rounding.
    assert abs(d_th - om) <= 2 * rounding(t, h, th, om, 0.0, 0.0, 1.0)
    assert abs(d_om - al) <= 2 * rounding(t, h, om, al, 0.0, 0.0, 1.0)


def test_step_values():
    a, w, s = math.radians(10.0), 5.0, 0.01
    assert M.motion_state(M.MOTION_STEP, s - 1e-9, w, a, 0, 1, 0, 0, s)[0] == w * (s - 1e-9)
    th, om, al = M.motion_state(M.MOTION_STEP, s, w, a, 0, 1, 0, 0, s)
    assert (th, om, al) == (w * s + a, w, 0.0)  # H(0) = 1: the step is on at s
    assert M.motion_state(M.MOTION_STEP, 1.0, 0.0, a, 0, 1, 0, 0, s) == (a, 0.0, 0.0)


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["motion.kind=sine", "motion.acceleration_rps2=5"], "motion.acceleration_rps2"),
        (["motion.kind=constant", "motion.start_s=0.1"], "motion.start_s"),
        (
            ["motion.kind=ramp", "motion.acceleration_rps2=5", "motion.max_speed_rpm=-60"],
            "motion.max_speed_rpm",
        ),
        (
            [
                "motion.kind=ramp",
                "motion.speed_rpm=600",
                "motion.acceleration_rps2=-5",
                "motion.max_speed_rpm=700",
            ],
            "motion.max_speed_rpm",
        ),  # fmt: skip
        (["motion.kind=ramp", "motion.acceleration_rps2=1e8"], "motion.acceleration_rps2"),
        (["motion.kind=step", "motion.start_s=-1"], "motion.start_s"),
        (["motion.kind=slope"], "motion.kind"),
    ],
)
def test_ramp_and_step_keys_are_validated(overrides, key):
    from rdc import scenario as scn

    with pytest.raises(scn.ScenarioError) as e:
        scn.load(None, overrides)
    assert e.value.key == key and key in str(e.value)


def test_ramp_and_step_through_the_kernel():
    """The simulated rotor (the trace's theta and omega at each ISR's first sample) is the
    closed form: the motion record carries the new keys into the jitted loop."""
    from rdc import scenario as scn
    from rdc.sim.driver import build, simulate

    ramp = ["motion.kind=ramp", "motion.speed_rpm=-60", "motion.acceleration_rps2=50",
            "motion.max_speed_rpm=600", "motion.start_s=0.01", "run.duration_s=0.3"]  # fmt: skip
    tr = simulate(build(scn.load(None, ramp)), record_regs=False).trace
    w0, a, w_max = -2 * math.pi, 100 * math.pi, 20 * math.pi
    want = np.array([ramp_closed_form(t, w0, a, w_max, 0.01) for t in tr["t"]])
    np.testing.assert_allclose(tr["theta"], want[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr["omega"], want[:, 1], rtol=1e-12, atol=1e-12)
    assert tr["omega"][-1] == pytest.approx(w_max, rel=1e-12)
    step = ["motion.kind=step", "motion.amplitude_deg=90", "motion.start_s=0.005",
            "run.duration_s=0.03"]  # fmt: skip
    tr = simulate(build(scn.load(None, step)), record_regs=False).trace
    np.testing.assert_array_equal(tr["theta"], np.where(tr["t"] >= 0.005, math.pi / 2, 0.0))
    # The converter re-acquires: its estimate ends at the new angle (12-bit ADC quantum).
    assert abs(tr["p_est"][-1] - math.pi / 2) < 1e-3
