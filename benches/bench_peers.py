"""Peers: the tracking loop in plain Python integers and in apytypes (``peers.py``) on the
noisy input of ``bench_firmware`` (its first 2,000 ISRs: the peers take microseconds per
ISR), per ISR, against the numba runner's whole ISR on that input (``bench_firmware``, same
run; a ratio of 0.001 means 1000 times slower)."""

import peers
import pytest
from bench_firmware import inputs
from report import record

from firmware_model.params import compile_params
from rdc.scenario import loads
from rdc.scenario.firmware_map import firmware_config

N = 2_000
NUMBA = "firmware: numba"


def _run(benchmark, name, fn, ref=NUMBA, rounds=3):
    compiled = compile_params(firmware_config(loads("")))
    adc_sin, adc_cos, i_fb, v_cmd = inputs(1.5, n=N)
    fn(compiled, adc_sin, adc_cos, i_fb, v_cmd)
    benchmark.pedantic(fn, args=(compiled, adc_sin, adc_cos, i_fb, v_cmd), rounds=rounds)
    record(benchmark, name, N, ref=ref)


def test_plain_int(benchmark):
    _run(
        benchmark,
        "peers: plain Python int tracking loop",
        lambda c, a, b, i, v: peers.track_int(c, a, b, i),
    )


def test_apytypes(benchmark):
    pytest.importorskip("apytypes", reason="apytypes not installed (pip install -e '.[bench]')")
    _run(
        benchmark,
        "peers: apytypes tracking loop",
        lambda c, a, b, i, v: peers.track_apy(c, a, b, i),
        rounds=1,
    )
