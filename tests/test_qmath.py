"""Bit-exactness of firmware_model.qmath: jitted == .py_func == big-int oracle == CMSIS-DSP."""

import itertools
import math

import cmsisdsp as dsp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import firmware_model.qmath as q

import ref_qmath as ref
from corpus import EDGE16, EDGE32

i16 = st.integers(-(2**15), 2**15 - 1)
i32 = st.integers(-(2**31), 2**31 - 1)
i64 = st.integers(-(2**62), 2**62)
HYP = settings(deadline=None, max_examples=300)

BINARY_Q15 = ["add_q15", "sub_q15", "mul_q15"]
BINARY_Q31 = ["add_q31", "sub_q31", "mul_q31", "rmul_q31", "angle_diff", "angle_add"]
UNARY_Q31 = ["neg_q31", "abs_q31"]
ANY_INT = ["sat16", "sat32", "wrap32"]


def _ref(name):
    if name == "angle_add":
        return lambda a, b: ref.wrap32(a + b)
    return getattr(ref, name)


def _check(name, *args):
    f = getattr(q, name)
    want = _ref(name)(*args)
    got = f(*args)
    assert int(got) == want, (name, args, got, want)
    assert int(f.py_func(*args)) == want, (name, args, "py_func")
    # numpy scalar inputs must not change the result (int32 wrap trap in py_func)
    if all(-(2**31) <= a < 2**31 for a in args):
        np_args = [np.int32(a) for a in args]
        assert int(f(*np_args)) == want
        assert int(f.py_func(*np_args)) == want


@pytest.mark.parametrize("name", BINARY_Q15)
def test_binary_q15_edge(name):
    for a, b in itertools.product(EDGE16, EDGE16):
        _check(name, a, b)


@pytest.mark.parametrize("name", BINARY_Q31)
def test_binary_q31_edge(name):
    for a, b in itertools.product(EDGE32, EDGE32):
        _check(name, a, b)


@pytest.mark.parametrize("name", UNARY_Q31)
def test_unary_q31_edge(name):
    for a in EDGE32:
        _check(name, a)


@pytest.mark.parametrize("name", ANY_INT)
def test_saturate_wrap_edge(name):
    vals = EDGE32 + [
        2**31,
        -(2**31) - 1,
        2**32,
        2**32 + 5,
        -(2**32) - 7,
        2**62,
        -(2**62),
        2**63 - 1,
    ]
    vals += [-(2**63)]
    for a in vals:
        _check(name, a)


@pytest.mark.parametrize("name", BINARY_Q15)
@HYP
@given(a=i16, b=i16)
def test_binary_q15_hyp(name, a, b):
    _check(name, a, b)


@pytest.mark.parametrize("name", BINARY_Q31)
@HYP
@given(a=i32, b=i32)
def test_binary_q31_hyp(name, a, b):
    _check(name, a, b)


@pytest.mark.parametrize("name", UNARY_Q31)
@HYP
@given(a=i32)
def test_unary_q31_hyp(name, a):
    _check(name, a)


@pytest.mark.parametrize("name", ANY_INT)
@HYP
@given(a=i64)
def test_saturate_wrap_hyp(name, a):
    _check(name, a)


# ---- shifts -----------------------------------------------------------------


def test_shifts_edge():
    for x in EDGE32 + [2**40 + 3, -(2**40) - 3, 2**61, -(2**61)]:
        for n in (0, 1, 2, 7, 15, 16, 30, 31, 32, 62):
            assert q.shr_round(x, n) == ref.shr_round(x, n)
            assert q.shr_round.py_func(x, n) == ref.shr_round(x, n)
            assert q.shr_floor(x, n) == ref.shr_floor(x, n)
            assert q.shr_floor.py_func(x, n) == ref.shr_floor(x, n)
    for x in EDGE32:
        for n in range(32):
            assert q.shl_sat32(x, n) == ref.shl_sat32(x, n)
            assert q.shl_sat32.py_func(x, n) == ref.shl_sat32(x, n)
    for x in EDGE16:
        for n in range(16):
            assert q.shl_sat16(x, n) == ref.shl_sat16(x, n)
            assert q.shl_sat16.py_func(x, n) == ref.shl_sat16(x, n)


@HYP
@given(x=st.integers(-(2**61), 2**61), n=st.integers(0, 62))
def test_shr_round_hyp(x, n):
    assert q.shr_round(x, n) == ref.shr_round(x, n) == q.shr_round.py_func(x, n)


@HYP
@given(x=i32, n=st.integers(0, 31))
def test_shl_sat32_hyp(x, n):
    assert q.shl_sat32(x, n) == ref.shl_sat32(x, n) == q.shl_sat32.py_func(x, n)


@pytest.mark.parametrize(
    "fn,n", [(q.shr_round, -1), (q.shr_round, 63), (q.shr_floor, 64), (q.shl_sat32, 32)]
)
def test_shift_count_out_of_range(fn, n):
    with pytest.raises(ValueError, match="shift count"):
        fn(1, n)
    with pytest.raises(ValueError, match="shift count"):
        fn.py_func(1, n)


# ---- conversions ------------------------------------------------------------

FLOATS = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    -0.5,
    1 - 2**-31,
    -1 + 2**-31,
    2**-31,
    -(2**-31),
    2**-32,
    -(2**-32),
    3 * 2**-33,
    1e-12,
    123.0,
    -123.0,
    math.inf,
    -math.inf,
    0.999999,
    1 - 2**-16,
]


def test_to_q_edge():
    for x in FLOATS:
        assert q.to_q31(x) == ref.to_q(x, 31, -(2**31), 2**31 - 1), x
        assert q.to_q15(x) == ref.to_q(x, 15, -(2**15), 2**15 - 1), x
        assert q.to_q31.py_func(x) == q.to_q31(x)
        assert q.to_q15.py_func(x) == q.to_q15(x)


@HYP
@given(x=st.floats(-2.0, 2.0, allow_nan=False))
def test_to_q_hyp(x):
    assert q.to_q31(x) == ref.to_q(x, 31, -(2**31), 2**31 - 1) == q.to_q31.py_func(x)
    assert q.to_q15(x) == ref.to_q(x, 15, -(2**15), 2**15 - 1) == q.to_q15.py_func(x)


@HYP
@given(a=i32)
def test_round_trip_q31(a):
    assert q.to_q31(q.from_q31(a)) == a


@HYP
@given(a=i16)
def test_round_trip_q15(a):
    assert q.to_q15(q.from_q15(a)) == a


@pytest.mark.parametrize("fn", [q.to_q15, q.to_q31, q.rad_to_angle])
def test_nan_is_an_error(fn):
    with pytest.raises(ValueError, match="NaN|not finite"):
        fn(float("nan"))
    with pytest.raises(ValueError, match="NaN|not finite"):
        fn.py_func(float("nan"))


def test_binary_angles():
    assert q.rad_to_angle(0.0) == 0
    assert q.rad_to_angle(math.pi / 2) == 2**30
    assert q.rad_to_angle(-math.pi / 2) == -(2**30)
    assert q.rad_to_angle(math.pi) == -(2**31)  # +pi and -pi are the same angle
    assert q.rad_to_angle(2 * math.pi * 1000 + 0.25) == q.rad_to_angle(0.25)
    assert q.angle_diff(2**31 - 1, -(2**31)) == -1  # across the wrap
    assert q.angle_diff(-(2**31), 2**31 - 1) == 1
    assert abs(q.angle_to_rad(q.rad_to_angle(1.0)) - 1.0) < 2 * math.pi / 2**32


# ---- CMSIS-DSP oracle: 100k random inputs per function plus the edge corpus --------

N_RANDOM = 100_000


def _random_pairs(bits, n, seed):
    rng = np.random.default_rng(seed)
    dt = np.int16 if bits == 16 else np.int32
    info = np.iinfo(dt)
    a = rng.integers(info.min, info.max, n, endpoint=True, dtype=np.int64)
    b = rng.integers(info.min, info.max, n, endpoint=True, dtype=np.int64)
    # a tenth near the rails, where saturation happens
    k = n // 10
    a[:k] = rng.choice([info.min, info.min + 1, info.max, info.max - 1], k)
    b[k : 2 * k] = rng.choice([info.min, info.max], k)
    edge = EDGE16 if bits == 16 else EDGE32
    ea, eb = zip(*itertools.product(edge, edge), strict=True)
    a = np.concatenate([a, np.array(ea, dtype=np.int64)]).astype(dt)
    b = np.concatenate([b, np.array(eb, dtype=np.int64)]).astype(dt)
    return a, b


def _apply(fn, *arrays):

    return _vectorize(fn)(*arrays)


_VEC_CACHE = {}


def _vectorize(fn):
    from numba import njit

    if fn not in _VEC_CACHE:
        if fn in (q.neg_q31, q.abs_q31):

            @njit
            def v1(a):
                out = np.empty(a.size, np.int64)
                for i in range(a.size):
                    out[i] = fn(a[i])
                return out

            _VEC_CACHE[fn] = v1
        else:

            @njit
            def v2(a, b):
                out = np.empty(a.size, np.int64)
                for i in range(a.size):
                    out[i] = fn(a[i], b[i])
                return out

            _VEC_CACHE[fn] = v2
    return _VEC_CACHE[fn]


@pytest.mark.parametrize(
    "ours,theirs,bits",
    [
        (q.add_q15, dsp.arm_add_q15, 16),
        (q.sub_q15, dsp.arm_sub_q15, 16),
        (q.mul_q15, dsp.arm_mult_q15, 16),
        (q.add_q31, dsp.arm_add_q31, 32),
        (q.sub_q31, dsp.arm_sub_q31, 32),
        (q.mul_q31, dsp.arm_mult_q31, 32),
    ],
)
def test_cmsis_binary(ours, theirs, bits):
    a, b = _random_pairs(bits, N_RANDOM, seed=bits)
    want = np.asarray(theirs(a, b)).astype(np.int64)
    got = _apply(ours, a, b)
    bad = np.flatnonzero(got != want)
    assert bad.size == 0, (
        f"first mismatch a={a[bad[0]]} b={b[bad[0]]}: {got[bad[0]]} != {want[bad[0]]}"
    )


@pytest.mark.parametrize(
    "ours,theirs", [(q.neg_q31, dsp.arm_negate_q31), (q.abs_q31, dsp.arm_abs_q31)]
)
def test_cmsis_unary(ours, theirs):
    a, _ = _random_pairs(32, N_RANDOM, seed=7)
    want = np.asarray(theirs(a)).astype(np.int64)
    got = _apply(ours, a)
    bad = np.flatnonzero(got != want)
    assert bad.size == 0, f"first mismatch a={a[bad[0]]}: {got[bad[0]]} != {want[bad[0]]}"
