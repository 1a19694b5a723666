"""The batch kernel (``rdc.sim.batch``): scenarios/s and ISRs/s for N = 1, 16, 256, 4096
Monte Carlo scenarios of 0.1 s (random inertia and bandwidth, 1,600 ISRs each), on one
core and on two (two forked processes, each running half the batch), against the same
models run one by one (``rdc.sim.driver.simulate``).  The models are built outside the
timing: this measures the simulation of a batch (stacking the kernel inputs, drawing the
noise, the jitted calls), not the scenario build.  No assertions on speed.
"""

import multiprocessing as mp
import time

import pytest
from report import record

from rdc.exec.sweep_parse import loads_sweep
from rdc.sim import batch
from rdc.sim.driver import build, simulate

MONTE_CARLO = """
[sweep]
samples = 4096
seed = 5
[set]
"run.duration_s" = 0.1
"run.record" = false
[axes]
"firmware.bandwidth_hz" = { uniform = [300.0, 900.0] }
"plant.inertia_kgm2" = { loguniform = [1e-5, 1e-4] }
"""
ISRS = 1600  # per scenario

_MODELS = []


def _models(n):
    if len(_MODELS) < n:
        sweep = loads_sweep(MONTE_CARLO)
        _MODELS.extend(build(sweep.scenario(i)) for i in range(len(_MODELS), n))
    return _MODELS[:n]


def _kernel_only(models):
    """Seconds of the batch kernel's calls alone for ``models`` (one group, one chunk)."""
    import numpy as np

    total = 0.0
    per = max(1, batch.BATCH_NOISE_BYTES // (ISRS * 16))
    for s in range(0, len(models), per):
        part = models[s : s + per]
        args, n_s = batch._group(part)
        noise = np.zeros((1, ISRS, n_s, 2))  # the scenarios have no noise: row 0
        rows = np.zeros(len(part), np.int64)
        t0 = time.perf_counter()
        batch.batch_kernel(0, ISRS, noise, rows, *args)
        total += time.perf_counter() - t0
    return total


def _half(bounds):
    s, e = bounds
    t0 = time.perf_counter()
    batch.run_batch(_MODELS[s:e])
    return time.perf_counter() - t0


def _two_cores(n):
    """Wall time of the batch of n split over two forked processes (started before the
    timing; each runs its half once)."""
    ctx = mp.get_context("fork")
    with ctx.Pool(2) as pool:
        pool.map(_half, [(0, 1), (1, 2)])  # the workers are up and the kernel is loaded
        t0 = time.perf_counter()
        pool.map(_half, [(0, n // 2), (n // 2, n)])
        return time.perf_counter() - t0


@pytest.mark.parametrize("n", [1, 16, 256, 4096])
def test_batch_kernel(benchmark, n):
    models = _models(max(n, 2))[:n]
    batch.run_batch(models[:1])  # load the kernels outside the timing
    simulate(models[0], record_regs=False)
    benchmark.pedantic(batch.run_batch, args=(models,), rounds=3 if n < 4096 else 1)
    one = benchmark.stats.stats.min
    # the jitted calls alone (the inputs stacked and the noise drawn outside the timing)
    kernel = _kernel_only(models)
    t0 = time.perf_counter()
    for m in models[: min(n, 256)]:
        simulate(m, record_regs=False)
    alone = (time.perf_counter() - t0) / min(n, 256) * n
    two = _two_cores(n) if n >= 16 else None
    record(
        benchmark,
        f"batch kernel: {n} x 0.1 s Monte Carlo scenarios, 1 core",
        n * ISRS,
        sim_seconds=n * 0.1,
        ref=None,
        scenarios=n,
        scenarios_per_s=n / one,
        one_by_one_s=alone,
        speedup_over_one_by_one=alone / one,
        kernel_s=kernel,
        kernel_ns_per_isr=kernel / (n * ISRS) * 1e9,
        two_cores_s=two,
        two_core_speedup=None if two is None else one / two,
        scenarios_per_s_two_cores=None if two is None else n / two,
    )
