"""Hostile input to sweeps, batches, the process pool, Dask and the output rule: every
case exits with its code and one message naming the problem, ``--out`` is left byte for
byte as it was, and no process or temporary is left behind."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from procs import alive, marked

from rdc.cli import main
from rdc.errors import Interrupted
from rdc.exec import sweep as sweep_mod
from rdc.exec.sweep import run_sweep
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_spec import SweepError
from rdc.exec.sweep_store import write_results
from rdc.sim.pool import run_jobs

OK = """
[sweep]
samples = 1

[set]
"run.duration_s" = 0.02

[axes]
"firmware.bandwidth_hz" = [400.0, 800.0]
"""


def _tree(path):
    """Every file under ``path`` (hidden ones too) with its bytes."""
    path = Path(path)
    return {
        str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()
    }


def _temporaries(parent):
    return sorted(n for n in os.listdir(parent) if n.startswith((".rdc-tmp-", ".rdc-old-")))


def _one_error(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A finished sweep of OK (two scenarios) and its sweep file."""
    d = tmp_path_factory.mktemp("done")
    (d / "ok.toml").write_text(OK)
    run_sweep(loads_sweep(OK, source=str(d / "ok.toml")), d / "out", processes=1)
    return d


@pytest.fixture
def copy(done, tmp_path):
    """A copy of the finished sweep in this test's directory: (sweep file, store)."""
    import shutil

    shutil.copytree(done / "out", tmp_path / "out")
    (tmp_path / "ok.toml").write_text(OK)
    return tmp_path / "ok.toml", tmp_path / "out"


# ---- data loss -----------------------------------------------------------------------


def test_sweep_refuses_an_input_inside_out(tmp_path, capsys):
    sw = tmp_path / "sw"
    sw.mkdir()
    (sw / "ok.toml").write_text(OK)
    (sw / "notes.txt").write_text("mine")
    before = _tree(sw)
    assert main(["sweep", str(sw / "ok.toml"), "--out", str(sw), "--force"]) == 2
    assert "does not hold the input" in _one_error(capsys)
    assert _tree(sw) == before


def test_a_bad_scheduler_with_force_leaves_the_finished_sweep(copy, capsys):
    pytest.importorskip("distributed")
    path, out = copy
    before = _tree(out)
    args = ["sweep", str(path), "--out", str(out), "--force"]
    assert main([*args, "--scheduler", "garbage"]) == 2
    err = capsys.readouterr().err
    assert "--scheduler" in err and "Traceback" not in err
    assert _tree(out) == before
    assert _temporaries(out.parent) == []


@pytest.mark.parametrize("force", [True, False])
def test_an_interrupted_forced_sweep_puts_the_old_one_back(copy, capsys, monkeypatch, force):
    path, out = copy
    before = _tree(out)
    other = OK.replace("800.0", "900.0")
    path.write_text(other)

    def interrupted(*a, **k):
        raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(sweep_mod, "run_jobs", interrupted)
    rc = main(["sweep", str(path), "--out", str(out), *(["--force"] if force else [])])
    err = capsys.readouterr().err
    if force:
        assert rc == 130, err
        assert err.splitlines()[-1].endswith(f"{out} left as it was"), err
        assert _tree(out) == before
    else:
        assert rc == 2 and "differs in its axes" in err, err
        assert _tree(out) == before
    assert _temporaries(out.parent) == []


def test_an_interrupted_new_sweep_says_what_it_keeps(tmp_path, capsys, monkeypatch):
    (tmp_path / "ok.toml").write_text(OK)
    calls = []

    def one_then_interrupt(fn, jobs, on_done, processes=None):
        jobs = list(jobs)
        on_done(jobs[0], fn(*jobs[0]))
        calls.append(1)
        raise Interrupted(signal.SIGTERM)

    monkeypatch.setattr(sweep_mod, "run_jobs", one_then_interrupt)
    out = tmp_path / "new"
    assert main(["sweep", str(tmp_path / "ok.toml"), "--out", str(out)]) == 143
    last = capsys.readouterr().err.splitlines()[-1]
    assert "left as it was" not in last
    assert "keeps the 1 of 2 scenarios" in last and "resumes" in last
    assert len(list((out / "batches").glob("*.json"))) == 1
    assert _temporaries(tmp_path) == []


# ---- settings refused, before anything is printed or written --------------------------


@pytest.mark.parametrize(
    "extra, key",
    [
        (["--scheduler", ""], "--scheduler"),
        (["--scheduler", "tls://127.0.0.1:8786"], "--scheduler"),
        (["--workers", "0"], "--workers"),
        (["--workers", "1000"], "--workers"),
        (["--workers", "-3"], "--workers"),
        (["--cflags=-O3"], "--cflags"),
    ],
)
def test_sweep_settings_refused(tmp_path, capsys, extra, key):
    pytest.importorskip("distributed")
    (tmp_path / "ok.toml").write_text(OK)
    out = tmp_path / "o"
    assert main(["sweep", str(tmp_path / "ok.toml"), "--out", str(out), *extra]) == 2
    err = _one_error(capsys)
    assert err.startswith(f"rdc-emu: error: {key} = "), err
    assert not out.exists()
    assert os.listdir(tmp_path) == ["ok.toml"]


def test_run_cflags_without_firmware_c_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "--cflags=-O3", "--out", str(out)]) == 2
    assert "--cflags" in _one_error(capsys)
    assert not out.exists()


def test_a_local_cluster_keeps_its_scratch_in_our_temporary(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    seen = {}
    real = sweep_mod._dask_client

    def spy(scheduler, workers, scratch=None):
        seen["scratch"] = scratch
        return real(scheduler, workers, scratch)

    monkeypatch.setattr(sweep_mod, "_dask_client", spy)
    sw = loads_sweep(OK)
    run_sweep(sw, tmp_path / "out", workers=1)
    assert Path(seen["scratch"]).parent == tmp_path
    assert Path(seen["scratch"]).name.startswith(f".rdc-tmp-{os.getpid()}-")
    assert _temporaries(tmp_path) == []


# ---- tracebacks that are exit 2 now --------------------------------------------------


def test_a_batch_member_named_summary_csv_is_refused(tmp_path, capsys):
    (tmp_path / "summary.csv.toml").write_text("[run]\nduration_s = 0.02\n")
    (tmp_path / "a.toml").write_text("[run]\nduration_s = 0.02\n")
    out = tmp_path / "o"
    args = ["run", str(tmp_path / "summary.csv.toml"), str(tmp_path / "a.toml")]
    assert main([*args, "--out", str(out)]) == 2
    assert "summary.csv" in _one_error(capsys)
    assert not out.exists()


def test_plot_into_a_place_that_cannot_be_written(copy, capsys, monkeypatch):
    import matplotlib.figure

    _, out = copy
    before = _tree(out)

    def denied(self, path, *a, **k):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", denied)
    png = out.parent / "fig.png"
    assert main(["plot", str(out), "--metric", "err_rms", "--png", str(png)]) == 2
    assert "--png" in (err := _one_error(capsys)) and "Permission denied" in err
    assert _tree(out) == before


def test_a_truncated_results_parquet(copy, capsys):
    _, out = copy
    p = out / "results.parquet"
    p.write_bytes(p.read_bytes()[:100])
    assert main(["plot", str(out), "--metric", "err_rms"]) == 2
    assert "results.parquet" in _one_error(capsys)


@pytest.mark.parametrize("text", ["{}", "[]", '{"file_text": 3}', "null"])
def test_a_sweep_json_without_the_sweep(copy, capsys, text):
    _, out = copy
    (out / "sweep.json").write_text(text)
    assert main(["plot", str(out), "--metric", "err_rms"]) == 2
    assert "sweep.json" in _one_error(capsys)
    assert main(["sweep", str(out), "--scenario", "0"]) == 2
    assert "sweep.json" in _one_error(capsys)


def test_two_sweeps_finishing_together_in_one_store(done, tmp_path):
    import shutil

    shutil.copytree(done / "out", tmp_path / "out")
    sw = loads_sweep(OK)
    rows = [json.loads(p.read_text()) for p in sorted((tmp_path / "out" / "batches").iterdir())]
    rows = [r for rs in rows for r in rs]
    errors = []

    def finish():
        try:
            for _ in range(10):
                write_results(tmp_path / "out", sw, rows)
        except Exception as e:  # noqa: BLE001 - collected for the assertion
            errors.append(e)

    threads = [threading.Thread(target=finish) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert errors == []
    assert not [n for n in os.listdir(tmp_path / "out") if n.endswith(".tmp")]


# ---- messages ------------------------------------------------------------------------


def test_a_different_sweep_says_what_differs(copy, capsys):
    path, out = copy
    path.write_text(OK.replace("samples = 1", "samples = 1\nseed = 9"))
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = _one_error(capsys)
    assert "differs in its seed" in err, err


@pytest.mark.parametrize(
    "text, want",
    [
        ('[axes]\n"plant.inertia_kgm2" = { uniform = [1e-5, 2e-5] }\n', "sweep.samples is missing"),
        ('[axes]\n"plant.inertia_kgm2" = { linear = [1e-5, 2e-5] }\n', "has no n"),
        ("[[", "the sweep text is not valid TOML"),
    ],
)
def test_sweep_messages_without_python_words(text, want):
    with pytest.raises(SweepError) as e:
        loads_sweep(text)
    msg = str(e.value)
    assert want in msg and "None" not in msg and "<string>" not in msg, msg


def test_output_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "out"
        run_sweep(loads_sweep(OK), out, processes=1)
    finally:
        os.umask(old)
    files = [out / "results.csv", out / "results.parquet", out / "sweep.json"]
    files += list((out / "batches").iterdir())
    assert {f.name: oct(f.stat().st_mode & 0o777) for f in files} == {
        f.name: "0o644" for f in files
    }


# ---- the process pool: workers die with their parent, leave signals to it -----------


def _signals_in_worker(_):
    return (
        signal.getsignal(signal.SIGINT) == signal.SIG_IGN,
        signal.getsignal(signal.SIGTERM) == signal.SIG_DFL,
    )


def test_pool_workers_leave_signals_to_the_parent():
    got = []
    run_jobs(_signals_in_worker, [(i,) for i in range(4)], lambda j, r: got.append(r), 2)
    assert got == [(True, True)] * 4


POOL_CHILD = textwrap.dedent(
    """
    import os, sys, time
    from rdc.sim.pool import run_jobs

    def job(i):
        with open(os.path.join(sys.argv[1], f"{os.getpid()}.tmp"), "w"):
            pass
        os.rename(os.path.join(sys.argv[1], f"{os.getpid()}.tmp"),
                  os.path.join(sys.argv[1], str(os.getpid())))
        time.sleep(600)

    run_jobs(job, [(0,), (1,)], lambda j, r: None, processes=2)
    """
)


def test_pool_workers_die_when_their_parent_is_killed(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    p = subprocess.Popen([sys.executable, "-c", POOL_CHILD, str(tmp_path)], env=env)
    pids = []
    try:
        deadline = time.monotonic() + 120
        while len([n for n in os.listdir(tmp_path) if n.isdigit()]) < 2:
            assert p.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        pids = [int(n) for n in os.listdir(tmp_path) if n.isdigit()]
        assert all(alive(w) for w in pids)
        p.kill()
        p.wait(30)
        deadline = time.monotonic() + 30
        while any(alive(w) for w in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(alive(w) for w in pids)
    finally:  # nothing of this test left running, whatever failed
        for pid in [p.pid, *pids]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        p.wait(30)


# ---- a local Dask cluster: nothing printed before a refusal; workers die with the sweep


def test_a_bad_scheduler_prints_nothing_before_its_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    (tmp_path / "ok.toml").write_text(OK)
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "ok.toml"), "--out", str(out), "--scheduler", "x"]) == 2
    got = capsys.readouterr()
    assert got.out == ""
    assert got.err.startswith("rdc-emu: error: --scheduler") and got.err.count("\n") == 1
    assert "on Dask scheduler" not in got.err and "Traceback" not in got.err
    assert not out.exists() and _temporaries(tmp_path) == []


def test_a_bad_scenario_of_a_sweep_prints_nothing_before_its_error(tmp_path, capsys):
    # every scenario is valid alone, one breaks a rule between keys (checked before running)
    (tmp_path / "bad.toml").write_text(
        OK.replace("[400.0, 800.0]", '[400.0, 800.0]\n"resolver.excitation_hz" = [8000.0, 10000.0]')
    )
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "bad.toml"), "--out", str(out)]) == 2
    got = capsys.readouterr()
    assert got.out == "" and got.err.count("\n") == 1, got.err
    assert got.err.startswith("rdc-emu: error:") and "scenarios" not in got.err
    assert not out.exists()


def test_local_cluster_workers_are_killed_by_the_kernel_with_their_parent(tmp_path):
    pytest.importorskip("distributed")
    from rdc.exec.dask_worker import death_signal

    client, cluster = sweep_mod._dask_client(None, 1, str(tmp_path))
    try:
        got = client.run(death_signal)
        pids = client.run(os.getppid)
    finally:
        client.close()
        cluster.close()
    assert list(got.values()) == [signal.SIGKILL]
    assert list(pids.values()) == [os.getpid()]


def test_sigkill_of_a_sweep_on_a_local_cluster_leaves_no_process(tmp_path):
    pytest.importorskip("distributed")
    if not sys.platform.startswith("linux"):
        pytest.skip("/proc")
    (tmp_path / "sw.toml").write_text(OK.replace("samples = 1", "samples = 500"))
    mark = f"{os.getpid()}-{tmp_path.name}"
    env = dict(os.environ, PYTHONPATH=os.getcwd(), RDC_TEST_MARK=mark)
    argv = [sys.executable, "-m", "rdc.cli", "sweep", str(tmp_path / "sw.toml")]
    argv += ["--out", str(tmp_path / "out"), "--workers", "2"]
    p = subprocess.Popen(
        argv, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        line = p.stderr.readline().decode()  # once the cluster is up and the sweep starts
        assert line.startswith("rdc-emu sweep: 1000 scenarios"), line
        deadline = time.monotonic() + 60
        while len(marked(mark)) < 3:  # the sweep and its two workers (at least)
            assert p.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        assert p.poll() is None  # mid-run
        os.kill(p.pid, signal.SIGKILL)
        p.wait(30)
        deadline = time.monotonic() + 30
        while marked(mark) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert marked(mark) == []
    finally:  # nothing of this test left running, whatever failed
        for pid in [p.pid, *marked(mark)]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        p.wait(30)
        p.stderr.close()
