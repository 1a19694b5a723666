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


# --------------------------------------------------------------------------------------
# Target 1: 3,000 Monte Carlo scenarios of 0.1 s, `rdc-emu sweep` as a new process
# --------------------------------------------------------------------------------------

MONTE_CARLO = """
[sweep]
samples = 3000
seed = 5
[set]
"run.duration_s" = 0.1
"run.record" = false
[axes]
"firmware.bandwidth_hz" = { uniform = [300.0, 900.0] }
"plant.inertia_kgm2" = { loguniform = [1e-5, 1e-4] }
"""


def test_sweep_efficiency_3000(benchmark, tmp_path):
    """``sweep efficiency`` = bare-loop core-seconds of the 3,000 scenarios / (the sweep's
    wall time x cores).  The bare loop is ``Result.wall_s`` of every 10th scenario, x 10."""
    import subprocess
    import sys

    from rdc.sim.driver import build, simulate

    spec = tmp_path / "mc.toml"
    spec.write_text(MONTE_CARLO)
    sweep = loads_sweep(MONTE_CARLO)
    run_scenario(sweep.scenario(0))  # the cache of the jitted loop is warm
    loop = 10 * sum(
        simulate(build(sweep.scenario(i)), record_regs=False).wall_s
        for i in range(0, sweep.count, 10)
    )
    n = [0]

    def go():
        n[0] += 1
        out = tmp_path / f"o{n[0]}"
        cmd = [sys.executable, "-m", "rdc.cli", "sweep", str(spec), "--out", str(out)]
        subprocess.run(cmd, check=True, capture_output=True)

    benchmark.pedantic(go, rounds=1, iterations=1)
    wall = benchmark.stats.stats.min
    # the fixed cost of the command (start-up, imports, the kernel loaded from the cache,
    # the store, the figure): the same sweep of one scenario, as a new process
    one = tmp_path / "one.toml"
    one.write_text(MONTE_CARLO.replace("samples = 3000", "samples = 1"))
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "rdc.cli", "sweep", str(one), "--out", str(tmp_path / "one")]
    subprocess.run(cmd, check=True, capture_output=True)
    fixed = time.perf_counter() - t0
    cores = os.cpu_count() or 1
    isr = sweep.count * 0.1 * 16000
    record(
        benchmark,
        f"sweep: {sweep.count} x 0.1 s Monte Carlo, new process, all cores (target 1)",
        int(isr),
        sim_seconds=sweep.count * 0.1,
        scenarios=sweep.count,
        cores=cores,
        sweep_wall_s=wall,
        bare_loop_s=loop,
        sweep_efficiency=loop / (wall * cores),
        one_scenario_sweep_wall_s=fixed,
        # the scenarios' own cost: the wall time beyond the one-scenario sweep's
        marginal_efficiency=loop / (max(wall - fixed, 1e-9) * cores),
    )


def test_batch_build_placement(benchmark):
    """The placement of 3,000 random bandwidths: one vectorised pass (the batch build)
    against one loop at a time (the per-scenario path when nothing was placed ahead)."""
    from firmware_model import loop_model as lm

    sweep = loads_sweep(MONTE_CARLO)
    from rdc.exec.batch_build import placement_keys

    keys = placement_keys(sweep, range(sweep.count))

    def batch():
        lm._PLACED.clear()
        lm.place_many(keys)

    benchmark.pedantic(batch, rounds=3, iterations=1)
    t0 = time.perf_counter()
    for k in keys[:100]:
        lm._PLACED.pop(k, None)
        lm._placed_omega_n(*k)
    one = (time.perf_counter() - t0) / 100
    per = benchmark.stats.stats.min / len(keys)
    record(
        benchmark,
        f"batch build: placement of {len(keys)} bandwidths in one pass",
        len(keys),
        per_loop_us_batch=per * 1e6,
        per_loop_us_one_at_a_time=one * 1e6,
        speedup=one / per,
    )


def test_sweep_two_cores_against_one(benchmark, tmp_path):
    """The 3,000-scenario Monte Carlo sweep in this process (no start-up) on one worker
    process and on two: the speed-up of the second core (target >= 1.9x)."""
    sweep = loads_sweep(MONTE_CARLO)
    run_scenario(sweep.scenario(0))  # the jitted loop is loaded before the pools fork
    run_sweep(loads_sweep(MONTE_CARLO.replace("samples = 3000", "samples = 64")),
              tmp_path / "warm", processes=2)  # fmt: skip
    walls = {}
    n = [0]

    def go(processes):
        n[0] += 1
        t0 = time.perf_counter()
        run_sweep(sweep, tmp_path / f"p{n[0]}", processes=processes)
        walls.setdefault(processes, []).append(time.perf_counter() - t0)

    go(1)
    benchmark.pedantic(go, args=(2,), rounds=1, iterations=1)
    one, two = min(walls[1]), min(walls[2])
    record(
        benchmark,
        f"sweep: {sweep.count} x 0.1 s Monte Carlo in-process, 2 workers against 1",
        int(sweep.count * 0.1 * 16000),
        sim_seconds=sweep.count * 0.1,
        ref=None,
        one_process_wall_s=one,
        two_process_wall_s=two,
        two_core_speedup=one / two,
    )
