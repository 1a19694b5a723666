"""Many scenarios in one call, on all cores, for scripts and benchmarks
(``benches/bench_batch.py``); batches (``rdc.exec.batch``) and sweeps (``rdc.exec.sweep``)
write files per scenario or per batch and call the process pool (``rdc.sim.pool``)
themselves.

``simulate_many(scenarios)`` splits the resolved scenarios into chunks, runs each chunk
in a worker process (``rdc.sim.pool``: forked, so the jitted loop is compiled or loaded once
per machine, not per scenario) and returns each scenario's summary in order.  Modes are
register values, never compile-time constants, so every scenario runs the same compiled
loop, and each summary is bit-identical to simulating that scenario alone
(``tests/test_many.py``).
"""

from rdc.exec import sweep_run
from rdc.sim.pool import cores, run_jobs


def _chunk_summaries(start, scenarios):
    # looked up at call time: the workers run the code of the call (tests/test_sweep.py)
    return [sweep_run.run_scenario(sc) for sc in scenarios]


def simulate_many(scenarios, processes=None, chunk=None):
    """The ``summary.json`` dict of every resolved scenario, in order.

    Parameters
    ----------
    scenarios : sequence of dict
        Resolved scenarios (``rdc.scenario.load``).
    processes : int >= 1, optional
        Worker processes (default: this machine's cores; 1 runs inline).
    chunk : int >= 1, optional
        Scenarios per job (default: about four jobs per process, so the cores stay busy
        when scenarios differ in length).
    """
    scenarios = list(scenarios)
    n = processes or cores()
    if chunk is None:
        chunk = max(1, -(-len(scenarios) // (4 * n)))
    jobs = [(i, scenarios[i : i + chunk]) for i in range(0, len(scenarios), chunk)]
    out = [None] * len(scenarios)

    def done(job, summaries):
        out[job[0] : job[0] + len(summaries)] = summaries

    run_jobs(_chunk_summaries, jobs, done, processes=n)
    return out
