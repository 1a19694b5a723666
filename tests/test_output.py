"""The output rule of every command (``rdc.io.output``): the whole set is replaced atomically,
foreign directories need --force, interrupted or killed runs leave no temporaries behind."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from rdc.cli import main
from rdc.errors import Interrupted
from rdc.io import output

SHORT = ["--set", "run.duration_s=0.02"]
RUN_SET = [".rdc-emu", "plot.png", "summary.json", "trace.npz"]


def _temporaries(parent):
    return sorted(n for n in os.listdir(parent) if n.startswith((".rdc-tmp-", ".rdc-old-")))


def _err_line(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


# ---- the whole set is replaced ----------------------------------------------------------


def test_foreign_directory_is_refused_without_force(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["run", "--out", str(out), *SHORT]) == 2
    err = _err_line(capsys)
    assert "--out" in err and "--force" in err
    assert os.listdir(out) == ["notes.txt"]
    assert main(["run", "--out", str(out), *SHORT, "--force"]) == 0
    assert sorted(os.listdir(out)) == RUN_SET
    assert _temporaries(tmp_path) == []


def test_name_clash_is_part_of_the_old_set(tmp_path, capsys):
    """``DIR/trace.npz`` a directory (with a file in it): replaced cleanly, no traceback."""
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *SHORT, "--set", "run.record=false"]) == 0
    (out / "trace.npz").mkdir()
    (out / "trace.npz" / "x").write_text("x")
    (out / "plot.png").mkdir()
    assert main(["run", "--out", str(out), *SHORT]) == 0
    assert sorted(os.listdir(out)) == RUN_SET
    assert (out / "trace.npz").is_file() and (out / "plot.png").is_file()
    with np.load(out / "trace.npz") as z:
        assert z["t"].size == 320
    assert _temporaries(tmp_path) == []


def test_a_set_without_marker_is_refused(tmp_path, capsys):
    """Only the marker makes a directory an rdc-emu set, whatever names it holds."""
    out = tmp_path / "out"
    out.mkdir()
    for name in ("summary.json", "trace.npz", "plot.png"):
        (out / name).write_text("old")
    assert main(["run", "--out", str(out), *SHORT, "--set", "run.record=false"]) == 2
    assert "--out" in _err_line(capsys)
    assert sorted(os.listdir(out)) == ["plot.png", "summary.json", "trace.npz"]


@pytest.mark.parametrize("which", ["empty", "dot", "cwd", "parent_of_cwd", "root", "home"])
def test_dangerous_out_is_refused(tmp_path, monkeypatch, capsys, which):
    work = tmp_path / "work"
    work.mkdir()
    (work / "mine.txt").write_text("x")
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    out = {
        "empty": "",
        "dot": ".",
        "cwd": str(work),
        "parent_of_cwd": str(tmp_path),
        "root": "/",
        "home": str(tmp_path / "home"),
    }[which]
    assert main(["run", "--out", out, *SHORT, "--force"]) == 2
    assert "--out" in _err_line(capsys)
    assert sorted(os.listdir(work)) == ["mine.txt"]
    assert sorted(os.listdir(tmp_path)) == ["home", "work"]


def test_bode_replaces_a_run_set(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *SHORT]) == 0
    bode = ["bode", "--response", "sensor-position", "--from", "200", "--to", "400"]
    assert main([*bode, "--points", "2", "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == [".rdc-emu", "bode.csv", "bode.json", "bode.png"]
    assert (out / ".rdc-emu").read_text() == "bode\n"


def test_vectors_replaces_a_run_set_and_refuses_foreign_before_simulating(
    tmp_path, monkeypatch, capsys
):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *SHORT]) == 0
    assert main(["vectors", "--out", str(out), *SHORT]) == 0
    names = sorted(os.listdir(out))
    assert "trace.npz" not in names and "plot.png" not in names and "meta.json" in names
    capsys.readouterr()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")

    def no_simulation(*a, **k):
        raise AssertionError("simulated before checking --out")

    monkeypatch.setattr("rdc.sim.driver.simulate", no_simulation)
    assert main(["vectors", "--out", str(mine), *SHORT]) == 2
    assert "--out" in _err_line(capsys)
    assert os.listdir(mine) == ["notes.txt"]


def test_tune_refuses_a_foreign_directory(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    assert main(["tune", "--phase-margin", "45", "--out", str(mine)]) == 2
    assert "--out" in _err_line(capsys)


# ---- stale temporaries, signals ---------------------------------------------------------


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    dead = tmp_path / f".rdc-tmp-{_dead_pid()}-abc"
    dead_old = tmp_path / f".rdc-old-{_dead_pid()}-abc"
    alive = tmp_path / f".rdc-tmp-{os.getppid()}-abc"  # a live process's: kept
    ancient = tmp_path / f".rdc-tmp-{os.getppid()}-old"  # a live process's, a day old
    foreign = tmp_path / ".rdc-tmpfoo"  # not our pattern: never touched
    for d in (dead, dead_old, alive, ancient, foreign):
        d.mkdir()
        (d / "trace.npz").write_text("x")
    day_ago = time.time() - output.STALE_AGE_S - 60
    os.utime(ancient, (day_ago, day_ago))
    assert main(["run", "--out", str(tmp_path / "out"), *SHORT]) == 0
    left = sorted(os.listdir(tmp_path))
    assert left == sorted(["out", alive.name, foreign.name])


def _start_run(out, *extra):
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    cmd = [sys.executable, "-m", "rdc.cli", "run", "--out", str(out)]
    cmd += ["--set", "run.duration_s=30", "--set", "run.record=true", *extra]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_temporary(proc, parent, timeout=120):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if _temporaries(parent):
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.005)
    raise AssertionError("no temporary directory appeared")


def _signal_at(monkeypatch, owner, name, sig, nth):
    """Send ``sig`` to this process from within the ``nth`` call of ``owner.name``, just
    before the real call: the interrupt lands at that point, whatever the timing."""
    real = getattr(owner, name)
    calls = []

    def wrapper(*a, **k):
        calls.append(1)
        if len(calls) == nth:
            os.kill(os.getpid(), sig)
        return real(*a, **k)

    monkeypatch.setattr(owner, name, wrapper)
    return calls


@pytest.mark.parametrize(
    "sig, code, where, nth",
    [
        # the streamed trace's part files, written while the run goes on
        (signal.SIGTERM, 143, "stream_append", 1),
        (signal.SIGTERM, 143, "stream_append", 5),
        (signal.SIGINT, 130, "stream_append", 3),
        # the member's close: zipfile then refuses to close the archive (a ValueError)
        (signal.SIGTERM, 143, "member_close", 1),
        (signal.SIGINT, 130, "member_close", 7),
        (signal.SIGTERM, 143, "savefig", 1),
        (signal.SIGTERM, 143, "write_atomic", 1),
    ],
)
def test_signal_while_writing_cleans_up_and_exits_with_one_line(
    tmp_path, capsys, monkeypatch, sig, code, where, nth
):
    import zipfile

    import matplotlib.figure

    import rdc.io.output
    import rdc.io.stream

    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *SHORT, "--set", "run.record=false"]) == 0
    capsys.readouterr()
    owner, name = {
        "stream_append": (rdc.io.stream.ColumnFiles, "append"),
        "member_close": (zipfile._ZipWriteFile, "close"),
        "savefig": (matplotlib.figure.Figure, "savefig"),
        "write_atomic": (rdc.io.output, "write_atomic"),
    }[where]
    calls = _signal_at(monkeypatch, owner, name, sig, nth)
    rc = main(["run", "--out", str(out), *SHORT, "--set", "run.record=true"])
    err = capsys.readouterr().err
    assert len(calls) >= nth  # the interrupt came where it was meant to
    assert rc == code, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert signal.Signals(sig).name in err
    assert _temporaries(tmp_path) == []
    # the old set is untouched
    assert sorted(os.listdir(out)) == [".rdc-emu", "summary.json"]


def _wait_for_handlers(proc, timeout=120):
    """Wait until ``proc`` catches SIGTERM (its SigCgt mask in /proc): the command line's
    handlers are installed (Python catches SIGINT from the start, SIGTERM only then)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        with open(f"/proc/{proc.pid}/status") as f:
            cgt = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt:"))
        if cgt >> (signal.SIGTERM - 1) & 1:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.005)
    raise AssertionError("the command never installed its signal handlers")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_cleans_up_and_exits_with_one_line(tmp_path, sig, code):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *SHORT, "--set", "run.record=false"]) == 0
    # in the command (importing or simulating 3600 s, half a minute or more): sent once
    # the command's handlers are in place (rdc.io.output.signals_raise), not after a guess
    proc = _start_run(out, "--set", "run.duration_s=3600", "--set", "run.record=false")
    _wait_for_handlers(proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert signal.Signals(sig).name in err
    assert _temporaries(tmp_path) == []
    # the old set is untouched
    assert sorted(os.listdir(out)) == [".rdc-emu", "summary.json"]


def test_sigkill_leaves_a_temporary_that_the_next_run_removes(tmp_path):
    out = tmp_path / "out"
    proc = _start_run(out)
    _wait_for_temporary(proc, tmp_path)
    proc.kill()
    proc.communicate(timeout=60)
    assert _temporaries(tmp_path) != []
    assert main(["run", "--out", str(out), *SHORT]) == 0
    assert _temporaries(tmp_path) == []
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_nested_output_sets_are_kept(tmp_path):
    """The default places nest (``out/bode`` in ``out``): rerunning ``run --out out``
    replaces the run's set and keeps the other command's set inside it."""
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *SHORT]) == 0
    bode = ["bode", "--response", "sensor-position", "--from", "200", "--to", "400"]
    assert main([*bode, "--points", "2", "--out", str(out / "bode")]) == 0
    (out / "scratch").mkdir()  # not a set: part of the old run's set (DIR has the marker)
    assert main(["run", "--out", str(out), *SHORT, "--set", "run.record=false"]) == 0
    assert sorted(os.listdir(out)) == [".rdc-emu", "bode", "summary.json"]
    assert sorted(os.listdir(out / "bode")) == [".rdc-emu", "bode.csv", "bode.json", "bode.png"]
    assert _temporaries(tmp_path) == []


# ---- found in review: inputs inside --out, symlinks, a batch's runs under a single run


def test_an_input_inside_out_is_refused(tmp_path, capsys):
    out = tmp_path / "ow"
    assert main(["run", "--out", str(out), *SHORT]) == 0
    (out / "my.toml").write_text("[run]\nduration_s = 0.02\n")
    assert main(["run", str(out / "my.toml"), "--out", str(out)]) == 2
    assert "does not hold the input" in capsys.readouterr().err
    (tmp_path / "s.toml").write_text("")
    assert (
        main(
            ["run", str(tmp_path / "s.toml"), "--overlay", str(out / "my.toml"), "--out", str(out)]
        )
        == 2
    )
    assert (out / "my.toml").exists()


def test_a_symlink_out_is_refused(tmp_path, capsys):
    (tmp_path / "t0").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "t0")
    assert main(["run", "--out", str(tmp_path / "link"), *SHORT]) == 2
    assert "symbolic link" in capsys.readouterr().err
    assert (tmp_path / "link").is_symlink()


def test_a_single_run_over_a_batch_keeps_none_of_its_runs(tmp_path):
    for n in ("a", "b"):
        (tmp_path / f"{n}.toml").write_text("[run]\nduration_s = 0.02\n")
    out = tmp_path / "bt"
    assert main(["run", str(tmp_path / "a.toml"), str(tmp_path / "b.toml"), "--out", str(out)]) == 0
    assert main(["run", str(tmp_path / "a.toml"), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        ".rdc-emu",
        "plot.png",
        "summary.json",
        "trace.npz",
    ]


# ---- the one JSON writer, CSV cell, non-finite rule and progress reporter ----------------


def test_write_json_is_atomic_and_keeps_the_usual_mode(tmp_path):
    path = tmp_path / "a.json"
    output.write_json(path, {"x": np.float64(0.5), "n": np.int32(3), "v": np.arange(2)})
    assert path.read_text() == '{\n  "x": 0.5,\n  "n": 3,\n  "v": [\n    0,\n    1\n  ]\n}\n'
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    with pytest.raises(ValueError):  # non-finite: rdc.fmt.finite_or_none first
        output.write_json(path, {"x": float("nan")})
    assert path.read_text().startswith('{\n  "x": 0.5')  # the old file left whole
    assert sorted(os.listdir(tmp_path)) == ["a.json"]  # no temporary left behind
    output.write_json(path, [1], indent=1)
    assert path.read_text() == "[\n 1\n]\n"


def test_one_csv_cell_and_non_finite_rule():
    from rdc.fmt import csv_cell, finite_or_none, fmt_metric

    assert [csv_cell(v) for v in (None, True, 0.1, 3, "a")] == ["", "true", "0.1", "3", "a"]
    inf = float("inf")
    got = finite_or_none({"a": [1.0, inf, (float("nan"), 2)], "b": -inf, "c": "x"})
    assert got == {"a": [1.0, None, [None, 2]], "b": None, "c": "x"}
    got = [fmt_metric(None), fmt_metric(1 / 3, " s"), fmt_metric(7, "x")]
    assert got == ["-", "0.3333 s", "7x"]


def test_progress_is_quiet_off_a_terminal(capsys):
    import io

    from rdc.progress import Progress, shown

    buf = io.StringIO()
    assert not shown(buf) and not shown(None)
    with Progress(10, "ISR", buf) as bar:
        bar.update(4, "half")
        bar.update(6)
    assert buf.getvalue() == "" and capsys.readouterr() == ("", "")


class _SignalInFinalizer:
    """Collected at once; its ``__del__`` receives SIGTERM (where Python ignores
    exceptions, as in a process pool's closing pipes)."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(100):  # the handler runs here, inside __del__
            pass


def test_a_signal_inside_a_finalizer_is_not_lost(capfd):
    from rdc.io.output import signals_raise

    with pytest.raises(Interrupted) as e:
        with signals_raise():
            _SignalInFinalizer()
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:  # delivered again: it raises here
                pass
    assert e.value.signum == signal.SIGTERM
    assert "Exception ignored" not in capfd.readouterr().err


def test_a_child_forked_before_its_signal_set_up_dies_of_the_signal(capfd):
    from rdc.io.output import signals_raise

    with signals_raise():
        pid = os.fork()
        if pid == 0:  # the child: whatever happens, it never returns into pytest
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(10**6):
                    pass
                os._exit(0)
            except BaseException:
                os._exit(7)
        _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGTERM, status
    assert "Traceback" not in capfd.readouterr().err
