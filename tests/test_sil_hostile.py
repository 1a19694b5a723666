"""Hostile C firmware and flags: the compile cache cannot be fooled by flags that change the
compiler's output, and processes the firmware forks do not outlive the run."""

import os
import time

import pytest

from rdc.cli import main
from rdc.sil.build import prepare

STUB = """#include "rdc_sil.h"
#include <stdio.h>
#include <unistd.h>
typedef struct { int64_t n; } st_t;
size_t rdc_sil_state_size(void) { return sizeof(st_t); }
void rdc_sil_reset(void *s) { ((st_t *)s)->n = 0; }
void rdc_sil_isr(void *s, const rdc_sil_in *in, rdc_sil_out *out)
{
    int64_t k = in->isr_count;
    ((st_t *)s)->n++;
    BODY
    out->i_cmd = 0;
}
"""


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("RDC_SIL_CACHE", str(tmp_path_factory.getbasetemp() / "sil-cache"))


def _stub(tmp_path, body, name="fw.c"):
    p = tmp_path / name
    p.write_text(STUB.replace("BODY", body))
    return str(p)


@pytest.mark.parametrize("flag", ["-o x.so", "-oX", "-M", "-MD", "-MMD", "-E", "-S", "-c"])
def test_output_changing_flags_refused(tmp_path, capsys, flag):
    src = _stub(tmp_path, "")
    out = tmp_path / "out"
    argv = ["run", "--set", "run.duration_s=0.002", "--firmware-c", src, f"--cflags={flag}"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--cflags" in err and "changes what the compiler writes" in err
    assert not out.exists()


def test_cache_keyed_by_source_bytes(tmp_path):
    """Two sources whose preprocessed text is the same except for what only their bytes
    tell apart (a comment) get separate cache entries: the key holds the bytes."""
    a = _stub(tmp_path, "/* a */", "a.c")
    b = _stub(tmp_path, "/* b */", "b.c")
    fa, fb = prepare([a]), prepare([b])
    assert fa.library != fb.library and not fb.cache_hit


def test_forked_daemon_does_not_hang_or_outlive_the_run(tmp_path):
    pidfile = tmp_path / "daemon.pid"
    body = (
        "if (k == 3) { pid_t p = fork(); if (p == 0) { "
        f'FILE *f = fopen("{pidfile}", "w"); fprintf(f, "%d", (int)getpid()); fclose(f); '
        "sleep(120); _exit(0); } }"
    )
    src = _stub(tmp_path, body)
    out = tmp_path / "out"
    t0 = time.monotonic()
    argv = ["run", "--set", "run.duration_s=0.01", "--firmware-c", src, "--isr-timeout", "5"]
    assert main([*argv, "--out", str(out)]) == 0
    assert time.monotonic() - t0 < 60  # not a timing claim: it would otherwise hang forever
    assert (out / "summary.json").is_file()
    for _ in range(100):  # the daemon wrote its pid before it was killed
        if pidfile.exists() and pidfile.read_text():
            break
        time.sleep(0.02)
    pid = int(pidfile.read_text())
    for _ in range(100):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        # a killed child not yet reaped by init is a zombie: count it as gone
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split(")")[-1].split()[0] == "Z":
                    break
        except FileNotFoundError:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, 9)
        pytest.fail(f"the process {pid} the firmware forked outlived the run")
