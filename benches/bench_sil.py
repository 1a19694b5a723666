"""Throughput of the closed loop with a C ISR (``rdc-emu run --firmware-c``): the C twin
behind the ABI and the float atan2f example, each run in its child process (fork and
result transfer included).  ``extra_info``: ISRs per second, the real-time factor and
the ISR's own cost (``ns_per_isr`` of the firmware, timed on the run's first inputs).
Run with ``make bench``; no assertions on speed."""

import os

from rdc import scenario
from rdc.sil.build import prepare
from rdc.sil.header import example_source
from rdc.sil.loop import simulate
from rdc.sim.driver import build

N_SECONDS = 1.0
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _bench(benchmark, model, fw):
    simulate(model, firmware=fw)  # compile / load the cache outside the timing
    res = benchmark.pedantic(simulate, args=(model,), kwargs={"firmware": fw}, rounds=5)
    mean = benchmark.stats.stats.mean
    benchmark.extra_info["isr_per_s"] = model.n_isr / mean
    benchmark.extra_info["realtime_factor"] = N_SECONDS / mean
    benchmark.extra_info["firmware_ns_per_isr"] = res.extra["firmware_c"]["ns_per_isr"]


def _model():
    return build(scenario.load(None, [f"run.duration_s={N_SECONDS}"]))


def test_c_twin_via_abi(benchmark, tmp_path):
    model = _model()
    src = tmp_path / "example_isr.c"
    src.write_text(example_source(model.compiled, "default"))
    _bench(benchmark, model, prepare([src]))


def test_atan2f_example(benchmark):
    fw = prepare([os.path.join(ROOT, "examples", "sil", "atan2f_isr.c")])
    _bench(benchmark, _model(), fw)
