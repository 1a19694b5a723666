"""Cost of range collection (``run.ranges = true``): the closed loop with and without it.

The same default scenario, not recorded (``run.record = false``), so the difference is
the collector alone (``rdc.sim.ranges``: the state words copied each ISR, reduced every
128 ISRs).  The target is at most ~20 % over the loop without it; compare the two rows
of ``benches/report.py``'s table.  No assertions on speed.
"""

from report import record

from rdc import scenario
from rdc.sim.driver import build, simulate

N_SECONDS = 2.0


def _model(ranges):
    sets = [f"run.duration_s={N_SECONDS}", "run.record=false", f"run.ranges={ranges}"]
    return build(scenario.load(None, sets))


def _bench(benchmark, name, model):
    simulate(model, record_regs=False)  # compile / load the cache outside the timing
    benchmark.pedantic(lambda: simulate(model, record_regs=False), rounds=7, iterations=1)
    record(benchmark, name, model.n_isr, sim_seconds=N_SECONDS)


def test_closed_loop_without_ranges(benchmark):
    _bench(benchmark, "closed loop: default, run.record = false", _model("false"))


def test_closed_loop_with_ranges(benchmark):
    _bench(benchmark, "closed loop: default, run.record = false, run.ranges = true", _model("true"))
