"""What ``rdc-emu bench [--json]`` (``rdc.cli.bench``) measures: this machine's throughput
for the default scenario.

The firmware ISR alone (the numba runner over recorded inputs) and the default closed
loop (plant, resolver, ADC and ISR; every register recorded, and with
``run.record = false``), each the best of a few rounds after the compiled code is loaded:
ISRs per second, ns per ISR and the real-time factor at the scenario's ISR rate.  The
full benchmark suite with the C twin and the peers is ``make bench`` (benches/).
"""

import time

from firmware_model.runner import run_firmware
from rdc import scenario as scn
from rdc.sim.driver import build, simulate

SECONDS = 2.0
ROUNDS = 3


def _best(fn):
    fn()
    best = float("inf")
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def measure():
    """A list of ``{"name", "isr_per_s", "ns_per_isr", "realtime_factor"}``."""
    sc = scn.load(None, [f"run.duration_s={SECONDS}"])
    isr_hz = sc["run"]["isr_hz"]
    model = build(sc)
    res = simulate(model, record_inputs=True)
    inp = res.extra["inputs"]
    n = model.n_isr
    rows = []

    def row(name, wall):
        rows.append(
            {
                "name": name,
                "isr_per_s": n / wall,
                "ns_per_isr": wall / n * 1e9,
                "realtime_factor": n / isr_hz / wall,
            }
        )

    args = (model.compiled, inp["adc_sin"], inp["adc_cos"], inp["i_fb"], inp["v_cmd"])
    row("firmware ISR alone (numba)", _best(lambda: run_firmware(*args, record=False)))
    row("closed loop, every register recorded", _best(lambda: simulate(model)))
    quiet = build(scn.load(None, [f"run.duration_s={SECONDS}", "run.record=false"]))
    row("closed loop, run.record = false", _best(lambda: simulate(quiet, record_regs=False)))
    return rows
