"""firmware_model.trig: bit-exactness (jitted == .py_func == big-int oracle) and accuracy.

Accuracy bound (derived in the firmware_model.trig docstring): Q31 error <= 1.03 LSB
(table rounding 0.5 + 0.5 |sin d|, final rounding 0.5, sin(d) and 1 - cos(d)
approximations <= 0.021).  Q15 = Q31 rounded: <= 0.5 + 1.03 / 2^16 LSB, except where
the exact value exceeds 32767.5 / 32768 and the result saturates to 32767 (<= 1 LSB).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from firmware_model.trig import (
    ONE_SIXTH_Q32,
    PI_Q29,
    SIN_TABLE,
    TRIG_Q15_BOUND_LSB,
    TRIG_Q31_BOUND_LSB,
    _sin_cos_q15_kernel,
    _sin_cos_q31_kernel,
    sin_cos_q15,
    sin_cos_q31,
)

import ref_cordic as ref
from corpus import EDGE32

i32 = st.integers(-(2**31), 2**31 - 1)
HYP = settings(deadline=None, max_examples=500)


def corpus_angles():
    """Edge corpus, every sector edge and centre with neighbours, and the axes."""
    vals = set(EDGE32)
    for k in range(1024):
        base = k << 22
        for off in (-1, 0, 1, (1 << 21) - 1, 1 << 21, (1 << 21) + 1):
            vals.add(ref.wrap32(base + off))
    return sorted(vals)


CORPUS = corpus_angles()


def test_tables_exact():
    assert [int(v) for v in SIN_TABLE] == ref.sin_table()
    assert SIN_TABLE.dtype == np.int32 and not SIN_TABLE.flags.writeable
    assert PI_Q29 == ref.pi_q29() == 1686629713
    assert ONE_SIXTH_Q32 == ref.round_div(2**32, 6)
    assert max(SIN_TABLE) < 2**31 - 1 and min(SIN_TABLE) > -(2**31)


def _check(angle):
    want31 = ref.sin_cos_q31(angle)
    want15 = ref.sin_cos_q15(angle)
    for f, want in ((_sin_cos_q31_kernel, want31), (_sin_cos_q15_kernel, want15)):
        got = f(angle, SIN_TABLE)
        assert tuple(int(v) for v in got) == want, (f, angle, got, want)
        got = f.py_func(np.int32(angle), SIN_TABLE)
        assert tuple(int(v) for v in got) == want, (f, angle, "py_func", got, want)
    assert tuple(sin_cos_q31(angle)) == want31
    assert tuple(sin_cos_q15(angle)) == want15


def test_corpus_exact():
    for a in CORPUS:
        _check(a)


@HYP
@given(i32)
def test_hypothesis_exact(a):
    _check(a)


def test_modular_angle():
    # Any integer is taken modulo 2^32.
    for a in (0, 12345, -(2**31), 2**30):
        assert sin_cos_q31(a + 2**32) == sin_cos_q31(a) == sin_cos_q31(a - 2**32)


@pytest.mark.parametrize("bad", [1.5, "3", None])
def test_bad_angle(bad):
    with pytest.raises(ValueError, match="angle"):
        sin_cos_q31(bad)
    with pytest.raises(ValueError, match="angle"):
        sin_cos_q15(bad)


def test_axes_and_saturation():
    # +1.0 is not representable: it saturates to MAX; -1.0 is exact.
    assert sin_cos_q31(0) == (0, 2**31 - 1)
    assert sin_cos_q31(2**30) == (2**31 - 1, 0)
    assert sin_cos_q31(-(2**31)) == (0, -(2**31))
    assert sin_cos_q31(-(2**30)) == (-(2**31), 0)
    assert sin_cos_q15(0) == (0, 32767)
    assert sin_cos_q15(2**30) == (32767, 0)
    assert sin_cos_q15(-(2**31)) == (0, -32768)
    assert sin_cos_q15(-(2**30)) == (-32768, 0)


@njit(cache=True)
def _errors(angles, table):
    """Worst |error| of the Q31 sine, Q31 cosine [Q31 LSB] and of the Q15 results
    [Q15 LSB] outside and inside the saturation zone, vs math.sin / math.cos."""
    w31 = 0.0
    w15 = 0.0
    w15_sat = 0.0
    for j in range(angles.size):
        a = angles[j]
        x = np.float64(a) * (2.0 * math.pi / 4294967296.0)
        s, c = _sin_cos_q31_kernel(a, table)
        s15, c15 = _sin_cos_q15_kernel(a, table)
        for v31, v15, t in ((s, s15, math.sin(x)), (c, c15, math.cos(x))):
            w31 = max(w31, abs(np.float64(v31) - t * 2.0**31))
            e15 = abs(np.float64(v15) - t * 2.0**15)
            if t * 2.0**15 > 32767.5:
                w15_sat = max(w15_sat, e15)
            else:
                w15 = max(w15, e15)
    return w31, w15, w15_sat


def test_accuracy():
    rng = np.random.default_rng(7)
    angles = np.concatenate(
        [
            np.array(CORPUS, dtype=np.int64),
            rng.integers(-(2**31), 2**31, 1 << 20),
            # dense near 90 deg and 0 deg (saturation zones)
            np.arange(2**30 - (1 << 24), 2**30 + (1 << 24), 4099, dtype=np.int64),
            np.arange(-(1 << 24), 1 << 24, 4099, dtype=np.int64),
        ]
    )
    w31, w15, w15_sat = _errors(angles, SIN_TABLE)
    assert w31 <= TRIG_Q31_BOUND_LSB, w31
    assert w15 <= TRIG_Q15_BOUND_LSB, w15
    assert w15_sat <= 1.0, w15_sat
    # Not vacuous: the table and final roundings really do add up to about 1 LSB.
    assert w31 > 0.9
