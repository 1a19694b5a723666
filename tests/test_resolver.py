"""Resolver signal tests: amplitude and phase of each effect, measured by exact DFT.

Sampling 64 points per carrier period over 4 whole periods makes the DFT bins for DC, the
fundamental and the 3rd harmonic exactly orthogonal, so each measured component equals the
model's to rounding: tolerance 1e-12 V (amplitudes ~2 V, 256 terms).
"""

import math

import numpy as np
import pytest

from rdc.sim import resolver as R

N_PER = 64
N_PERIODS = 4
TOL = 1e-12


def sample(p, theta, n_sin=None, n_cos=None, t0=0.0):
    f = float(p["excitation_hz"])
    n = N_PER * N_PERIODS
    t = t0 + np.arange(n) / (N_PER * f)
    vs = np.empty(n)
    vc = np.empty(n)
    for i in range(n):
        ns = 0.0 if n_sin is None else n_sin[i]
        nc = 0.0 if n_cos is None else n_cos[i]
        vs[i], vc[i] = R.resolver_signals(t[i], theta, p, ns, nc)
    return t, vs, vc


def component(t, v, f, k):
    """(amplitude, phase [rad]) of the term a sin(2 pi k f t + phase); k=0: the mean."""
    if k == 0:
        return float(np.mean(v)), 0.0
    w = 2 * math.pi * k * f * t
    i = 2 * np.mean(v * np.sin(w))
    q = 2 * np.mean(v * np.cos(w))
    return math.hypot(i, q), math.atan2(q, i)


def test_excitation_is_pure_reference():
    p = R.resolver_params(excitation_hz=8000.0, excitation_v=5.0, harmonic=0.2, phase_shift_deg=40)
    for t in np.linspace(0, 1e-3, 37):
        assert R.excitation(t, p) == pytest.approx(5.0 * math.sin(2 * math.pi * 8000 * t), abs=TOL)


@pytest.mark.parametrize("pole_pairs", [1, 3])
@pytest.mark.parametrize("theta", [0.3, 1.2, 2.5, -0.7, 40.0])
def test_zero_noise_identity_ideal(pole_pairs, theta):
    p = R.resolver_params(pole_pairs=pole_pairs, excitation_v=6.0, ratio=0.5)
    t, vs, vc = sample(p, theta)
    c = np.sin(2 * math.pi * 8000.0 * t)
    e = pole_pairs * theta
    np.testing.assert_allclose(vs, 3.0 * c * math.sin(e), rtol=0, atol=TOL)
    np.testing.assert_allclose(vc, 3.0 * c * math.cos(e), rtol=0, atol=TOL)
    # sin^2 + cos^2 of the demodulated amplitudes = (r A)^2 whatever the angle.
    a_s, _ = component(t, vs, 8000.0, 1)
    a_c, _ = component(t, vc, 8000.0, 1)
    assert a_s**2 + a_c**2 == pytest.approx(9.0, abs=1e-11)


def test_noise_is_added_exactly():
    p = R.resolver_params(noise_v_rms=0.01)
    rng = np.random.default_rng(1)
    ns, nc = R.noise_samples(rng, p, N_PER * N_PERIODS)
    _, vs0, vc0 = sample(p, 0.9)
    _, vs, vc = sample(p, 0.9, ns, nc)
    np.testing.assert_allclose(vs - vs0, ns, rtol=0, atol=1e-15)
    np.testing.assert_allclose(vc - vc0, nc, rtol=0, atol=1e-15)


def test_noise_samples_statistics():
    p = R.resolver_params(noise_v_rms=0.02)
    ns, nc = R.noise_samples(np.random.default_rng(7), p, 20000)
    assert ns.shape == (20000,) and nc.shape == (20000,)
    # Relative standard error of an RMS estimate from n samples is 1/sqrt(2n) = 0.5 %: 5 sigma.
    for v in (ns, nc):
        assert math.sqrt(np.mean(v * v)) == pytest.approx(0.02, rel=0.025)
        assert abs(np.mean(v)) < 5 * 0.02 / math.sqrt(20000)
    assert abs(np.corrcoef(ns, nc)[0, 1]) < 5 / math.sqrt(20000)
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    z = R.noise_samples(rng, R.resolver_params(), 5)
    assert np.all(z[0] == 0) and np.all(z[1] == 0)
    assert rng.bit_generator.state == state


@pytest.mark.parametrize("phi_deg", [0.0, 25.0, -60.0, 170.0])
def test_carrier_phase_shift(phi_deg):
    p = R.resolver_params(phase_shift_deg=phi_deg, excitation_v=4.0, ratio=0.5)
    theta = 0.6  # sin and cos both positive
    t, vs, vc = sample(p, theta)
    a_s, ph_s = component(t, vs, 8000.0, 1)
    a_c, ph_c = component(t, vc, 8000.0, 1)
    assert a_s == pytest.approx(2.0 * math.sin(theta), abs=TOL)
    assert a_c == pytest.approx(2.0 * math.cos(theta), abs=TOL)
    d = lambda a: math.remainder(a - math.radians(phi_deg), 2 * math.pi)  # noqa: E731
    assert abs(d(ph_s)) < 1e-12 and abs(d(ph_c)) < 1e-12


def test_amplitude_imbalance_on_cos_only():
    theta = 0.4
    t, vs0, vc0 = sample(R.resolver_params(), theta)
    t, vs, vc = sample(R.resolver_params(amplitude_imbalance=0.05), theta)
    np.testing.assert_allclose(vs, vs0, rtol=0, atol=0)
    assert component(t, vc, 8000.0, 1)[0] == pytest.approx(
        1.05 * component(t, vc0, 8000.0, 1)[0], abs=TOL
    )


@pytest.mark.parametrize("quad_deg", [2.0, -5.0])
def test_quadrature_error(quad_deg):
    q = math.radians(quad_deg)
    p = R.resolver_params(quadrature_deg=quad_deg)  # r A = 2 V
    for e in [0.0, -q, 1.0, 2.9]:
        t, vs, vc = sample(p, e)
        i_c = 2 * np.mean(vc * np.sin(2 * math.pi * 8000.0 * t))  # signed in-phase amplitude
        i_s = 2 * np.mean(vs * np.sin(2 * math.pi * 8000.0 * t))
        assert i_s == pytest.approx(2.0 * math.sin(e), abs=TOL)
        assert i_c == pytest.approx(2.0 * math.cos(e + q), abs=TOL)
    # At p theta = -quad the COS winding peaks (its electrical zero moved by quad).
    _, _, vc = sample(p, -q)
    assert np.max(np.abs(vc)) == pytest.approx(2.0, abs=1e-3)


def test_dc_offsets():
    p = R.resolver_params(offset_sin_v=0.03, offset_cos_v=-0.02, phase_shift_deg=10)
    t, vs, vc = sample(p, 1.0)
    assert component(t, vs, 8000.0, 0)[0] == pytest.approx(0.03, abs=TOL)
    assert component(t, vc, 8000.0, 0)[0] == pytest.approx(-0.02, abs=TOL)
    assert component(t, vs, 8000.0, 1)[0] == pytest.approx(2.0 * math.sin(1.0), abs=TOL)


def test_third_carrier_harmonic():
    phi = 20.0
    p = R.resolver_params(harmonic=0.1, phase_shift_deg=phi)
    theta = 0.8
    t, vs, vc = sample(p, theta)
    a1, ph1 = component(t, vs, 8000.0, 1)
    a3, ph3 = component(t, vs, 8000.0, 3)
    assert a1 == pytest.approx(2.0 * math.sin(theta), abs=TOL)
    assert a3 == pytest.approx(0.1 * 2.0 * math.sin(theta), abs=TOL)
    assert math.remainder(ph3 - 3 * math.radians(phi), 2 * math.pi) == pytest.approx(0, abs=1e-11)
    assert component(t, vc, 8000.0, 3)[0] == pytest.approx(0.2 * math.cos(theta), abs=TOL)
    assert component(t, vs, 8000.0, 2)[0] == pytest.approx(0.0, abs=TOL)
    assert R.carrier(0.0, R.resolver_params(harmonic=0.1)) == 0.0


def test_pole_pairs_electrical_angle():
    p = R.resolver_params(pole_pairs=4)
    t, vs, vc = sample(p, math.pi / 8)  # electrical 90 deg
    assert component(t, vs, 8000.0, 1)[0] == pytest.approx(2.0, abs=TOL)
    assert component(t, vc, 8000.0, 1)[0] == pytest.approx(0.0, abs=TOL)


def test_record_layout():
    p = R.resolver_params()
    assert p.dtype == R.RESOLVER_DTYPE
    assert all(R.RESOLVER_DTYPE[n] == np.float64 for n in R.RESOLVER_DTYPE.names)
    assert p["excitation_hz"] == 8000.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("pole_pairs", 0),
        ("pole_pairs", 1.5),
        ("pole_pairs", True),
        ("excitation_hz", 0.0),
        ("excitation_v", -1.0),
        ("ratio", 0.0),
        ("phase_shift_deg", 400.0),
        ("amplitude_imbalance", -1.0),
        ("offset_sin_v", math.nan),
        ("offset_cos_v", math.inf),
        ("quadrature_deg", 91.0),
        ("harmonic", -0.1),
        ("noise_v_rms", -0.01),
    ],
)
def test_validation_names_field_and_value(field, value):
    with pytest.raises(ValueError, match=field) as exc:
        R.resolver_params(**{field: value})
    assert repr(value) in str(exc.value) and "allowed" in str(exc.value)


def test_jit_and_py_func_agree():
    p = R.resolver_params(
        pole_pairs=3, phase_shift_deg=12, amplitude_imbalance=0.01, quadrature_deg=1.0,
        harmonic=0.05, offset_sin_v=0.01, offset_cos_v=-0.02,
    )  # fmt: skip
    for t, th in [(0.0, 0.0), (1.3e-4, 2.0), (0.77, -31.0)]:
        a = R.resolver_signals(t, th, p, 0.001, -0.002)
        b = R.resolver_signals.py_func(t, th, p, 0.001, -0.002)
        assert a == pytest.approx(b, abs=1e-15)
        assert R.excitation(t, p) == pytest.approx(R.excitation.py_func(t, p), abs=1e-15)
