"""SIGTERM in the middle of the commands that run process pools (``datasheet --match``,
``sweep --firmware-c``), sent to the command alone or to its whole process group (as a
terminal or a service manager does): exit 143 with one line and no traceback, ``--out``
byte for byte as it was, no temporary and no process left."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from procs import marked

from rdc.cli import main
from rdc.exec.sweep import run_sweep
from rdc.exec.sweep_parse import loads_sweep

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")

ROOT = Path(__file__).resolve().parent.parent
STOPPED = "rdc-emu: SIGTERM: stopped, temporary output removed"


def _tree(path):
    """Every file under ``path`` (hidden ones too) with its bytes."""
    path = Path(path)
    return {
        str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()
    }


def _temporaries(parent):
    return sorted(n for n in os.listdir(parent) if n.startswith((".rdc-tmp-", ".rdc-old-")))


def _catches_sigterm(pid):
    with open(f"/proc/{pid}/status") as f:
        cgt = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt:"))
    return bool(cgt >> (signal.SIGTERM - 1) & 1)


def _terminate_mid_run(argv, mark, to_group, startup=None, env=None):
    """Run ``rdc-emu argv`` in its own session; once its handlers are in place (and its
    ``startup`` line printed) and its pool's workers run, SIGTERM it (or its group).
    Returns (exit code, stderr); asserts that no process of it is left."""
    env = dict(os.environ, **(env or {}), PYTHONPATH=str(ROOT), RDC_TEST_MARK=mark)
    p = subprocess.Popen(
        [sys.executable, "-m", "rdc.cli", *argv],
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = p.stderr.readline() if startup else ""
        assert first.startswith(startup or ""), first
        deadline = time.monotonic() + 120
        while not (_catches_sigterm(p.pid) and len(marked(mark)) >= 3):  # two workers
            assert p.poll() is None and time.monotonic() < deadline, p.stderr.read()
            time.sleep(0.01)
        if to_group:
            os.killpg(p.pid, signal.SIGTERM)
        else:
            p.send_signal(signal.SIGTERM)
        err = first + p.stderr.read()
        rc = p.wait(120)
        deadline = time.monotonic() + 30
        while marked(mark) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert marked(mark) == []
        return rc, err
    finally:  # nothing of this test left running, whatever failed
        for pid in [p.pid, *marked(mark)]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        p.wait(30)
        p.stderr.close()


def _one_line(err, startup=None):
    lines = err.splitlines()
    if startup:
        assert lines and lines[0].startswith(startup), err
        lines = lines[1:]
    assert len(lines) == 1 and lines[0].startswith(STOPPED), err
    assert "Traceback" not in err and "Exception ignored" not in err, err


@pytest.mark.parametrize("to_group", [False, True], ids=["pid", "group"])
def test_sigterm_of_datasheet_match(tmp_path, to_group):
    out = tmp_path / "out"
    assert main(["run", "--set", "run.duration_s=0.01", "--out", str(out)]) == 0
    before = _tree(out)
    mark = f"{os.getpid()}-{tmp_path.name}"
    rc, err = _terminate_mid_run(
        ["datasheet", "--match", "ad2s1210", "--out", str(out)], mark, to_group
    )
    assert rc == 143, err
    _one_line(err)
    assert f"{out} left as it was" in err
    assert _tree(out) == before
    assert _temporaries(tmp_path) == []


OLD = """
[sweep]
samples = 1
[set]
"run.duration_s" = 0.02
[axes]
"command.amplitude_rpm" = [100.0, 300.0]
"""

NEW = """
[sweep]
samples = 40
[set]
"run.duration_s" = 0.2
[axes]
"command.amplitude_rpm" = [100.0, 300.0]
"""


@pytest.mark.parametrize("to_group", [False, True], ids=["pid", "group"])
def test_sigterm_of_sweep_firmware_c(tmp_path, to_group):
    out = tmp_path / "out"
    run_sweep(loads_sweep(OLD), out, processes=1)  # a finished sweep the new one replaces
    before = _tree(out)
    (tmp_path / "new.toml").write_text(NEW)
    firmware = [str(ROOT / "examples/sil/isr.c"), str(ROOT / "examples/sil/filters.c")]
    argv = ["sweep", str(tmp_path / "new.toml"), "--out", str(out), "--force"]
    argv += ["--firmware-c", *firmware]
    mark = f"{os.getpid()}-{tmp_path.name}"
    startup = "rdc-emu sweep: 80 scenarios"
    cache = {"RDC_SIL_CACHE": str(tmp_path.parent / "sil-cache")}
    rc, err = _terminate_mid_run(argv, mark, to_group, startup=startup, env=cache)
    assert rc == 143, err
    _one_line(err, startup)
    assert _tree(out) == before  # the old sweep put back
    assert _temporaries(tmp_path) == []
