"""Throughput of the closed loop (plant + resolver + ADC + firmware ISR), end to end.

Run with ``make bench``; rows go to ``build/bench/results.json`` and the table
(``benches/report.py``), with the ratio to the C twin's firmware-only ns/ISR of the same
run (the firmware alone is the floor the plant around it is measured against).  No
assertions on speed.
"""

from report import record

from rdc import scenario
from rdc.sim.driver import build, simulate

N_SECONDS = 2.0


def _model(**over):
    sets = [f"run.duration_s={N_SECONDS}"] + [f"{k}={v}" for k, v in over.items()]
    return build(scenario.load(None, sets))


def _bench(benchmark, name, model, record_regs=True):
    simulate(model, record_regs=record_regs)  # compile / load the cache outside the timing
    benchmark.pedantic(lambda: simulate(model, record_regs=record_regs), rounds=5, iterations=1)
    record(benchmark, name, model.n_isr, sim_seconds=N_SECONDS)


def test_default_closed_loop(benchmark):
    _bench(benchmark, "closed loop: default, every register recorded", _model())


def test_default_closed_loop_no_recording(benchmark):
    m = _model(**{"run.record": "false"})
    _bench(benchmark, "closed loop: default, run.record = false", m, record_regs=False)


def test_prescribed_motion(benchmark):
    m = _model(**{"motion.kind": "constant", "motion.speed_rpm": "100"})
    _bench(benchmark, "closed loop: prescribed motion (no plant)", m)


def test_coulomb_friction(benchmark):
    m = _model(**{"plant.coulomb_nm": "0.01"})
    _bench(benchmark, "closed loop: Coulomb friction (8 sub-steps)", m)


def test_end_to_end_30s_run(benchmark, tmp_path):
    """``rdc-emu run --set run.duration_s=30`` in-process: load, build, simulate, write
    trace.npz (146 MB), plot, summary."""
    from rdc.cli import main

    n = [0]

    def go():
        n[0] += 1
        out = tmp_path / f"o{n[0]}"
        assert main(["run", "--set", "run.duration_s=30", "--out", str(out)]) == 0

    go()
    benchmark.pedantic(go, rounds=2, iterations=1)
    record(benchmark, "end to end: rdc-emu run, 30 s recorded", 30 * 16000, sim_seconds=30.0)
