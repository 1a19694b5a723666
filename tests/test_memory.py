"""Long runs keep memory bounded: only the recorded samples are held."""

import tracemalloc

from rdc import scenario as scn
from rdc.simulate import build, simulate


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
