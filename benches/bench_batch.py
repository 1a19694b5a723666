"""The many-scenarios path (rdc.exec.many.simulate_many): N = 1, 16, 256 scenarios of 0.1 s on
1 and 2 processes.  ns/ISR counts every simulated ISR of the batch against the wall time
of the whole call (build, loop, summary, worker processes); ``overhead_over_loop`` is the
part of it that is not the jitted loop itself.  No assertions on speed.
"""

import pytest
from report import record

from rdc import scenario
from rdc.exec.many import simulate_many
from rdc.sim.driver import build, simulate

DURATION = 0.1


def _scenarios(n):
    # distinct scenarios: every one compiles its own gains
    return [
        scenario.load(
            None,
            [
                f"run.duration_s={DURATION}",
                "run.record=false",
                f"firmware.bandwidth_hz={400 + 400 * i / max(1, n)}",
            ],
        )
        for i in range(n)
    ]


@pytest.mark.parametrize("processes", [1, 2])
@pytest.mark.parametrize("n", [1, 16, 256])
def test_simulate_many(benchmark, n, processes):
    scs = _scenarios(n)
    simulate_many(scs[:1], processes=1)  # compile / load the cache outside the timing
    loop = sum(simulate(build(sc), record_regs=False).wall_s for sc in scs)
    benchmark.pedantic(lambda: simulate_many(scs, processes=processes), rounds=3, iterations=1)
    n_isr = n * int(DURATION * 16000)
    wall = benchmark.stats.stats.min
    record(
        benchmark,
        f"batch: {n} x 0.1 s scenarios, {processes} process{'es' if processes > 1 else ''}",
        n_isr,
        sim_seconds=n * DURATION,
        loop_s_one_core=loop,
        overhead_over_loop=(wall * processes - loop) / loop,
    )
