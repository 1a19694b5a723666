"""Throughput of the firmware ISR alone: numba runner, C twin (-O2), float twin.

The same inputs through every runner (default configuration, 160,000 ISRs = 10 s at
16 kHz): a 50 Hz electrical rotation at 0.7 of the ADC full scale, once noise-free (the
first benchmark's input; the CORDIC's sign patterns repeat, so the branch predictor learns
them) and once with 1.5 LSB rms of ADC noise (what a resolver ADC delivers).  Reported
by ``benches/report.py`` as ISRs/s, ns/ISR and the ratio to the C twin of the same input
(recording runners: to the C twin recording too).
"""

import math

import numpy as np
import pytest
from report import record

from firmware_model.ctwin import run_c
from firmware_model.params import compile_params
from firmware_model.reference import run_reference
from firmware_model.runner import run_firmware
from rdc.scenario import loads
from rdc.scenario.firmware_map import firmware_config

N = 160_000
ROUNDS = 7


def inputs(noise_lsb, n=N, seed=1):
    """ADC codes (sin, cos), current feedback and velocity command for ``n`` ISRs."""
    k = np.arange(n)
    t = k / 16000 + 31.25e-6
    th = 2 * math.pi * 50 * k / 16000
    car = np.sin(2 * math.pi * 8000 * t)
    rng = np.random.default_rng(seed)

    def code(v):
        v = v * 2048 + rng.normal(0.0, noise_lsb, n) if noise_lsb else v * 2048
        return np.clip(np.round(v) + 2048, 0, 4095).astype(np.int32)

    z = np.zeros(n, np.int64)
    return code(0.7 * np.sin(th) * car), code(0.7 * np.cos(th) * car), z, z


INPUTS = {"noisy": 1.5, "clean sine": 0.0}
RUNNERS = {
    "numba": lambda c, i: run_firmware(c, *i, record=False),
    "numba, recording every register": lambda c, i: run_firmware(c, *i, record=True),
    "C twin -O2": lambda c, i: run_c(c, *i, record=False),
    "C twin -O2, recording every register": lambda c, i: run_c(c, *i, record=True),
    "float twin (records)": lambda c, i: run_reference(c, *i),
}


def _name(runner, kind):
    return f"firmware: {runner}" + ("" if kind == "noisy" else f" ({kind})")


# The C twin first, so that its figure exists when the table computes the ratios.
@pytest.mark.parametrize("kind", list(INPUTS))
@pytest.mark.parametrize("runner", list(RUNNERS))
def test_firmware(benchmark, runner, kind):
    compiled = compile_params(firmware_config(loads("")))
    inp = inputs(INPUTS[kind])
    run = RUNNERS[runner]
    run(compiled, inp)  # compile / load the cache outside the timing
    benchmark.pedantic(run, args=(compiled, inp), rounds=ROUNDS, iterations=1)
    ref = "C twin -O2" + (", recording every register" if "record" in runner else "")
    record(benchmark, _name(runner, kind), N, sim_seconds=N / 16000, ref=_name(ref, kind))
