"""Long runs keep memory bounded: only the recorded samples are held."""

import gc
import os
import tracemalloc

import pytest

from rdc import scenario as scn
from rdc.cli.parser import parse_args
from rdc.cli.run import run as run_command
from rdc.sim import driver as S
from rdc.sim.driver import build, memory_estimate, simulate


def test_60_s_run_holds_only_the_recorded_samples():
    """60 s at 16 kHz is 960,000 ISRs.  Recording every 1000th ISR without registers must
    allocate about 960 rows x 13 float64 plus one 16,000-ISR noise chunk, not anything per
    ISR: the bound of 8 MB is far below the ~100 MB an unbounded SI trace would need (and
    the ~300 MB with registers)."""
    sc = scn.load(
        None,
        [
            "run.duration_s=60",
            "run.decimate=1000",
            "run.record=false",
            "resolver.noise_v_rms=0.001",
        ],
    )
    model = build(sc)
    simulate(model, record_regs=False)  # compile outside the measurement
    tracemalloc.start()
    res = simulate(model, record_regs=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert res.trace["t"].size == 960
    assert res.regs.size == 0
    assert peak < 8 * 2**20, peak
    # and the run is the real thing: it reached the commanded speed
    assert abs(res.trace["omega"][-1] * 30 / 3.141592653589793 - 200) < 10


def _warm(tmp_path):
    """Compile and import everything a run touches (numba cache, matplotlib, zlib)."""
    run_command(_run_args(tmp_path / "warm", ["run.duration_s=0.01"]))


def _run_args(out, sets):
    """The parsed ``rdc-emu run --out OUT --set S ...`` (parsed before any measurement)."""
    return parse_args(["run", "--out", str(out), *[a for s in sets for a in ("--set", s)]])


def _estimate(sets):
    sc = scn.load(None, sets)
    model = build(sc)
    n_rec = -(-model.n_isr // sc["run"]["decimate"])
    return memory_estimate(model, n_rec, sc["run"]["record"], False)


def test_estimate_counts_every_buffer_of_a_run(tmp_path):
    """tracemalloc over a recorded run: the simulation's peak is its arrays (trace,
    registers, noise) and no more (a copy of the trace would exceed the estimate), and
    all of ``rdc-emu run`` stays within the whole estimate (outputs included)."""
    sets = ["run.duration_s=0.5"]
    _warm(tmp_path)
    est = _estimate(sets)
    model = build(scn.load(None, sets))
    args = _run_args(tmp_path / "out", sets)
    tracemalloc.start()
    simulate(model)
    _, peak_sim = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    run_command(args)
    _, peak_run = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    arrays = est["trace"] + est["registers"] + est["noise"]
    assert est["trace"] + est["registers"] <= peak_sim <= arrays, (peak_sim, est)
    assert peak_run <= est["total"], (peak_run, est)


def _status_bytes(key):
    """VmRSS / VmHWM of this process [bytes]."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise KeyError(key)


@pytest.mark.skipif(
    not os.access("/proc/self/clear_refs", os.W_OK), reason="needs Linux's peak-RSS reset"
)
def test_real_peak_of_a_run_within_the_estimate(tmp_path):
    """The resident-set peak (VmHWM, which also sees matplotlib's and zlib's C buffers
    that tracemalloc does not) of a recorded 3 s run stays within the estimate the
    refusal uses."""
    sets = ["run.duration_s=3"]
    _warm(tmp_path)
    args = _run_args(tmp_path / "out", sets)
    gc.collect()
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")  # reset VmHWM to the current RSS
    before = _status_bytes("VmRSS")
    run_command(args)
    peak = _status_bytes("VmHWM") - before
    assert peak <= _estimate(sets)["total"], (peak, _estimate(sets))


def test_refusal_uses_the_whole_estimate(monkeypatch):
    sets = ["run.duration_s=0.2"]
    total = _estimate(sets)["total"]
    model = build(scn.load(None, sets))
    monkeypatch.setattr(S, "MEMORY_LIMIT_BYTES", total - 1)
    with pytest.raises(scn.ScenarioError, match="run.duration_s"):
        simulate(model)
    monkeypatch.setattr(S, "MEMORY_LIMIT_BYTES", total)
    simulate(model)
