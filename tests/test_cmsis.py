"""Bit-exactness of firmware_model.cmsis atan2 ports vs CMSIS-DSP, and converter error bounds.

For atan2: jitted == pure-Python path (every helper's ``.py_func``) == big-int oracle
(tests/ref_cmsis.py) == ``cmsisdsp``.  For the converters: error vs the exact conversion
within the documented bound.
"""

import contextlib
import itertools
import math
from fractions import Fraction

import cmsisdsp as dsp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numba import njit
from numba.core.dispatcher import Dispatcher

import firmware_model.cmsis as c

import ref_cmsis as ref
from corpus import EDGE16, EDGE32

I16_MIN, I16_MAX = -(2**15), 2**15 - 1
I32_MIN, I32_MAX = -(2**31), 2**31 - 1
i16 = st.integers(I16_MIN, I16_MAX)
i32 = st.integers(I32_MIN, I32_MAX)
HYP = settings(deadline=None, max_examples=1000)

# Documented converter bounds, in angle LSB (2*pi/2^32 rad).
BOUND_Q29 = Fraction(1, 2) + Fraction(1, 2**28)
BOUND_Q13 = Fraction(1, 2) + Fraction(1, 2**17)


# --- helpers -----------------------------------------------------------------------------


@contextlib.contextmanager
def pure_python():
    """Swap every numba dispatcher in firmware_model.cmsis for its ``.py_func`` so that a
    ``.py_func`` call runs the whole call tree in Python (numpy int64 scalars), with
    numpy overflow turned into an error."""
    saved = {n: o for n, o in vars(c).items() if isinstance(o, Dispatcher)}
    try:
        for n, o in saved.items():
            setattr(c, n, o.py_func)
        with np.errstate(over="raise"):
            yield
    finally:
        for n, o in saved.items():
            setattr(c, n, o)


def py_call(name, *args):
    """``c.<name>.py_func(*args)`` with the whole call tree in pure Python."""
    f = getattr(c, name).py_func
    with pure_python():
        return int(f(*args))


def py_atan2_q31(y, x):
    return py_call("atan2_q31", y, x)


def py_atan2_q15(y, x):
    return py_call("atan2_q15", y, x)


@njit(cache=True)
def _vec_atan2_q31(ys, xs):
    out = np.empty(ys.shape[0], dtype=np.int64)
    for i in range(ys.shape[0]):
        out[i] = c.atan2_q31(ys[i], xs[i])
    return out


@njit(cache=True)
def _vec_atan2_q15(ys, xs):
    out = np.empty(ys.shape[0], dtype=np.int64)
    for i in range(ys.shape[0]):
        out[i] = c.atan2_q15(ys[i], xs[i])
    return out


@njit(cache=True)
def _vec_q29(vs):
    out = np.empty(vs.shape[0], dtype=np.int64)
    for i in range(vs.shape[0]):
        out[i] = c.rad_q2_29_to_angle(vs[i])
    return out


@njit(cache=True)
def _vec_q13(vs):
    out = np.empty(vs.shape[0], dtype=np.int64)
    for i in range(vs.shape[0]):
        out[i] = c.rad_q2_13_to_angle(vs[i])
    return out


def _cmsis(fn, ys, xs):
    return np.array(
        [fn(int(y), int(x))[1] for y, x in zip(ys.tolist(), xs.tolist(), strict=True)], np.int64
    )


def _edge_pairs(edge):
    pairs = [(y, x) for y, x in itertools.product(edge, edge) if (y, x) != (0, 0)]
    ys = np.array([p[0] for p in pairs], dtype=np.int64)
    xs = np.array([p[1] for p in pairs], dtype=np.int64)
    return ys, xs


def _random_inputs(bits, seed):
    """~110k (y, x) pairs: full-range uniform, small magnitudes, log-uniform magnitudes,
    near the axes and near the diagonals (|y| ~ |x|), never (0, 0)."""
    rng = np.random.default_rng(seed)
    lo, hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    ys, xs = [], []
    n = 40_000  # full range
    ys.append(rng.integers(lo, hi, n, endpoint=True))
    xs.append(rng.integers(lo, hi, n, endpoint=True))
    n = 20_000  # small magnitudes
    ys.append(rng.integers(-300, 300, n, endpoint=True))
    xs.append(rng.integers(-300, 300, n, endpoint=True))
    n = 10_000  # log-uniform magnitudes, random signs
    for out in (ys, xs):
        mag = np.floor(2.0 ** rng.uniform(0, bits - 1, n)).astype(np.int64)
        out.append(np.clip(mag * rng.choice([-1, 1], n), lo, hi))
    n = 20_000  # near an axis: one full-range coordinate, the other tiny
    big = rng.integers(lo, hi, n, endpoint=True)
    small = rng.integers(-40, 40, n, endpoint=True)
    swap = rng.random(n) < 0.5
    ys.append(np.where(swap, big, small))
    xs.append(np.where(swap, small, big))
    n = 20_000  # near a diagonal: y = +-x + small
    x = rng.integers(lo, hi, n, endpoint=True)
    y = np.clip(x * rng.choice([-1, 1], n) + rng.integers(-40, 40, n, endpoint=True), lo, hi)
    ys.append(y)
    xs.append(x)
    ys = np.concatenate(ys).astype(np.int64)
    xs = np.concatenate(xs).astype(np.int64)
    keep = (ys != 0) | (xs != 0)
    return ys[keep], xs[keep]


# --- constants ---------------------------------------------------------------------------


def _round(f):
    return math.floor(f + Fraction(1, 2))


def test_constants():
    assert c.ATAN2_COEFS_Q31.tolist() == ref.COEFS_Q31
    assert c.ATAN2_COEFS_Q15.tolist() == ref.COEFS_Q15
    assert c.PI_Q29 == _round(ref.PI * 2**29) and c.PIHALF_Q29 == _round(ref.PI * 2**28)
    assert c.PI_Q13 == _round(ref.PI * 2**13) and c.PIHALF_Q13 == _round(ref.PI * 2**12)
    assert c.K29 == _round(2**61 / ref.PI) and c.K29 < 2**60
    assert c.K29 == c.K29_HI * 2**30 + c.K29_LO and 0 <= c.K29_LO < 2**30
    assert c.K13 == _round(2**49 / ref.PI) and c.K13 < 2**48
    # the documented constant errors behind the converter error budgets
    assert abs(c.K29 - 2**61 / ref.PI) < Fraction(376, 1000) + Fraction(1, 1000)
    assert abs(c.K13 - 2**49 / ref.PI) < Fraction(83, 1000)


# --- atan2: edge corpus ------------------------------------------------------------------


@pytest.mark.parametrize(
    "bits,fn,vec,py,oracle,cm",
    [
        (32, c.atan2_q31, _vec_atan2_q31, py_atan2_q31, ref.atan2_q31, dsp.arm_atan2_q31),
        (16, c.atan2_q15, _vec_atan2_q15, py_atan2_q15, ref.atan2_q15, dsp.arm_atan2_q15),
    ],
    ids=["q31", "q15"],
)
def test_atan2_edge_corpus(bits, fn, vec, py, oracle, cm):
    ys, xs = _edge_pairs(EDGE32 if bits == 32 else EDGE16)
    got = vec(ys, xs)
    want = _cmsis(cm, ys, xs)
    bad = np.flatnonzero(got != want)
    assert bad.size == 0, [(ys[i], xs[i], got[i], want[i]) for i in bad[:10]]
    for y, x, g in zip(ys.tolist(), xs.tolist(), got.tolist(), strict=True):
        assert oracle(y, x) == g, (y, x)
        assert py(y, x) == g, (y, x)
    # scalar call from Python, with numpy int32/int16 scalars too (py_func wrap trap)
    t = np.int32 if bits == 32 else np.int16
    for y, x, g in list(zip(ys.tolist(), xs.tolist(), got.tolist(), strict=True))[::37]:
        assert fn(y, x) == g
        assert fn(t(y), t(x)) == g
        assert py(t(y), t(x)) == g


# --- atan2: random -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "bits,vec,py,oracle,cm",
    [
        (32, _vec_atan2_q31, py_atan2_q31, ref.atan2_q31, dsp.arm_atan2_q31),
        (16, _vec_atan2_q15, py_atan2_q15, ref.atan2_q15, dsp.arm_atan2_q15),
    ],
    ids=["q31", "q15"],
)
def test_atan2_random(bits, vec, py, oracle, cm):
    ys, xs = _random_inputs(bits, seed=20240531 + bits)
    assert ys.size >= 100_000
    got = vec(ys, xs)
    want = _cmsis(cm, ys, xs)
    bad = np.flatnonzero(got != want)
    assert bad.size == 0, [(ys[i], xs[i], got[i], want[i]) for i in bad[:10]]
    # slower paths on a spread-out subset
    for i in range(0, ys.size, 25):
        y, x = int(ys[i]), int(xs[i])
        assert oracle(y, x) == got[i], (y, x)
        assert py(y, x) == got[i], (y, x)


# --- atan2: hypothesis -------------------------------------------------------------------


@HYP
@given(y=i32, x=i32)
def test_atan2_q31_hypothesis(y, x):
    assume((y, x) != (0, 0))
    want = dsp.arm_atan2_q31(y, x)[1]
    assert c.atan2_q31(y, x) == want
    assert py_atan2_q31(y, x) == want
    assert ref.atan2_q31(y, x) == want


@HYP
@given(y=i16, x=i16)
def test_atan2_q15_hypothesis(y, x):
    assume((y, x) != (0, 0))
    want = dsp.arm_atan2_q15(y, x)[1]
    assert c.atan2_q15(y, x) == want
    assert py_atan2_q15(y, x) == want
    assert ref.atan2_q15(y, x) == want


# --- atan2: special cases ----------------------------------------------------------------


def test_atan2_origin_returns_zero():
    assert c.atan2_q31(0, 0) == 0 and py_atan2_q31(0, 0) == 0 and ref.atan2_q31(0, 0) == 0
    assert c.atan2_q15(0, 0) == 0 and py_atan2_q15(0, 0) == 0 and ref.atan2_q15(0, 0) == 0
    # CMSIS itself flags (0, 0) as an error (ARM_MATH_NANINF) and leaves the value unset.
    assert dsp.arm_atan2_q31(0, 0)[0] != 0
    assert dsp.arm_atan2_q15(0, 0)[0] != 0


def test_atan2_axes_and_quadrants():
    m31, m15 = I32_MAX, I16_MAX
    assert c.atan2_q31(0, 5) == 0 and c.atan2_q31(0, -5) == c.PI_Q29
    assert c.atan2_q31(5, 0) == c.PIHALF_Q29 and c.atan2_q31(-5, 0) == -c.PIHALF_Q29
    assert c.atan2_q15(0, 5) == 0 and c.atan2_q15(0, -5) == c.PI_Q13
    assert c.atan2_q15(5, 0) == c.PIHALF_Q13 and c.atan2_q15(-5, 0) == -c.PIHALF_Q13
    # MIN is handled as -MAX (saturating negation)
    assert c.atan2_q31(I32_MIN, m31) == c.atan2_q31(-m31, m31) == -c.atan2_q31(m31, m31)
    assert c.atan2_q15(I16_MIN, m15) == c.atan2_q15(-m15, m15) == -c.atan2_q15(m15, m15)


@pytest.mark.parametrize(
    "fn,lo,hi",
    [(c.atan2_q31, I32_MIN, I32_MAX), (c.atan2_q15, I16_MIN, I16_MAX)],
    ids=["q31", "q15"],
)
def test_atan2_out_of_range_raises(fn, lo, hi):
    for y, x in [(hi + 1, 1), (1, hi + 1), (lo - 1, 1), (1, lo - 1)]:
        with pytest.raises(ValueError, match="int"):
            fn(y, x)
        with pytest.raises(ValueError, match="int"):
            fn.py_func(y, x)


# --- converters --------------------------------------------------------------------------


def _max_err(got, vs, frac_bits):
    return max(
        abs(ref.angle_error(int(g), int(v), frac_bits)) for g, v in zip(got, vs, strict=True)
    )


def test_rad_q2_13_to_angle_exhaustive():
    vs = np.arange(I16_MIN, I16_MAX + 1, dtype=np.int64)
    got = _vec_q13(vs)
    assert got.min() >= I32_MIN and got.max() <= I32_MAX
    assert _max_err(got, vs, 13) <= BOUND_Q13
    for v in vs[::97].tolist() + [I16_MIN, -1, 0, 1, I16_MAX]:
        assert py_call("rad_q2_13_to_angle", v) == got[v - I16_MIN]
    assert c.rad_q2_13_to_angle(0) == 0
    assert c.rad_q2_13_to_angle(c.PIHALF_Q13) == 2**30 + 3045
    assert c.rad_q2_13_to_angle(c.PI_Q13) == -(2**31) + 6090  # Q13 pi is above pi: wraps


def test_rad_q2_29_to_angle_bound():
    rng = np.random.default_rng(29)
    special = [0, 1, -1, c.PIHALF_Q29, -c.PIHALF_Q29, c.PI_Q29, -c.PI_Q29, c.PI_Q29 + 1]
    vs = np.concatenate(
        [
            np.array(sorted(set(EDGE32 + special)), dtype=np.int64),
            rng.integers(I32_MIN, I32_MAX, 100_000, endpoint=True),
            rng.integers(-c.PI_Q29, c.PI_Q29, 20_000, endpoint=True),
        ]
    ).astype(np.int64)
    got = _vec_q29(vs)
    assert got.min() >= I32_MIN and got.max() <= I32_MAX
    assert _max_err(got, vs, 29) <= BOUND_Q29
    for v, g in list(zip(vs.tolist(), got.tolist(), strict=True))[::101]:
        assert py_call("rad_q2_29_to_angle", v) == g
    assert c.rad_q2_29_to_angle(0) == 0
    assert c.rad_q2_29_to_angle(c.PIHALF_Q29) == 2**30 + 1  # Q29 pi/2 is 0.47 LSB high
    assert c.rad_q2_29_to_angle(c.PI_Q29) == -(2**31)  # pi -> -2^31 (wrapped)
    assert c.rad_q2_29_to_angle(-c.PI_Q29) == -(2**31)


@settings(deadline=None, max_examples=300)
@given(v=i32)
def test_rad_q2_29_to_angle_hypothesis(v):
    g = c.rad_q2_29_to_angle(v)
    assert abs(ref.angle_error(int(g), v, 29)) <= BOUND_Q29
    assert py_call("rad_q2_29_to_angle", v) == g


def test_converters_out_of_range_raise():
    for v in (I32_MAX + 1, I32_MIN - 1):
        with pytest.raises(ValueError, match="v must be"):
            c.rad_q2_29_to_angle(v)
    for v in (I16_MAX + 1, I16_MIN - 1):
        with pytest.raises(ValueError, match="v must be"):
            c.rad_q2_13_to_angle(v)


def test_atan2_then_convert_matches_float_atan2():
    """Chain sanity: CMSIS atan2 + converter vs float atan2.  Measured accuracy, not a
    spec (200k random pairs): Q31 polynomial within 3.9 Q2.29 LSB = 5.4 angle LSB; Q15 within
    2.9 Q2.13 LSB.  The asserted limits leave margin over those measurements."""
    rng = np.random.default_rng(7)
    ys = rng.integers(I32_MIN + 1, I32_MAX, 2000, endpoint=True)
    xs = rng.integers(I32_MIN + 1, I32_MAX, 2000, endpoint=True)
    ang = _vec_q29(_vec_atan2_q31(ys, xs))
    exact = np.arctan2(ys.astype(float), xs.astype(float)) / (2 * np.pi) * 2.0**32
    err = (ang - exact + 2.0**31) % 2.0**32 - 2.0**31
    assert np.max(np.abs(err)) < 8  # angle LSB; measured 5.4
    ys16, xs16 = (ys >> 16), (xs >> 16)
    keep = (ys16 != 0) | (xs16 != 0)
    ang = _vec_q13(_vec_atan2_q15(ys16[keep], xs16[keep]))
    exact = np.arctan2(ys16[keep].astype(float), xs16[keep].astype(float)) / (2 * np.pi) * 2**32
    err = (ang - exact + 2.0**31) % 2.0**32 - 2.0**31
    assert np.max(np.abs(err)) < 4 * 2**18 / np.pi  # 4 Q2.13 LSB; measured 2.9
