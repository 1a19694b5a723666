"""``rdc-emu vectors``: a closed-loop run's firmware inputs and registers, replayable."""

import subprocess

import numpy as np

from firmware_model import ctwin
from firmware_model.runner import run_firmware
from rdc import scenario as scn
from rdc.cli import main
from rdc.io.vectors import read_vectors
from rdc.sim.driver import build


def test_vectors_replay_through_the_numba_runner(tmp_path):
    out = tmp_path / "vec"
    sets = [
        "run.duration_s=0.02",
        "firmware.rdc=observer",
        "disturbance.kind=step",
        "disturbance.amplitude_nm=0.2",
        "disturbance.start_s=0.01",
    ]
    args = ["vectors", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    v = read_vectors(str(out))
    assert v["trace"].shape[0] == 320
    # the recorded inputs, replayed through the firmware alone, give every register
    # of the closed-loop run bit for bit
    c = build(scn.load(None, sets)).compiled
    tr, _ = run_firmware(c, v["adc_sin"], v["adc_cos"], v["i_fb"], v["v_cmd"])
    for name in tr.dtype.names:
        assert np.array_equal(tr[name], v["trace"][name]), name
    # the closed loop did something: current and disturbance estimate moved
    assert np.any(v["trace"]["i_cmd"] != 0) and np.any(v["trace"]["a_dist"] != 0)
    # and the C build replays the same directory bit for bit (what a firmware team runs)
    run = subprocess.run([str(ctwin.build_replay()), str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "320 ISRs" in run.stdout


def test_vectors_bad_input_writes_nothing(tmp_path, capsys):
    out = tmp_path / "vec"
    assert main(["vectors", "--out", str(out), "--set", "firmware.rdc=fast"]) == 2
    assert "firmware.rdc" in capsys.readouterr().err
    assert not out.exists()


def test_vectors_refuses_ignored_run_keys(tmp_path, capsys):
    out = tmp_path / "vec"
    for s, key in (("run.decimate=10", "run.decimate"), ("run.record=false", "run.record")):
        assert main(["vectors", "--out", str(out), "--set", s]) == 2
        err = capsys.readouterr().err
        assert key in err and "does not apply to vectors" in err
    assert not out.exists()


def test_vectors_memory_check_holds_for_the_real_peak(tmp_path, capsys):
    """A vector set is streamed as it runs (rdc.io.vectors.stream_vectors): the memory a
    770 s run needs (12 M ISRs) is that of a 0.25 s run; and a modest run's measured peak
    stays within the estimate the check uses."""
    import tracemalloc

    from rdc.io.vectors import peak_bytes

    out = tmp_path / "vec"
    long = peak_bytes(build(scn.load(None, ["run.duration_s=770"])))
    assert long == peak_bytes(build(scn.load(None, ["run.duration_s=10"])))
    assert long < 256 * 2**20
    sets = ["run.duration_s=0.25", "resolver.noise_v_rms=0.001"]
    args = ["vectors", "--out", str(out)] + [x for s in sets for x in ("--set", s)]
    assert main(args) == 0  # compile outside the measurement
    tracemalloc.start()
    try:
        assert main(args) == 0
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= peak_bytes(build(scn.load(None, sets))), peak
