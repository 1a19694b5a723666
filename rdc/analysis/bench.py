"""``rdc-emu bench [--json]``: this machine's throughput for the default scenario.

The firmware ISR alone (the numba runner over recorded inputs) and the default closed
loop (plant, resolver, ADC and ISR; every register recorded, and with
``run.record = false``), each the best of a few rounds after the compiled code is loaded:
ISRs per second, ns per ISR and the real-time factor at the scenario's ISR rate.  The
full benchmark suite with the C twin and the peers is ``make bench`` (benches/).
"""

import json
import platform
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


def bench_command(as_json=False):
    rows = measure()
    if as_json:
        print(
            json.dumps(
                {"machine": platform.processor() or platform.machine(), "results": rows}, indent=1
            )
        )
        return 0
    print(f"rdc-emu bench: default scenario, {SECONDS:g} s simulated, best of {ROUNDS}")
    print(f"  {'':40} {'ISRs/s':>10} {'ns/ISR':>8} {'real time':>10}")
    for r in rows:
        print(
            f"  {r['name']:40} {r['isr_per_s']:>10.3g} {r['ns_per_isr']:>8.0f} "
            f"{r['realtime_factor']:>9.0f}x"
        )
    return 0
