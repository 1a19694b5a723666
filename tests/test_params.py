"""The parameter compiler: quantised gains, bandwidth placement, register scales, bad input."""

import math

import numpy as np
import pytest
import synth
from fwcfg import fw_config
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from firmware_model.gains import MANTISSA_MAX, MANTISSA_MIN, SHIFT_MAX, GainError, gain
from firmware_model.params import (
    BW_PER_OMEGA_N,
    compile_params,
    derived_gains,
    tracking_response,
    velocity_to_reg,
)

TWO_PI = 2.0 * math.pi
HYP = settings(deadline=None, max_examples=60)

# (register, key in Compiled.gains, requested SI value from the config)
GAIN_SPECS = [
    ("kp", "kp", lambda c: derived_gains(c)[0]),
    ("ki", "ki", lambda c: derived_gains(c)[1]),
    ("kii", "kii", lambda c: derived_gains(c)[2]),
    ("kff", "kt_over_j", lambda c: c.kt_over_j_est),
    ("kvp", "velocity_kvp", lambda c: c.velocity_kvp),
    ("kvi", "velocity_kvi", lambda c: c.velocity_kvi),
    ("kx", "amp_nominal", lambda c: c.amp_nominal),
]


def f3db_hz(kp, ki):
    """-3 dB frequency of equation (1) [Hz], with numpy.

    ``|H(jw)|^2 = (ki^2 + kp^2 w^2) / ((ki - w^2)^2 + kp^2 w^2) = 1/2`` is the quadratic
    ``u^2 - (2 ki + kp^2) u - ki^2 = 0`` in ``u = w^2``; its one positive root.
    """
    u = np.roots([1.0, -(2.0 * ki + kp * kp), -ki * ki])
    u = float(max(u.real))
    w = math.sqrt(u)
    s = 1j * w
    mag = abs(np.polyval([kp, ki], s) / np.polyval([1.0, kp, ki], s))
    assert mag == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-12)
    return w / TWO_PI


def mantissa_bits(m):
    return abs(int(m)).bit_length()


configs = st.builds(
    fw_config,
    isr_hz=st.sampled_from([8000.0, 16000.0, 20000.0, 32000.0]),
    rdc=st.sampled_from(["traditional", "observer"]),
    bandwidth_hz=st.floats(25.0, 1500.0),
    # 0 or >= 0.01: much tinier fractions put the K_II pole at z = 1 within float precision,
    # which the compiler refuses (reported as a bad firmware.bandwidth_hz).
    kii_fraction=st.one_of(st.just(0.0), st.floats(0.01, 1.0)),
    feedforward=st.floats(0.2, 2.0),
    kt_over_j_est=st.floats(10.0, 1e5),
    velocity_kvp=st.floats(1e-3, 10.0),
    velocity_kvi=st.one_of(st.just(0.0), st.floats(0.1, 500.0)),
    pole_pairs=st.integers(1, 8),
    amp_nominal=st.floats(0.2, 1.0),
    excitation_hz=st.just(8000.0),
)


def _fix_excitation(cfg):
    cfg.excitation_hz = cfg.isr_hz / 2.0 if cfg.isr_hz != 8000.0 else 8000.0
    return cfg


@HYP
@given(configs)
def test_quantised_gains_within_mantissa_precision(cfg):
    """Reported SI gains vs requested: relative error <= 2^-b, b = bits of the mantissa.

    Derivation: ``m = round(g 2^s)`` so ``|m 2^-s - g| <= 2^-(s+1)``; with
    ``|m| >= 2^(b-1)``, ``|g_q - g| <= 2^-(s+1) <= |g_q| 2^-b``.  For ``amp_nominal`` the
    gain is ``1/(pi a)``, and the relative error of the reported ``a`` is
    ``|g - g_q| / |g_q| <= 2^-b`` as well.  Plus 8 ulp for the float conversions back to SI.
    The compiler must use the full mantissa: ``b == 31`` unless the shift is at its maximum.
    """
    cfg = _fix_excitation(cfg)
    c = compile_params(cfg)
    for reg, key, requested in GAIN_SPECS:
        want = requested(cfg)
        got = c.gains[key]
        m, s = int(c.params[reg + "_m"]), int(c.params[reg + "_s"])
        if want == 0.0 or (reg in ("kii", "kff") and cfg.rdc != "observer"):
            assert m == 0 and got == 0.0, (reg, m, got)
            continue
        b = mantissa_bits(m)
        assert b == 31 or s == SHIFT_MAX, (reg, m, s)
        assert MANTISSA_MIN <= abs(m) <= MANTISSA_MAX
        tol = 2.0**-b + 8 * np.finfo(float).eps
        ref = want if reg == "kx" else got
        assert abs(got - want) <= tol * abs(ref), (reg, want, got, b)
        # The register itself is the integer-unit gain of the module docstring (ideal).
        assert abs(m * 2.0**-s - c.ideal[reg]) <= 2.0 ** -(s + 1) * (1 + 1e-12), reg
    assert c.gains["kt_over_j_ff"] == pytest.approx(
        c.gains["kt_over_j"] * (cfg.feedforward if cfg.rdc == "observer" else 0.0), rel=1e-15
    )


def test_register_scale_factors():
    """The integer gains are the SI gains times the documented per-ISR scale factors."""
    cfg = fw_config(isr_hz=16000.0, pole_pairs=3, current_scale_a=20.0)
    c = compile_params(cfg)
    T = 1.0 / cfg.isr_hz
    kp, ki, kii = derived_gains(cfg)
    per_rad = 2.0**32 / TWO_PI
    expect = {
        "kp": kp * T * 2**16,
        "ki": ki * T**2 * 2**16,
        "kii": kii * T**3 * 2**16,
        "kff": cfg.kt_over_j_est * cfg.feedforward * 3 * T**2 * per_rad * 2**16 * 20.0 / 2**15,
        "kvp": cfg.velocity_kvp * TWO_PI * cfg.isr_hz / (2**32 * 3) * 2**15 / 20.0,
        "kx": 1.0 / (math.pi * cfg.amp_nominal),
    }
    for reg, g in expect.items():
        assert c.ideal[reg] == pytest.approx(g, rel=1e-14), reg
    assert c.ideal["kvi"] == pytest.approx(expect["kvp"] * cfg.velocity_kvi * T * 2**16, rel=1e-14)
    # gain() applies m 2^-s with round half up.
    m, s = int(c.params["kp_m"]), int(c.params["kp_s"])
    for e in (-(2**31), -12345, -1, 0, 1, 777, 2**31 - 1):
        assert gain(e, m, s) == math.floor(e * m / 2**s + 0.5)
    # velocity_to_reg is the inverse of the vel scale: 1000 rpm mechanical.
    w = 1000.0 * TWO_PI / 60.0
    v = velocity_to_reg(w, cfg)
    lsb_per_isr = w * 3 / cfg.isr_hz * per_rad
    assert v == round(lsb_per_isr * 2**16)
    assert c.scales["vel_rad_s"] * v == pytest.approx(w, rel=1e-9)
    assert c.params["i_lim"] == round(cfg.current_limit_a / 20.0 * 2**15)


def discrete_response(f_hz, kp, ki, kii, isr_hz):
    """``P_RD / P_RES`` of the loop as implemented, from the state space of ``synth.loop_matrices``.

    The reference angle enters the error exactly like the ``u_e`` injection, and the ``p``
    output is ``P[k+1]``, so ``H(z) = (C (zI - A)^-1 B + D)[p, e] / z``.  Independent of
    ``params.tracking_response`` (which it cross-checks).
    """
    T = 1.0 / isr_hz
    s16 = 2.0**16
    a_m, b_m, c_m, d_m = synth.loop_matrices(kp * T * s16, ki * T * T * s16, kii * T**3 * s16)
    z = np.exp(2j * math.pi * np.atleast_1d(np.asarray(f_hz, float)) * T)
    m = z[:, None, None] * np.eye(3) - a_m
    x = np.linalg.solve(m, np.broadcast_to(b_m[:, 0], (z.size, 3))[..., None])[..., 0]
    return (x @ c_m[2] + d_m[2, 0]) / z


def f3db_discrete_hz(kp, ki, kii, isr_hz):
    """First frequency where the implemented loop's ``|H|`` falls to 1/sqrt(2) [Hz] (brentq)."""
    target = 1.0 / math.sqrt(2.0)
    f = np.linspace(1.0, isr_hz / 2.0, 2000)
    mag = np.abs(discrete_response(f, kp, ki, kii, isr_hz))
    i = int(np.argmax(mag < target))
    assert i > 0
    return brentq(
        lambda x: abs(discrete_response(x, kp, ki, kii, isr_hz)[0]) - target,
        f[i - 1],
        f[i],
        xtol=1e-12,
        rtol=1e-14,
    )


@settings(deadline=None, max_examples=40)
@given(
    bw=st.floats(25.0, 1500.0),
    isr=st.sampled_from([8000.0, 16000.0, 32000.0]),
    rdc=st.sampled_from(["traditional", "observer"]),
    frac=st.sampled_from([0.0, 0.125, 0.5]),
)
def test_bandwidth_placement(bw, isr, rdc, frac):
    """The -3 dB frequency of the loop *as implemented*, with the reported (quantised) gains,
    equals ``bandwidth_hz`` (the placement documented in ``firmware_model.params``: the
    forward-Euler loop at the ISR rate, with ``K_IIRD`` in observer mode, is -3 dB there).

    Tolerance: the reported gains differ from the placed ones by at most 2^-31 relative
    (31-bit mantissas); the elasticities ``d ln f3 / d ln k`` are measured by finite
    differences (relative step 1e-6), so ``|d ln f3| <= sum |elasticity| * 2^-31``, plus
    1e-6 relative for the compiler's own bisection tolerance (``|h - 1/sqrt 2| <= 1e-6``
    there, divided by ``|d|H|/d ln f|`` which is > 0.1 at -3 dB; conservative: 1e-5).
    Also the loop is critically placed (``kp^2 = 4 ki``) and, for reference, the continuous
    equation (1) with the same gains is -3 dB below ``bandwidth_hz`` (forward Euler raises the
    bandwidth) but within 40 % of it (the documented difference is ~11 % at 600 Hz / 16 kHz).
    """
    if bw > isr / 10.0:
        bw = isr / 10.0
    cfg = fw_config(
        isr_hz=isr, excitation_hz=isr / 2.0, rdc=rdc, bandwidth_hz=bw, kii_fraction=frac
    )
    c = compile_params(cfg)
    kp, ki, kii = c.gains["kp"], c.gains["ki"], c.gains["kii"]
    f3 = f3db_discrete_hz(kp, ki, kii, isr)
    elast = []
    for i in range(3):
        g = [kp, ki, kii]
        if g[i] == 0.0:
            continue
        g[i] *= 1.0 + 1e-6
        elast.append(abs(math.log(f3db_discrete_hz(*g, isr) / f3)) / 1e-6)
    tol = sum(elast) * 2.0**-31 + 1e-5
    assert abs(f3 - bw) <= tol * bw, (f3, bw, elast)
    assert kp * kp == pytest.approx(4.0 * ki, rel=4 * 2.0**-31)
    # Cross-check against the compiler's own discrete response (same equation, other code).
    want = tracking_response([0.3 * bw, bw, 3.0 * bw], kp, ki, kii, isr)
    got = discrete_response([0.3 * bw, bw, 3.0 * bw], kp, ki, kii, isr)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-12)
    f3c = f3db_hz(kp, ki) if kii == 0.0 else None
    if f3c is not None:
        assert 0.6 * bw < f3c < bw


def test_bw_per_omega_n():
    # Equation (1) at zeta = 1 (kp = 2, ki = 1, omega_n = 1): omega_3dB = sqrt(3 + sqrt 10).
    assert BW_PER_OMEGA_N == pytest.approx(f3db_hz(2.0, 1.0) * TWO_PI, rel=1e-12)


def test_explicit_gains_override_placement():
    c = compile_params(fw_config(rdc="observer", kp=1000.0, ki=2.0e5, kii=3.0e6))
    assert c.gains["kp"] == pytest.approx(1000.0, rel=2**-30)
    assert c.gains["ki"] == pytest.approx(2.0e5, rel=2**-30)
    assert c.gains["kii"] == pytest.approx(3.0e6, rel=2**-30)
    t = compile_params(fw_config(rdc="traditional", kii=3.0e6))
    assert t.params["kii_m"] == 0 and t.params["kff_m"] == 0


# --- bad input ---------------------------------------------------------------------------


def _raises(field, value, *fragments, **kw):
    """compile_params(fw_config(**kw)) raises GainError naming ``field`` and ``value``
    (``"<field> = <value!r>: ..."``), with a non-empty allowed range containing ``fragments``."""
    with pytest.raises(GainError) as ei:
        compile_params(fw_config(**kw))
    e = ei.value
    msg = str(e)
    assert e.field == field, msg
    assert msg.startswith(f"{field} = {value!r}"), msg
    assert e.value == value or (value != value and e.value != e.value), msg  # nan == nan
    assert e.allowed and msg.endswith(e.allowed), msg
    for frag in fragments:
        assert frag in msg, (frag, msg)
    return e


def _si_range(per_unit):
    """The representable range of a gain in SI, formatted as the compiler states it."""
    lo = MANTISSA_MIN * 2.0**-SHIFT_MAX / per_unit
    hi = MANTISSA_MAX / per_unit
    return lo, hi, f"{lo:.4g}..{hi:.4g}"


T16 = 1.0 / 16000.0
ANGLE_PER_RAD = 2.0**32 / TWO_PI
KVP_PER_UNIT = TWO_PI * 16000.0 / 2.0**32 * 2.0**15 / 20.0  # pp = 1, I_FS = 20 A
# (setting, field, integer units per SI unit, unit text, other settings)
QUANTISED = [
    ("velocity_kvp", "velocity_kvp", KVP_PER_UNIT, "[A s/rad]", {"velocity_kvi": 0.0}),
    (
        "kt_over_j_est",
        "kt_over_j_est * feedforward",
        T16**2 * ANGLE_PER_RAD * 2.0**16 * 20.0 / 2.0**15,
        "[rad/s^2/A]",
        {"rdc": "observer", "feedforward": 1.0},
    ),
    (
        "velocity_kvi",
        "velocity_kvi",
        0.25 * KVP_PER_UNIT * T16 * 2.0**16,
        "[1/s]",
        {"velocity_kvp": 0.25},
    ),
]


@pytest.mark.parametrize("key,field,per_unit,unit,other", QUANTISED, ids=[q[0] for q in QUANTISED])
def test_gain_too_large_or_quantised_to_zero(key, field, per_unit, unit, other):
    """A gain outside the mantissa/shift range (``|m| <= 2^31 - 1`` at shift >= 0, ``|m| >=
    128`` at shift <= 62, gains.py) raises GainError with the range in SI: just inside both
    ends compiles, beyond them (too large, or so small it would quantise to zero) raises."""
    lo, hi, text = _si_range(per_unit)
    compile_params(fw_config(**{**other, key: 0.999 * hi}))
    compile_params(fw_config(**{**other, key: 1.01 * lo}))
    for bad in (1.01 * hi, 1e30, math.inf, 0.99 * lo, 1e-30):
        _raises(field, bad, f"representable range {text} {unit}", **{**other, key: bad})


@pytest.mark.parametrize(
    "kw,field,value,frag",
    [
        ({"kp": 1.0e6}, "kp", 1.0e6, "2 * isr_hz = 32000"),
        ({"kp": 3000.0, "ki": 1.0e12}, "ki", 1.0e12, "stable"),
        ({"kp": 3000.0, "ki": 1.0e-15}, "ki", 1.0e-15, ""),
        ({"rdc": "observer", "kp": 3000.0, "ki": 2e6, "kii": 1e15}, "kii", 1e15, ""),
        ({"rdc": "observer", "kii": 1e-320}, "kii", 1e-320, ""),
        ({"kp": math.nan, "ki": 2e6}, "kp", math.nan, ""),
    ],
)
def test_loop_gain_out_of_range(kw, field, value, frag):
    """K_P, K_I, K_II outside what the ISR-rate loop can use (K_P T >= 2, an unstable or
    marginal loop, a K_II that underflows to zero) raise GainError naming that setting."""
    _raises(field, value, frag, **kw)


def test_tiny_kp_names_kp():
    _raises("kp", 1e-20, kp=1e-20)


def test_kt_over_j_must_be_positive():
    _raises("kt_over_j_est", -5.0, "> 0", kt_over_j_est=-5.0)


def test_current_limit():
    _raises("current_limit_a", 25.0, "20.0 A", current_limit_a=25.0)
    _raises("current_limit_a", 0.0, "0 < limit", current_limit_a=0.0)
    _raises("current_limit_a", 1e-6, "A", current_limit_a=1e-6)
    c = compile_params(fw_config(current_limit_a=19.9995))
    assert c.params["i_lim"] == 32767


def test_current_limit_equal_to_scale_is_allowed():
    """Documented: at most current_scale_a (full scale, held at 32767)."""
    c = compile_params(fw_config(current_limit_a=20.0, current_scale_a=20.0))
    assert c.params["i_lim"] == 32767


@pytest.mark.parametrize(
    "ex", [7000.0, 5000.0, 3000.0, 32000.0, 24000.0, 4000.0, 16000.0 / 65, 16000.0 / 64]
)
def test_excitation_not_integer_divisor(ex):
    """Not an integer divisor of the ISR rate, or one the demodulator cannot use (the
    compiler allows isr_hz / excitation_hz of 1 or 2 only)."""
    _raises("excitation_hz", ex, "isr_hz / excitation_hz", excitation_hz=ex)


def test_excitation_divisors_accepted():
    for m in (1, 2):
        c = compile_params(fw_config(isr_hz=16000.0, excitation_hz=16000.0 / m))
        assert c.params["n_phases"] == m


@pytest.mark.parametrize("pp", [0, -1, 33, 100, 2.5, 1.0, True])
def test_bad_pole_pairs(pp):
    _raises("pole_pairs", pp, "1..32", pole_pairs=pp)


@pytest.mark.parametrize(
    "key,value,allowed",
    [
        ("rdc", "obs", "['observer', 'traditional']"),
        ("rdc", "Observer", "['observer', 'traditional']"),
        ("angle", "atan", "['cmsis_q15', 'cmsis_q31', 'cordic']"),
        ("error", "cross_product", "['atan2', 'cross']"),
    ],
)
def test_bad_mode_names(key, value, allowed):
    _raises(f"{key}", value, allowed, **{key: value})


@pytest.mark.parametrize(
    "kw,field,value,frag",
    [
        ({"cordic_iterations": 0}, "cordic_iterations", 0, "1..30"),
        ({"cordic_iterations": 31}, "cordic_iterations", 31, "1..30"),
        ({"adc_bits": 7}, "adc_bits", 7, "8..16"),
        ({"adc_bits": 17}, "adc_bits", 17, "8..16"),
        ({"samples_per_isr": 3}, "samples_per_isr", 3, "1, 2, 4, 8, 16"),
        (
            {"samples_per_isr": 2, "isr_hz": 8000.0, "excitation_hz": 8000.0},
            "samples_per_isr",
            2,
            "isr_hz == excitation_hz",
        ),
        ({"dc_shift": 0}, "dc_shift", 0, "1..20"),
        ({"dc_shift": 21}, "dc_shift", 21, "1..20"),
        ({"tracking_fault_deg": 180.0}, "tracking_fault_deg", 180.0, "0 < deg < 180"),
        ({"tracking_fault_deg": 0.0}, "tracking_fault_deg", 0.0, "0 < deg < 180"),
    ],
)
def test_other_bad_settings(kw, field, value, frag):
    _raises(field, value, frag, **kw)


@pytest.mark.parametrize(
    "kw", [{"velocity_kvp": 1e-320}, {"rdc": "observer", "kt_over_j_est": 1e-320}]
)
def test_subnormal_gain_raises_gain_error(kw):
    with pytest.raises(GainError):
        compile_params(fw_config(**kw))


def test_placement_uses_explicit_kii():
    """An observer with an explicit kii = 0 is placed like the traditional loop."""
    trad = compile_params(fw_config(rdc="traditional", bandwidth_hz=450.0))
    obs = compile_params(fw_config(rdc="observer", bandwidth_hz=450.0, kii=0.0))
    assert obs.params["kp_m"] == trad.params["kp_m"]
    assert obs.params["ki_m"] == trad.params["ki_m"]
    assert obs.params["kp_s"] == trad.params["kp_s"]
    assert obs.params["ki_s"] == trad.params["ki_s"]


@pytest.mark.parametrize(
    "key,bad,other",
    [
        ("amp_nominal", 1e-12, {}),
        ("amp_nominal", 1e20, {}),
        ("kt_over_j_est", 1e-300, {"decoupling": True, "rdc": "traditional"}),
        ("velocity_kvp", 1e-300, {"velocity_kvi": 0.0}),
        ("velocity_kvi", 1e-300, {}),
        ("decoupling_filter_hz", 1e-300, {"decoupling": True}),
        ("kp", 1e6, {"ki": 1e6}),
    ],
)
def test_gain_error_states_the_fields_own_range(key, bad, other):
    """GainError names the compiler's own field and the range of that field that it can
    represent (lo, hi), the other settings as they are: just inside both ends compiles."""
    with pytest.raises(GainError) as ei:
        compile_params(fw_config(**other, **{key: bad}))
    e = ei.value
    assert e.field == key and e.value == bad and (e.lo is not None or e.hi is not None)
    for edge, inside in ((e.lo, 1.001), (e.hi, 0.999)):
        if edge is not None and edge > 0 and math.isfinite(edge * inside):
            compile_params(fw_config(**other, **{key: edge * inside}))


@pytest.mark.parametrize("bw,isr", [(10.0, 100000.0), (10.0, 16000.0), (3999.0, 16000.0)])
def test_tracking_model_is_well_conditioned_near_z_1(bw, isr):
    """The one loop model (polynomials in z - 1) agrees with the state-space oracle to 1e-12
    even where the loop's poles and the frequency sit next to z = 1 (the expanded
    polynomial in z lost ~7 digits there)."""
    for rdc, frac in (("traditional", 0.0), ("observer", 0.125)):
        c = compile_params(
            fw_config(
                isr_hz=isr, excitation_hz=isr / 2, rdc=rdc, bandwidth_hz=bw, kii_fraction=frac
            )
        )
        g = c.gains
        f = np.array([0.1 * bw, bw, 3 * bw])
        want = discrete_response(f, g["kp"], g["ki"], g["kii"], isr)
        assert np.allclose(tracking_response(f, g["kp"], g["ki"], g["kii"], isr), want, rtol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 4, 8, 16])
@pytest.mark.parametrize("t0_us", [0.0, 15.625, 40.0, 62.0])
def test_sample_offsets_are_every_sample_offset(n, t0_us):
    from firmware_model.params import sample_offset, sample_offsets

    T = 1.0 / 16000.0
    got = sample_offsets(16000.0, n, t0_us)
    assert got == tuple(sample_offset(t0_us * 1e-6, j, n, T) for j in range(n))
    assert all(0.0 <= t < T for t in got)


def test_params_reexports_the_split_modules():
    from firmware_model import comp_params, loop_model, params, sampling, scales

    assert params.tracking_response is loop_model.tracking_response
    assert params.derived_gains is loop_model.derived_gains
    assert params.demod_reference is sampling.demod_reference
    assert params.register_scales is scales.register_scales
    assert params.compensation_on is comp_params.compensation_on
