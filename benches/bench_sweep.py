"""A 1,000-scenario sweep of 0.05 s scenarios, and the overhead of the sweep machinery
(validation, batches, worker processes, result files) over the bare closed loop.

``bare loop``: the sum of the jitted loop's own time (``Result.wall_s``) over the same
1,000 scenarios in one process; ``per-scenario path``: build + simulate + summary in one
process; ``sweep``: ``run_sweep`` on all cores, end to end.  No assertions on speed.
"""

import os
import time

from report import record

from rdc.exec.sweep import run_sweep
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_run import run_scenario

SWEEP = """
[sweep]
samples = 100
seed = 1
[set]
"run.duration_s" = 0.05
"run.record" = false
[axes]
"firmware.bandwidth_hz" = { linear = [300.0, 900.0], n = 10 }
"firmware.kt_over_j_est" = { loguniform = [750.0, 7500.0] }
"""


def _bare(sweep):
    from rdc.sim.driver import build, simulate

    loop = total = 0.0
    for i in range(sweep.count):
        t0 = time.perf_counter()
        r = simulate(build(sweep.scenario(i)), record_regs=False)
        total += time.perf_counter() - t0
        loop += r.wall_s
    return loop, total


def test_sweep_1000_scenarios(benchmark, tmp_path):
    sweep = loads_sweep(SWEEP)
    run_scenario(sweep.scenario(0))  # compile / load the cache outside the timing
    loop, per_scenario = _bare(sweep)
    n = [0]

    def go():
        n[0] += 1
        return run_sweep(sweep, tmp_path / f"s{n[0]}")

    benchmark.pedantic(go, rounds=2, iterations=1)
    wall = benchmark.stats.stats.mean
    cores = os.cpu_count() or 1
    isr = sweep.count * 0.05 * 16000
    record(
        benchmark,
        f"sweep: {sweep.count} x 0.05 s scenarios, all cores, end to end",
        int(isr),
        sim_seconds=sweep.count * 0.05,
        scenarios=sweep.count,
        cores=cores,
        sweep_wall_s=wall,
        scenarios_per_s=sweep.count / wall,
        bare_loop_s=loop,
        per_scenario_path_s=per_scenario,
        ns_per_isr_bare_loop=loop / isr * 1e9,
        # core-seconds the sweep spent per core-second of bare loop, minus one
        sweep_overhead_over_loop=(wall * cores - loop) / loop,
        build_and_summary_overhead_over_loop=(per_scenario - loop) / loop,
    )
