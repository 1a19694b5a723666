"""Streamed recordings (rdc.io.stream, rdc.sim.driver.simulate(sink=...)): the same bits as
a run held in memory, bounded buffers, disk and memory refusals, and the cold-compile line."""

import io
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from rdc import scenario
from rdc.io import stream
from rdc.io import summary as summ
from rdc.sim import driver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _scenario(**keys):
    over = [f"{k.replace('__', '.')}={v}" for k, v in keys.items()]
    return scenario.loads("", overrides=over)


def _both(tmp_path, sc, reference=False):
    """trace.npz of a run held in memory and of the same run streamed: (bytes, bytes)."""
    mem = tmp_path / "mem"
    mem.mkdir()
    model, result, s = summ.simulate_scenario(sc, reference)
    summ.write_run(str(mem), model, result, s)
    st = tmp_path / "st"
    st.mkdir()
    model2, result2, s2 = summ.simulate_scenario(sc, reference, stream_dir=str(st))
    assert isinstance(result2.trace, stream.StreamedTrace)
    assert s2["metrics"] == s["metrics"] and s2["recorded"] == s["recorded"]
    summ.write_run(str(st), model2, result2, s2)
    assert sorted(os.listdir(st)) == sorted(os.listdir(mem))  # no part file left behind
    return (mem / "trace.npz").read_bytes(), (st / "trace.npz").read_bytes()


@pytest.mark.parametrize(
    ("decimate", "duration", "reference"),
    [(1, 0.5, False), (3, 0.5, False), (7, 0.31, False), (1, 0.2, True), (16000, 0.5, False)],
)
def test_streamed_trace_is_the_in_memory_trace(
    tmp_path, monkeypatch, decimate, duration, reference
):
    # small chunks and buffers: several flushes, a buffer boundary inside a decimation period
    monkeypatch.setattr(driver, "CHUNK", 1000)
    monkeypatch.setattr(driver, "STREAM_ISRS", 3000)
    sc = _scenario(run__decimate=decimate, run__duration_s=duration)
    a, b = _both(tmp_path, sc, reference)
    assert a == b  # the same bytes: every column, every register, the ZIP members
    with np.load(tmp_path / "st" / "trace.npz") as z, np.load(tmp_path / "mem" / "trace.npz") as m:
        assert z.files == m.files
        for k in z.files:
            np.testing.assert_array_equal(z[k], m[k])


def test_default_buffers_stream_the_same_bits(tmp_path):
    sc = _scenario(run__duration_s=4.5)  # 72000 ISRs: two buffers of 64000
    a, b = _both(tmp_path, sc)
    assert a == b


def test_column_files_pack_as_savez(tmp_path):
    rng = np.random.default_rng(1)
    arrays = {
        "a": rng.standard_normal(5000),
        "b": rng.integers(-9, 9, (5000, 3)).astype(np.int32),
        "c": np.zeros(5000, [("x", "<i8"), ("y", "<i4"), ("z", "<i4")]),
    }
    for compress, save in ((False, np.savez), (True, np.savez_compressed)):
        d = tmp_path / f"p{compress}"
        d.mkdir()
        cf = stream.ColumnFiles(str(d), [(k, v.dtype, v.shape) for k, v in arrays.items()])
        for k, v in arrays.items():
            for a in range(0, 5000, 777):
                cf.append(k, v[a : a + 777])
        cf.close()
        cf.pack(str(d / "x.npz"), compress)
        save(d / "y.npz", **arrays)
        assert (d / "x.npz").read_bytes() == (d / "y.npz").read_bytes()
        assert sorted(os.listdir(d)) == ["x.npz", "y.npz"]


def test_buffers_do_not_grow_with_the_run():
    """Beyond the pack's chunk of a column (16 MiB: a 120 s run), the estimate of a
    streamed run is the same for any length."""
    short = driver.build(_scenario(run__duration_s=300.0))
    long = driver.build(_scenario(run__duration_s=3000.0))
    a = driver.memory_estimate(short, driver.recorded_rows(short)[1], True, False, True)
    b = driver.memory_estimate(long, driver.recorded_rows(long)[1], True, False, True)
    assert a == b
    assert b["total"] < 200 * 2**20
    driver.check_memory(long, driver.recorded_rows(long)[1], True, False, True)  # no refusal


def _cli(args, env_extra=None, **kw):
    env = dict(os.environ, PYTHONPATH=ROOT, **(env_extra or {}))
    return subprocess.run(
        [sys.executable, "-m", "rdc.cli", *args], capture_output=True, text=True, env=env, **kw
    )


def test_disk_refusal_names_the_keys_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from rdc.cli import main

    monkeypatch.setattr(stream, "free_bytes", lambda path: 10**6)
    out = tmp_path / "out"
    rc = main(["run", "--set", "run.duration_s=1", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "run.duration_s" in err and "run.decimate = 1" in err and "1000000 bytes free" in err
    assert "Traceback" not in err
    assert not out.exists() and os.listdir(tmp_path) == []


def test_memory_error_is_one_line_exit_2(tmp_path, monkeypatch, capsys):
    from rdc.cli import main

    def no_memory(*a, **k):
        raise MemoryError("Unable to allocate 3.1 GiB")

    monkeypatch.setattr(summ.sim_driver, "simulate", no_memory)
    out = tmp_path / "out"
    rc = main(["run", "--set", "run.duration_s=0.05", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "run.duration_s" in err and "memory" in err
    assert not out.exists() and os.listdir(tmp_path) == []


def test_memory_refusal_streamed_vectors(tmp_path, monkeypatch, capsys):
    from rdc.cli import main

    monkeypatch.setattr(driver, "MEMORY_LIMIT_BYTES", 2**20)
    out = tmp_path / "v"
    rc = main(["vectors", "--set", "run.duration_s=0.05", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "run.duration_s" in err and "GiB" in err
    assert not out.exists()


def test_sigterm_mid_stream_leaves_out_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".rdc-emu").write_text("run\n")
    (out / "summary.json").write_text("{}\n")
    before = sorted(os.listdir(out))
    env = dict(os.environ, PYTHONPATH=ROOT)
    p = subprocess.Popen(
        [sys.executable, "-m", "rdc.cli", "run", "--set", "run.duration_s=300", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    parts = None
    for _ in range(600):  # wait until part files are being written
        time.sleep(0.1)
        tmps = [d for d in os.listdir(tmp_path) if d != "out"]
        if tmps:
            pd = tmp_path / tmps[0] / summ.STREAM_PARTS
            if pd.is_dir() and any(f.stat().st_size > 10**6 for f in pd.iterdir()):
                parts = pd
                break
    assert parts is not None, p.communicate()
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    assert "left as it was" in err
    assert sorted(os.listdir(out)) == before
    assert os.listdir(tmp_path) == ["out"]  # no temporary behind


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_cold_compile_line_only_on_a_terminal():
    from firmware_model import _jit_cache

    tty, pipe = _Tty(), io.StringIO()
    assert _jit_cache.announce_cold(tty, cold=True)
    assert not _jit_cache.announce_cold(pipe, cold=True)
    assert not _jit_cache.announce_cold(tty, cold=False)
    line = tty.getvalue()
    assert line.count("\n") == 1 and "compil" in line and " s" in line
    assert pipe.getvalue() == ""


def test_streamed_vectors_are_the_in_memory_vectors(tmp_path, monkeypatch):
    from rdc.io import vectors

    monkeypatch.setattr(driver, "CHUNK", 1000)
    monkeypatch.setattr(driver, "STREAM_ISRS", 3000)
    monkeypatch.setattr(vectors, "BLOCK_ROWS", 700)
    model = driver.build(_scenario(run__duration_s=0.5))
    res = driver.simulate(model, True, None, True)
    ins = res.extra["inputs"]
    vectors.write_vectors(
        tmp_path / "mem",
        model.compiled,
        ins["adc_sin"],
        ins["adc_cos"],
        ins["i_fb"],
        ins["v_cmd"],
        res.regs,
    )
    vectors.stream_vectors(tmp_path / "st", driver.build(_scenario(run__duration_s=0.5)))
    names = sorted(os.listdir(tmp_path / "mem"))
    assert sorted(os.listdir(tmp_path / "st")) == names
    for name in names:
        assert (tmp_path / "st" / name).read_bytes() == (tmp_path / "mem" / name).read_bytes(), name
