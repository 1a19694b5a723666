"""Plant tests against closed-form solutions.

Tolerances: the linear part is discretised exactly (ZOH), so away from friction events the
simulated trajectory equals the closed form up to floating-point rounding accumulated over the
steps (each step ~1e-16 relative; a few thousand steps => ~1e-12 relative).  We assert
1e-10 relative (1e-9 where the closed form itself suffers cancellation), stated per test.
Friction events carry the sub-step error bounds documented in ``rdc.sim.plant.advance``.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdc.sim import plant as P

DT = 62.5e-6  # 16 kHz control period [s]

# The plant these tests use unless they say otherwise (their closed forms assume it; the
# scenario's defaults are in rdc.scenario, plant_params has none).
BASE_PLANT = dict(
    inertia_kgm2=1e-4,
    kt_nm_per_a=0.5,
    current_bandwidth_hz=2000.0,
    current_limit_a=10.0,
    viscous_nms=0.0,
    coulomb_nm=0.0,
    load_inertia_kgm2=0.0,
    shaft_stiffness_nm_per_rad=0.0,
    shaft_damping_nms_per_rad=0.0,
)


def plant(**changes):
    return P.plant_params(**{**BASE_PLANT, **changes})


def run(params, x, n, iq_ref=0.0, t_d=0.0, substeps=1, record=True):
    phi, gamma = P.discretize(params, DT, substeps)
    tc = float(params["coulomb_nm"])
    imax = float(params["current_limit_a"])
    out = np.empty((n + 1, P.N_STATES))
    out[0] = x
    for i in range(n):
        P.advance(x, phi, gamma, substeps, iq_ref, t_d, tc, imax)
        out[i + 1] = x
    return out


# ---------------------------------------------------------------- parameters / validation


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("inertia_kgm2", 0.0),
        ("inertia_kgm2", -1.0),
        ("inertia_kgm2", math.nan),
        ("kt_nm_per_a", 0.0),
        ("current_bandwidth_hz", -5.0),
        ("current_limit_a", math.inf),
        ("viscous_nms", -1e-3),
        ("coulomb_nm", -0.1),
        ("load_inertia_kgm2", -1e-4),
        ("shaft_stiffness_nm_per_rad", -1.0),
        ("shaft_damping_nms_per_rad", -1.0),
        ("kt_nm_per_a", "abc"),
    ],
)
def test_validation_names_field_and_value(field, value):
    with pytest.raises(ValueError, match=field) as exc:
        plant(**{field: value})
    assert repr(value) in str(exc.value)
    assert "allowed" in str(exc.value)


def test_plant_params_has_no_defaults_of_its_own():
    """The defaults are the scenario schema's; plant_from_scenario reads them from there."""
    with pytest.raises(TypeError):
        P.plant_params()
    from rdc import scenario

    pl = scenario.load(None, [])["plant"]
    rec = P.plant_from_scenario(pl)
    for name in P.PLANT_DTYPE.names:
        assert rec[name] == pl[name], name


def test_two_mass_needs_stiffness():
    with pytest.raises(ValueError, match="shaft_stiffness_nm_per_rad"):
        plant(load_inertia_kgm2=1e-4, shaft_stiffness_nm_per_rad=0.0)


def test_discretize_validation():
    p = plant()
    with pytest.raises(ValueError, match="dt"):
        P.discretize(p, 0.0, 1)
    with pytest.raises(ValueError, match="substeps"):
        P.discretize(p, DT, 0)
    with pytest.raises(ValueError, match="substeps"):
        P.discretize(p, DT, 1.5)


def test_record_layout():
    p = plant()
    assert p.dtype == P.PLANT_DTYPE
    assert all(P.PLANT_DTYPE[name] == np.float64 for name in P.PLANT_DTYPE.names)
    assert p["current_bandwidth_hz"] == 2000.0


def test_discretize_shapes_and_closed_form_entries():
    p = plant(inertia_kgm2=2e-4, kt_nm_per_a=0.4, viscous_nms=0.0)
    phi, gamma = P.discretize(p, DT, 4)
    h = DT / 4
    assert phi.shape == (5, 5) and gamma.shape == (5, 3)
    assert phi.dtype == np.float64 and gamma.dtype == np.float64
    assert phi.flags.c_contiguous and gamma.flags.c_contiguous
    wc = 2 * math.pi * 2000.0
    # rel 1e-13: expm is accurate to a few ulps on this well-scaled matrix.
    assert phi[P.IQ, P.IQ] == pytest.approx(math.exp(-wc * h), rel=1e-13)
    assert gamma[P.IQ, P.U_IQ_REF] == pytest.approx(1 - math.exp(-wc * h), rel=1e-13)
    assert phi[P.THETA_M, P.OMEGA_M] == pytest.approx(h, rel=1e-13)
    assert gamma[P.OMEGA_M, P.U_TD] == pytest.approx(h / 2e-4, rel=1e-13)
    assert gamma[P.THETA_M, P.U_FRICTION] == pytest.approx(h * h / 2 / 2e-4, rel=1e-13)
    # Rigid: load rows copy the motor rows, load columns zero (advance's rigid marker).
    np.testing.assert_array_equal(phi[P.THETA_L], phi[P.THETA_M])
    np.testing.assert_array_equal(gamma[P.OMEGA_L], gamma[P.OMEGA_M])
    assert phi[P.THETA_L, P.THETA_L] == 0.0


# ---------------------------------------------------------------- rigid, linear


def test_free_motion_viscous_exponential_decay():
    j, b, w0 = 1e-4, 2e-3, 100.0
    p = plant(inertia_kgm2=j, viscous_nms=b)
    n = 3200  # 0.2 s = 4 time constants
    out = run(p, P.initial_state(p, omega_m=w0), n)
    t = np.arange(n + 1) * DT
    w_ref = w0 * np.exp(-b * t / j)
    th_ref = w0 * j / b * (1 - np.exp(-b * t / j))
    # rel 1e-10 (rounding only; measured ~1e-13).
    np.testing.assert_allclose(out[:, P.OMEGA_M], w_ref, rtol=1e-10)
    np.testing.assert_allclose(out[:, P.THETA_M], th_ref, rtol=1e-10, atol=1e-14)
    np.testing.assert_array_equal(out[:, P.THETA_L], out[:, P.THETA_M])
    np.testing.assert_array_equal(out[:, P.OMEGA_L], out[:, P.OMEGA_M])
    # Away from zero speed the result does not depend on the sub-step count.
    out8 = run(p, P.initial_state(p, omega_m=w0), n, substeps=8)
    np.testing.assert_allclose(out8[:, P.OMEGA_M], out[:, P.OMEGA_M], rtol=1e-11)


def test_constant_disturbance_torque_parabola():
    j, td = 1e-4, 0.01
    p = plant(inertia_kgm2=j)
    n = 2000
    out = run(p, P.initial_state(p), n, t_d=td)
    t = np.arange(n + 1) * DT
    a = td / j
    np.testing.assert_allclose(out[:, P.OMEGA_M], a * t, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out[:, P.THETA_M], 0.5 * a * t * t, rtol=1e-10, atol=1e-15)
    assert np.all(out[:, P.IQ] == 0.0)


def test_constant_motor_torque_parabola():
    # iq starts at its (reachable) reference, so the current stays constant.
    j, kt, iq = 1e-4, 0.5, 2.0
    p = plant(inertia_kgm2=j, kt_nm_per_a=kt)
    n = 1000
    out = run(p, P.initial_state(p, iq=iq), n, iq_ref=iq)
    t = np.arange(n + 1) * DT
    a = kt * iq / j
    np.testing.assert_allclose(out[:, P.IQ], iq, rtol=1e-14)
    np.testing.assert_allclose(out[:, P.OMEGA_M], a * t, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out[:, P.THETA_M], 0.5 * a * t * t, rtol=1e-10, atol=1e-15)


def test_current_loop_step_first_order():
    j, kt, iref = 1e-4, 0.5, 3.0
    p = plant(inertia_kgm2=j, kt_nm_per_a=kt, current_bandwidth_hz=2000.0)
    n = 400
    out = run(p, P.initial_state(p), n, iq_ref=iref, substeps=2)
    t = np.arange(n + 1) * DT
    wc = 2 * math.pi * 2000.0
    iq_ref_curve = iref * (1 - np.exp(-wc * t))
    w_ref = kt / j * iref * (t - (1 - np.exp(-wc * t)) / wc)
    # rel 1e-10 on iq; 1e-9 on omega (the closed form cancels early on).
    np.testing.assert_allclose(out[:, P.IQ], iq_ref_curve, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(out[:, P.OMEGA_M], w_ref, rtol=1e-9, atol=1e-10)
    # One time constant: 63.2 %.
    k = int(round(1 / wc / DT))
    assert out[k, P.IQ] == pytest.approx(iref * (1 - math.exp(-wc * k * DT)), rel=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_current_clipping(sign):
    imax = 10.0
    p = plant(current_limit_a=imax)
    n = 200
    out = run(p, P.initial_state(p), n, iq_ref=sign * 50.0)
    t = np.arange(n + 1) * DT
    wc = 2 * math.pi * 2000.0
    np.testing.assert_allclose(
        out[:, P.IQ], sign * imax * (1 - np.exp(-wc * t)), rtol=1e-10, atol=1e-14
    )
    assert np.all(np.abs(out[:, P.IQ]) <= imax)
    assert P.clip_current(50.0, imax) == imax
    assert P.clip_current(-50.0, imax) == -imax
    assert P.clip_current(3.0, imax) == 3.0


# ---------------------------------------------------------------- two-mass


def two_mass(**kw):
    base = dict(
        inertia_kgm2=1e-4,
        load_inertia_kgm2=3e-4,
        shaft_stiffness_nm_per_rad=100.0,
        kt_nm_per_a=0.5,
    )
    base.update(kw)
    return plant(**base)


def crossing_frequency(t, y):
    """Frequency [Hz] from linearly interpolated upward zero crossings."""
    idx = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return (len(tc) - 1) / (tc[-1] - tc[0])


def test_resonance_hz_formulae():
    p = two_mass()
    f_anti, f_res = P.resonance_hz(p)
    assert f_res == pytest.approx(math.sqrt(100.0 * 4e-4 / (1e-4 * 3e-4)) / (2 * math.pi))
    assert f_anti == pytest.approx(math.sqrt(100.0 / 3e-4) / (2 * math.pi))
    assert P.resonance_hz(plant()) == (math.inf, math.inf)


def test_two_mass_free_oscillation_frequency():
    p = two_mass()
    _, f_res = P.resonance_hz(p)  # 183.8 Hz
    q0 = 1e-3
    x = P.initial_state(p, theta_m=q0 * 3 / 4, theta_l=-q0 / 4)  # zero momentum and centre
    n = 3200  # 0.2 s, ~37 periods
    out = run(p, x, n)
    t = np.arange(n + 1) * DT
    twist = out[:, P.THETA_M] - out[:, P.THETA_L]
    w = 2 * math.pi * f_res
    # Closed form q(t) = q0 cos(w t); abs 1e-9 * q0 (rounding only).
    np.testing.assert_allclose(twist, q0 * np.cos(w * t), rtol=0, atol=1e-9 * q0)
    # Frequency from zero crossings: interpolation error of a sampled cosine at 87 samples per
    # period is below 1e-6 relative when averaged over the crossings.
    assert crossing_frequency(t, twist) == pytest.approx(f_res, rel=1e-6)
    # Momentum stays zero (no torque, no friction); centre of mass stays put.
    mom = 1e-4 * out[:, P.OMEGA_M] + 3e-4 * out[:, P.OMEGA_L]
    assert np.max(np.abs(mom)) < 1e-15
    # Exactly ZOH: any sub-step count gives the same answer.
    out4 = run(p, P.initial_state(p, theta_m=q0 * 3 / 4, theta_l=-q0 / 4), n, substeps=4)
    np.testing.assert_allclose(out4[:, P.THETA_M], out[:, P.THETA_M], rtol=0, atol=1e-12 * q0)


def test_two_mass_momentum_with_damping_torque_and_disturbance():
    p = two_mass(shaft_damping_nms_per_rad=0.02)
    iq, td = 2.0, -0.3
    n = 2000
    out = run(p, P.initial_state(p, iq=iq), n, iq_ref=iq, t_d=td)
    t = np.arange(n + 1) * DT
    mom = 1e-4 * out[:, P.OMEGA_M] + 3e-4 * out[:, P.OMEGA_L]
    # Total angular momentum = integral of external torques = (K_T iq + T_D) t; rel 1e-10.
    np.testing.assert_allclose(mom, (0.5 * iq + td) * t, rtol=1e-10, atol=1e-15)
    # T_D acts on the load only: with no motor torque the motor starts at rest and is only
    # pulled along through the shaft.
    out2 = run(p, P.initial_state(p), 5, t_d=0.1)
    assert out2[1, P.OMEGA_L] > 0 and abs(out2[1, P.OMEGA_M]) < 0.01 * out2[1, P.OMEGA_L]


def test_two_mass_motor_stuck_load_rings_at_anti_resonance():
    # A stuck motor (Coulomb friction above the shaft torque) leaves the load ringing alone on
    # the shaft at f_anti = sqrt(k/J_l)/(2 pi); the motor must not move at all.
    p = two_mass(coulomb_nm=1.0)
    f_anti, _ = P.resonance_hz(p)  # 91.9 Hz
    q0 = 1e-3  # shaft torque amplitude 0.1 Nm < T_c
    x = P.initial_state(p, theta_l=-q0)
    out = run(p, x, 3200, substeps=2)
    assert np.all(out[:, P.THETA_M] == 0.0)
    assert np.all(out[:, P.OMEGA_M] == 0.0)
    t = np.arange(3201) * DT
    assert crossing_frequency(t, out[:, P.THETA_L]) == pytest.approx(f_anti, rel=1e-6)
    # The hold friction is constant over a sub-step, so the load sees the motor's within-step
    # motion: a small artificial damping (documented in advance).  Measured here: amplitude
    # loss 4e-5 over 0.2 s (18 load periods) at h = 31.25 us; bound 1e-4.
    np.testing.assert_allclose(
        out[:, P.THETA_L], -q0 * np.cos(2 * math.pi * f_anti * t), rtol=0, atol=1e-4 * q0
    )


# ---------------------------------------------------------------- Coulomb friction


def test_coulomb_deceleration_stops_and_sticks():
    j, tc, w0 = 1e-4, 0.02, 100.3  # decel 200 rad/s^2, stop at t = 0.5015 s (mid-step)
    substeps = 4
    h = DT / substeps
    p = plant(inertia_kgm2=j, coulomb_nm=tc)
    n = 16000  # 1.0 s
    out = run(p, P.initial_state(p, omega_m=w0), n, substeps=substeps)
    t = np.arange(n + 1) * DT
    a = tc / j
    t_stop = w0 / a
    before = t < t_stop - DT
    # Linear ramp before the stop: friction is constant, so exact up to rounding accumulated
    # over 32000 sub-steps of ~1e-14 rad/s each: atol 1e-9 rad/s (measured 6e-11), 1e-9 rad.
    np.testing.assert_allclose(out[before, P.OMEGA_M], w0 - a * t[before], rtol=0, atol=1e-9)
    th_ref = w0 * t - 0.5 * a * t * t
    np.testing.assert_allclose(out[before, P.THETA_M], th_ref[before], rtol=0, atol=1e-9)
    # After the stop: exactly zero speed, exactly constant angle: no chatter.
    after = t > t_stop + DT
    assert np.all(out[after, P.OMEGA_M] == 0.0)
    assert np.all(out[after, P.THETA_M] == out[-1, P.THETA_M])
    assert np.all(np.diff(out[:, P.OMEGA_M]) <= 0.0)  # monotone, never reverses
    # Final angle: closed form w0^2/(2a), within the documented stop error a h^2/2 (+ rounding).
    assert abs(out[-1, P.THETA_M] - w0 * w0 / (2 * a)) <= a * h * h / 2 + 1e-12
    assert P.motor_accel(out[-1], p, 0.0, tc) == 0.0


def test_stiction_holds_below_and_breaks_away_above():
    j, kt, tc = 1e-4, 0.5, 0.05
    p = plant(inertia_kgm2=j, kt_nm_per_a=kt, coulomb_nm=tc)
    # Driving torque 0.04 Nm (current) + an oscillating disturbance: always below 0.05 Nm.
    phi, gamma = P.discretize(p, DT, 2)
    x = P.initial_state(p, theta_m=1.25)
    for i in range(2000):
        td = 0.009 * math.sin(2 * math.pi * 50 * i * DT)
        P.advance(x, phi, gamma, 2, 0.08, td, tc, 10.0)
        assert x[P.OMEGA_M] == 0.0 and x[P.THETA_M] == 1.25
    assert P.motor_accel(x, p, 0.0, tc) == 0.0
    # Above: 0.1 Nm drive breaks away at (0.1 - 0.05)/J once the current is settled.
    x = P.initial_state(p, iq=0.2)
    out = run(p, x, 400, iq_ref=0.2, substeps=2)
    t = np.arange(401) * DT
    a = (kt * 0.2 - tc) / j
    np.testing.assert_allclose(out[:, P.OMEGA_M], a * t, rtol=1e-10, atol=1e-12)
    assert P.motor_accel(P.initial_state(p, iq=0.2), p, 0.0, tc) == pytest.approx(a)
    assert P.motor_accel(P.initial_state(p, iq=-0.2), p, 0.0, tc) == pytest.approx(-a)


@pytest.mark.parametrize("substeps", [1, 2, 4])
def test_coulomb_reversal_exact_for_rigid_constant_torque(substeps):
    # Moving at +w0 against a steady -0.1 Nm disturbance with T_c = 0.02 Nm: decelerates at
    # (0.1 + 0.02)/J through zero, then accelerates at (0.1 - 0.02)/J the other way.  The
    # interpolated crossing is exact here, so the speed matches to rounding (atol 1e-9 rad/s,
    # far inside the general bound 2 T_c h / J_m); it never sticks since |T_D| > T_c.
    j, tc, td, w0 = 1e-4, 0.02, -0.1, 10.03
    p = plant(inertia_kgm2=j, coulomb_nm=tc)
    n = 400
    out = run(p, P.initial_state(p, omega_m=w0), n, t_d=td, substeps=substeps)
    t = np.arange(n + 1) * DT
    a1 = (-td + tc) / j
    a2 = (-td - tc) / j
    t0 = w0 / a1
    w_ref = np.where(t < t0, w0 - a1 * t, -a2 * (t - t0))
    np.testing.assert_allclose(out[:, P.OMEGA_M], w_ref, rtol=0, atol=1e-9)
    assert np.all(np.diff(out[:, P.OMEGA_M]) < 0.0)


def test_coulomb_stop_then_stick_with_drive_below_friction():
    # Decelerating under T_D = -0.01 Nm plus T_c = 0.02 Nm; at zero speed T_D < T_c holds it.
    j, tc, td, w0 = 1e-4, 0.02, -0.01, 3.01
    p = plant(inertia_kgm2=j, coulomb_nm=tc)
    out = run(p, P.initial_state(p, omega_m=w0), 800, t_d=td, substeps=2)
    t = np.arange(801) * DT
    a = (tc - td) / j
    stop = np.nonzero(out[:, P.OMEGA_M] == 0.0)[0][0]
    assert abs(t[stop] - w0 / a) <= DT  # stops within the period containing w0/a
    assert np.all(out[stop:, P.OMEGA_M] == 0.0)
    assert np.all(out[stop:, P.THETA_M] == out[stop, P.THETA_M])
    assert abs(out[-1, P.THETA_M] - w0 * w0 / (2 * a)) <= a * (DT / 2) ** 2 / 2 + 1e-12


# ---------------------------------------------------------------- accelerations, helpers


def test_motor_accel_matches_model():
    p = two_mass(viscous_nms=1e-3, shaft_damping_nms_per_rad=0.01, coulomb_nm=0.01)
    x = np.array([1.5, 0.2, 30.0, 0.19, 25.0])
    ts = 100.0 * 0.01 + 0.01 * 5.0
    expect_m = (0.5 * 1.5 - 1e-3 * 30.0 - ts - 0.01) / 1e-4
    assert P.motor_accel(x, p, 0.7, 0.01) == pytest.approx(expect_m, rel=1e-12)
    assert P.load_accel(x, p, 0.7, 0.01) == pytest.approx((ts + 0.7) / 3e-4, rel=1e-12)
    assert P.shaft_torque(x, p) == pytest.approx(ts, rel=1e-12)
    r = plant(inertia_kgm2=2e-4, kt_nm_per_a=0.5, coulomb_nm=0.01)
    xr = np.array([1.0, 0.0, -3.0, 0.0, -3.0])
    assert P.motor_accel(xr, r, 0.2, 0.01) == pytest.approx((0.5 + 0.2 + 0.01) / 2e-4)
    assert P.load_accel(xr, r, 0.2, 0.01) == P.motor_accel(xr, r, 0.2, 0.01)
    assert P.shaft_torque(xr, r) == 0.0


def test_motor_accel_equals_finite_difference_of_trajectory():
    # Constant torque: (w(t+dt) - w(t)) / dt is exactly the instantaneous acceleration.
    p = plant(viscous_nms=0.0)
    x = P.initial_state(p, iq=1.0, omega_m=5.0)
    a = P.motor_accel(x, p, 0.05, 0.0)
    out = run(p, x, 1, iq_ref=1.0, t_d=0.05)
    assert (out[1, P.OMEGA_M] - out[0, P.OMEGA_M]) / DT == pytest.approx(a, rel=1e-9)


def test_initial_state():
    x = P.initial_state(two_mass(), iq=1.0, theta_m=2.0, omega_m=3.0, theta_l=1.9)
    assert x.dtype == np.float64 and x.shape == (P.N_STATES,)
    assert list(x) == [1.0, 2.0, 3.0, 1.9, 3.0]
    xr = P.initial_state(plant(), theta_m=2.0, theta_l=5.0)
    assert xr[P.THETA_L] == 2.0


@settings(deadline=None, max_examples=60)
@given(
    j=st.floats(1e-5, 1e-3),
    tc=st.floats(1e-3, 0.1),
    td_frac=st.floats(-0.95, 0.95),
    w0=st.floats(-50.0, 50.0),
    substeps=st.integers(1, 4),
)
def test_stops_and_never_chatters(j, tc, td_frac, w0, substeps):
    # Any constant drive below T_c: the speed goes monotonically to exactly zero, never changes
    # sign, and once stopped the rotor stays put exactly.
    td = td_frac * tc
    p = plant(inertia_kgm2=j, coulomb_nm=tc)
    t_stop = j * abs(w0) / (tc - abs(td)) if w0 != 0 else 0.0
    n = int(t_stop / DT) + 40
    if n > 4000:
        return
    out = run(p, P.initial_state(p, omega_m=w0), n, t_d=td, substeps=substeps)
    w = out[:, P.OMEGA_M]
    assert np.all(w * np.sign(w0) >= 0.0)
    assert np.all(np.abs(np.diff(w)) <= np.abs(w[:-1]) + 1e-12)
    k = np.nonzero(w == 0.0)[0][0]
    # The speed reaches zero in the step that contains t_stop, or one step later when
    # t_stop is a whole number of steps and the rounding of the accumulated decrements
    # leaves a residual of a few ulp (w0 = 1, j = 1e-5, T_c = 1 mNm, T_d = 0.95 T_c:
    # t_stop = 0.2 s = 3200 steps, stopped at step 3201).
    assert k * DT <= t_stop + 2 * DT
    assert np.all(w[k:] == 0.0) and np.all(out[k:, P.THETA_M] == out[k, P.THETA_M])


def test_jit_and_py_func_agree_exactly():
    p = two_mass(coulomb_nm=0.01, viscous_nms=1e-3, shaft_damping_nms_per_rad=0.01)
    phi, gamma = P.discretize(p, DT, 3)
    x1 = P.initial_state(p, omega_m=0.3)
    x2 = x1.copy()
    rng = np.random.default_rng(0)
    for _ in range(500):
        iq, td = rng.normal() * 0.05, rng.normal() * 0.02
        P.advance(x1, phi, gamma, 3, iq, td, 0.01, 10.0)
        P.advance.py_func(x2, phi, gamma, 3, iq, td, 0.01, 10.0)
        assert np.array_equal(x1, x2)
    assert P.motor_accel(x1, p, 0.01, 0.01) == P.motor_accel.py_func(x1, p, 0.01, 0.01)


@pytest.mark.parametrize(
    "changes",
    [
        {},  # rigid, no friction: advance_interval's own step
        {"coulomb_nm": 0.02},
        {"load_inertia_kgm2": 3e-4, "shaft_stiffness_nm_per_rad": 100.0},
    ],
)
def test_advance_interval_is_advance_bit_for_bit(changes):
    """The closed loop's entry point gives the very bits of ``advance`` (from rest, where
    the stuck test runs, and moving), for the fast path and the general one."""
    p = plant(**changes)
    phis = np.stack([P.discretize(p, DT, 3)[0], P.discretize(p, DT / 2, 2)[0]])
    gammas = np.stack([P.discretize(p, DT, 3)[1], P.discretize(p, DT / 2, 2)[1]])
    subs = (3, 2)
    xa = P.initial_state(p)
    xb = P.initial_state(p)
    rng = np.random.default_rng(1)
    for k in range(400):
        i = k % 2
        iq, td = (0.0, 0.0) if k < 3 else (rng.uniform(-12, 12), rng.uniform(-0.1, 0.1))
        tc, imax = float(p["coulomb_nm"]), float(p["current_limit_a"])
        P.advance(xa, phis[i], gammas[i], subs[i], iq, td, tc, imax)
        P.advance_interval(xb, phis, gammas, i, subs[i], iq, td, tc, imax)
        assert np.array_equal(xa, xb), k
