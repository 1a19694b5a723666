"""firmware_model.cordic: bit-exactness (jitted == .py_func == big-int oracle) and accuracy.

Accuracy bound (derived, asserted for every iteration count n = 1..30)
---------------------------------------------------------------------
Let ``phi_i`` be the direction of the integer vector before micro-rotation i
(after pre-rotation ``|phi_0| <= 90 deg``), ``a_i = atan(2^-i)`` exactly and
``t_i = ATAN_TABLE[i]`` its rounded value.  A micro-rotation turns the vector
by ``-sign(phi_i) a_i`` exactly, and the floors of ``>> i`` then move it by
``delta`` with each component in (-1, 0], ``|delta| < sqrt(2)``, which turns it
by ``eps_i <= 1.0001 * sqrt(2) / |v_(i+1)|`` rad.  After normalisation
``|v_0| > 2^30`` and ``|v_(i+1)| >= K_(i+1) * 2^30 - 100``; step 0 is exact
(``eps_0 = 0``).  Using ``a_(i-1) <= 2 a_i``, induction gives
``|phi_n| <= a_(n-1) + E_n`` with ``E_n = sum_(i<n) eps_i``, and since the true
angle is ``z_n + phi_n + sum d_i (a_i - t_i) - sum (signed eps_i)``:

    |angle - atan2(y, x)| <= a_(n-1) + sum_(i<n) |a_i - t_i| + 2 E_n      [rad -> LSB]

plus 1e-3 LSB for the float reference.  The magnitude of the exact chain (same
decisions) is ``K_n |v| cos(psi)``, ``|psi| <= a_(n-1) + 2 E_n``; the floors
perturb ``x_n`` by at most ``sum |delta| * K_n/K_(i+1) <= 2.33 (n - 1)``
(normalised units, so at most that in input units), and the de-normalisation
rounds (0.5):

    K_n |v| cos(min(pi/2, a_(n-1) + 2 E_n)) - 2.33 (n-1) - 0.5  <=  magnitude
                                             <=  K_n |v| + 2.33 (n-1) + 0.5
"""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from firmware_model.cordic import (
    ATAN_TABLE,
    INV_GAIN_Q31,
    MAX_ITERATIONS,
    _atan2_cordic_kernel,
    atan2_cordic,
    cordic_gain,
    cordic_inv_gain_q31,
)
from rdc.analysis.cordic_table import cordic_table

import ref_cordic as ref
from corpus import EDGE32

i32 = st.integers(-(2**31), 2**31 - 1)
iters = st.integers(1, MAX_ITERATIONS)
HYP = settings(deadline=None, max_examples=400)
LSB_PER_RAD = 2.0**31 / math.pi
ITERATIONS = range(1, MAX_ITERATIONS + 1)


def angle_bound_lsb(n):
    """The derived worst-case angle error bound for n iterations [LSB] (module docstring)."""
    table_err = sum(abs(math.atan(2.0**-i) * LSB_PER_RAD - int(ATAN_TABLE[i])) for i in range(n))
    return (math.atan(2.0 ** -(n - 1)) + 2.0 * _eps_sum(n)) * LSB_PER_RAD + table_err + 1e-3


def _eps_sum(n):
    """E_n = sum_(i<n) eps_i [rad]."""
    return sum(1.0001 * math.sqrt(2.0) / (ref.gain(i + 1) * 2.0**30 - 100.0) for i in range(1, n))


def magnitude_bounds(y, x, n):
    v = math.hypot(x, y)
    k = ref.gain(n)
    psi = min(math.pi / 2, math.atan(2.0 ** -(n - 1)) + 2.0 * _eps_sum(n))
    slack = 2.33 * (n - 1) + 0.5 + 1e-6 * k * v
    return k * v * math.cos(psi) - slack, k * v + slack


def angle_error_lsb(angle, y, x):
    e = angle - math.atan2(y, x) * LSB_PER_RAD
    return abs((e + 2.0**31) % 2.0**32 - 2.0**31)


def _check_exact(y, x, n, py_func=True):
    want = ref.atan2_cordic(y, x, n)
    got = _atan2_cordic_kernel(y, x, n, ATAN_TABLE)
    assert tuple(int(v) for v in got) == want, (y, x, n, got, want)
    if py_func:
        got_py = _atan2_cordic_kernel.py_func(np.int32(y), np.int32(x), n, ATAN_TABLE)
        assert tuple(int(v) for v in got_py) == want, (y, x, n, "py_func", got_py, want)
    return want


# ---- tables and constants ---------------------------------------------------------------


def test_atan_table_exact():
    assert [int(v) for v in ATAN_TABLE[:4]] == [0x20000000, 0x12E4051E, 0x09FB385B, 0x051111D4]
    assert [int(v) for v in ATAN_TABLE] == ref.atan_table(MAX_ITERATIONS)
    assert ATAN_TABLE.dtype == np.int32 and not ATAN_TABLE.flags.writeable


def test_gain_and_inverse():
    assert cordic_gain(30) == pytest.approx(1.6467602581, abs=1e-10)
    assert cordic_gain(1) == pytest.approx(math.sqrt(2.0), rel=1e-15)
    for n in ITERATIONS:
        assert cordic_inv_gain_q31(n) == ref.inv_gain_q31(n) == int(INV_GAIN_Q31[n - 1])
        assert abs(cordic_inv_gain_q31(n) - 2.0**31 / cordic_gain(n)) <= 0.5 + 1e-3


# ---- bit-exactness ----------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 16, 29, 30])
def test_edge_corpus_jit_equals_oracle(n):
    """All pairs of the edge corpus (0, +-1, MIN, MIN+1, MAX, MAX-1, powers of two and
    neighbours): jitted == oracle; .py_func too for n in (1, 30)."""
    py = n in (1, 30)
    for y, x in itertools.product(EDGE32, EDGE32):
        _check_exact(y, x, n, py_func=py)


@HYP
@given(i32, i32, iters)
def test_hypothesis_full_range(y, x, n):
    _check_exact(y, x, n)


@HYP
@given(st.integers(-(2**15), 2**15 - 1), st.integers(-(2**15), 2**15 - 1), iters)
def test_hypothesis_q15_range(y, x, n):
    _check_exact(y, x, n)


def test_zero_vector():
    for n in ITERATIONS:
        assert tuple(atan2_cordic(0, 0, n)) == (0, 0)
        assert tuple(_atan2_cordic_kernel.py_func(0, 0, n, ATAN_TABLE)) == (0, 0)


def test_pi_wraps_to_min():
    # Any result at or above +pi is returned wrapped; the exact +pi is -2^31.
    for n in ITERATIONS:
        a, _ = atan2_cordic(0, -(2**31), n)
        assert -(2**31) <= a <= 2**31 - 1
        assert angle_error_lsb(a, 0, -(2**31)) <= angle_bound_lsb(n)


@pytest.mark.parametrize("bad", [0, 31, -1, 100])
def test_bad_iterations(bad):
    with pytest.raises(ValueError, match=rf"iterations.*1\.\.30.*{bad}"):
        atan2_cordic(1, 1, bad)
    with pytest.raises(ValueError, match="iterations"):
        cordic_gain(bad)
    with pytest.raises(ValueError, match="iterations"):
        cordic_inv_gain_q31(bad)
    with pytest.raises(ValueError, match="iterations"):
        _atan2_cordic_kernel(1, 1, bad, ATAN_TABLE)


def test_bad_inputs():
    with pytest.raises(ValueError, match="y"):
        atan2_cordic(2**31, 0, 10)
    with pytest.raises(ValueError, match="x"):
        atan2_cordic(0, -(2**31) - 1, 10)
    with pytest.raises(ValueError, match="iterations"):
        atan2_cordic(1, 1, 2.5)


# ---- accuracy ---------------------------------------------------------------------------


@njit(cache=True)
def _angles(ys, xs, n, table):
    out = np.empty(ys.size, dtype=np.int64)
    for j in range(ys.size):
        out[j], _m = _atan2_cordic_kernel(ys[j], xs[j], n, table)
    return out


def _circle(n_angles, radius):
    th = 2.0 * np.pi * (np.arange(n_angles) + 0.5) / n_angles
    x = np.clip(np.floor(radius * np.cos(th) + 0.5), -(2**31), 2**31 - 1).astype(np.int64)
    y = np.clip(np.floor(radius * np.sin(th) + 0.5), -(2**31), 2**31 - 1).astype(np.int64)
    return y, x


def _inputs():
    rng = np.random.default_rng(20260101)
    full_y, full_x = _circle(1 << 16, 2.0**31 - 1)
    rnd_y = rng.integers(-(2**31), 2**31, 1 << 14)
    rnd_x = rng.integers(-(2**31), 2**31, 1 << 14)
    sm_y, sm_x = _circle(1 << 15, 2.0**14)
    edge = np.array(EDGE32[::3], dtype=np.int64)
    ed_y, ed_x = (a.ravel() for a in np.meshgrid(edge, edge))
    ys = np.concatenate([full_y, rnd_y, ed_y])
    xs = np.concatenate([full_x, rnd_x, ed_x])
    keep = (ys != 0) | (xs != 0)
    return (ys[keep], xs[keep]), (sm_y, sm_x)


_INPUTS = None


def _worst(n):
    global _INPUTS
    if _INPUTS is None:
        (ys, xs), (sy, sx) = _inputs()
        ref_full = np.array(
            [math.atan2(y, x) for y, x in zip(ys.tolist(), xs.tolist(), strict=True)]
        )
        ref_small = np.array(
            [math.atan2(y, x) for y, x in zip(sy.tolist(), sx.tolist(), strict=True)]
        )
        _INPUTS = (ys, xs, ref_full * LSB_PER_RAD), (sy, sx, ref_small * LSB_PER_RAD)
    out = []
    for ys, xs, want in _INPUTS:
        e = _angles(ys, xs, n, ATAN_TABLE).astype(np.float64) - want
        out.append(float(np.max(np.abs((e + 2.0**31) % 2.0**32 - 2.0**31))))
    return out


def test_accuracy_every_iteration_count():
    """For each n = 1..30: worst error <= the derived bound (full scale, random, edge pairs,
    and radius 2^14); about one bit per iteration up to n = 24; and the sweep is not
    vacuous (it gets within a factor 2 of a_(n-1) while that term dominates)."""
    worst = {}
    for n in ITERATIONS:
        full, small = _worst(n)
        bound = angle_bound_lsb(n)
        assert full <= bound, (n, full, bound)
        assert small <= bound, (n, small, bound)
        worst[n] = max(full, small)
        if n <= 24:
            assert worst[n] >= 0.5 * math.atan(2.0 ** -(n - 1)) * LSB_PER_RAD, (n, worst[n])
    for n in range(2, 25):
        assert worst[n] <= 0.62 * worst[n - 1], (n, worst[n], worst[n - 1])
    # The word-length floor: 30 iterations reach a few LSB, not 1.
    assert 1.0 < worst[30] < 10.0


@HYP
@given(i32, i32, iters)
def test_accuracy_hypothesis(y, x, n):
    if x == 0 and y == 0:
        return
    a, m = atan2_cordic(y, x, n)
    assert -(2**31) <= a <= 2**31 - 1
    assert angle_error_lsb(a, y, x) <= angle_bound_lsb(n)
    lo, hi = magnitude_bounds(y, x, n)
    assert lo <= m <= hi, (y, x, n, m, lo, hi)


def test_magnitude_edge_and_range():
    top = 0
    for y, x in itertools.product(EDGE32[::2], EDGE32[::2]):
        if x == 0 and y == 0:
            continue
        for n in (1, 5, 30):
            _a, m = _atan2_cordic_kernel(y, x, n, ATAN_TABLE)
            lo, hi = magnitude_bounds(y, x, n)
            assert lo <= m <= hi, (y, x, n, m, lo, hi)
            top = max(top, m)
    # Documented range: <= K_30 sqrt(2) 2^31 + 2.33 * 29 + 0.5; largest seen at (MIN, MAX).
    assert top == atan2_cordic(-(2**31), 2**31 - 1, 30)[1] == 5_001_211_737
    assert top <= ref.gain(30) * math.sqrt(2.0) * 2**31 + 2.33 * 29 + 0.5 < 5_001_211_796 < 2**33


def test_magnitude_compensation():
    """(magnitude * round(2^31/K_30) + 2^30) >> 31 ~ |v|: from the magnitude bound,
    within (2.33 * 29 + 0.5) / K_30 + 0.5 counts plus 1e-9 |v| (the Q31 rounding of
    1/K_30 and cos(psi)); the product stays below 2^63."""
    g = cordic_inv_gain_q31(30)
    tol = (2.33 * 29 + 0.5) / ref.gain(30) + 0.5
    for y, x in itertools.product(EDGE32[::3], EDGE32[::3]):
        if x == 0 and y == 0:
            continue
        _a, m = atan2_cordic(y, x, 30)
        p = m * g + 2**30
        assert p < 2**63
        assert abs((p >> 31) - math.hypot(x, y)) <= tol + 1e-9 * math.hypot(x, y), (y, x)


def test_small_inputs_full_accuracy():
    # Normalisation: a vector with a 1-LSB component is as accurate as a full-scale one.
    for y, x in [(1, 1), (1, 2), (-1, 3), (1, -(2**31)), (3, 0), (0, -5), (7, 7)]:
        a, _ = atan2_cordic(y, x, 30)
        assert angle_error_lsb(a, y, x) <= angle_bound_lsb(30)
    # (1, 1) and (2^30, 2^30) normalise to the same (2^31, 2^31): the same angle.
    assert atan2_cordic(1, 1, 30)[0] == atan2_cordic(2**30, 2**30, 30)[0]
    assert atan2_cordic(1, 1, 30)[1] == 2  # round(K_30 * sqrt(2))


def test_demo_table():
    text = cordic_table(n_angles=256, n_random=256)
    rows = [ln for ln in text.splitlines() if ln[:4].strip().isdigit()]
    assert [int(r.split()[0]) for r in rows] == list(ITERATIONS)
    assert len({len(r) for r in rows}) == 1  # aligned columns
