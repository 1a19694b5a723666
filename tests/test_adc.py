"""ADC transfer-function tests (exact code arithmetic; voltages compared within LSB/2)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdc.sim import adc as A

BITS = list(range(8, 17))


@pytest.mark.parametrize("bits", BITS)
def test_mid_scale_and_ends(bits):
    fs = 2.5
    top = 2**bits - 1
    mid = 2 ** (bits - 1)
    lsb = 2 * fs / 2**bits
    assert A.adc_lsb(bits, fs) == lsb
    assert A.adc_code(0.0, bits, fs) == mid
    assert A.adc_code(-0.0, bits, fs) == mid
    assert A.adc_code(-fs, bits, fs) == 0
    assert A.adc_code(fs, bits, fs) == top
    assert A.adc_code(fs - lsb, bits, fs) == top
    assert A.adc_code(fs - 2 * lsb, bits, fs) == top - 1
    assert A.adc_code(10 * fs, bits, fs) == top
    assert A.adc_code(-10 * fs, bits, fs) == 0
    assert A.adc_code(math.inf, bits, fs) == top
    assert A.adc_code(-math.inf, bits, fs) == 0
    assert A.adc_code(math.nan, bits, fs) == mid
    assert A.adc_code_to_volts(0, bits, fs) == -fs
    assert A.adc_code_to_volts(top, bits, fs) == fs - lsb
    assert A.adc_code_to_volts(mid, bits, fs) == 0.0


@pytest.mark.parametrize("bits", [8, 12, 16])
def test_rounding_to_nearest_ties_up(bits):
    fs = 1.0
    lsb = A.adc_lsb(bits, fs)
    mid = 2 ** (bits - 1)
    assert A.adc_code(0.49 * lsb, bits, fs) == mid
    assert A.adc_code(0.5 * lsb, bits, fs) == mid + 1
    assert A.adc_code(-0.5 * lsb, bits, fs) == mid
    assert A.adc_code(-0.51 * lsb, bits, fs) == mid - 1
    assert A.adc_code(3 * lsb, bits, fs) == mid + 3


@pytest.mark.parametrize("bits", BITS)
def test_monotonic_and_every_code_reached(bits):
    fs = 3.3
    lsb = A.adc_lsb(bits, fs)
    v = np.linspace(-fs - 3 * lsb, fs + 3 * lsb, 4 * 2**bits + 7)
    codes = np.array([A.adc_code(x, bits, fs) for x in v])
    assert np.all(np.diff(codes) >= 0)
    assert codes.min() == 0 and codes.max() == 2**bits - 1
    assert len(np.unique(codes)) == 2**bits


@pytest.mark.parametrize("bits", BITS)
def test_lsb_size_is_code_step(bits):
    fs = 1.7
    lsb = 2 * fs / 2**bits
    for k in [1, 17, 2 ** (bits - 1), 2**bits - 1]:
        step = A.adc_code_to_volts(k, bits, fs) - A.adc_code_to_volts(k - 1, bits, fs)
        assert step == pytest.approx(lsb, rel=1e-12)


@settings(deadline=None, max_examples=400)
@given(
    bits=st.integers(8, 16),
    fs=st.floats(0.1, 20.0),
    frac=st.floats(-1.0, 1.0),
)
def test_round_trip_within_half_lsb(bits, fs, frac):
    lsb = A.adc_lsb(bits, fs)
    v = frac * fs
    code = A.adc_code(v, bits, fs)
    assert 0 <= code <= 2**bits - 1
    back = A.adc_code_to_volts(code, bits, fs)
    if v < fs - lsb / 2:
        # Bound LSB/2, plus 1e-12 LSB for the rounding of v/LSB.
        assert abs(back - v) <= lsb / 2 * (1 + 1e-12)
    else:
        assert code == 2**bits - 1
    # jitted kernel and pure Python agree exactly.
    assert A.adc_code.py_func(v, bits, fs) == code
    assert A.adc_code_to_volts.py_func(code, bits, fs) == back


def test_clipped_flag():
    fs = 2.0
    assert not A.adc_clipped(0.0, fs)
    assert not A.adc_clipped(fs, fs)
    assert not A.adc_clipped(-fs, fs)
    assert A.adc_clipped(fs * (1 + 1e-12), fs)
    assert A.adc_clipped(-fs * (1 + 1e-12), fs)
    assert A.adc_clipped(math.nan, fs)


@pytest.mark.parametrize(
    ("bits", "fs", "name"),
    [(7, 1.0, "bits"), (17, 1.0, "bits"), (12.0, 1.0, "bits"), (True, 1.0, "bits"),
     (12, 0.0, "full_scale_v"), (12, math.inf, "full_scale_v"), (12, "x", "full_scale_v")],
)  # fmt: skip
def test_check_adc(bits, fs, name):
    with pytest.raises(ValueError, match=name) as exc:
        A.check_adc(bits, fs)
    assert "allowed" in str(exc.value)
    assert A.check_adc(np.int64(12), 2.5) == (12, 2.5)
