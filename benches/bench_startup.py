"""Start-up: ``rdc-emu run --set run.duration_s=0.001`` as a new process, plot included,
with numba's cache warm and cold (an empty ``NUMBA_CACHE_DIR``: every jitted function
compiled), and the floor it is measured against: ``python -c "import numba, numpy"``
in the same session (target: warm start-up within 2x that floor).  No assertions on
speed.

    PYTHONPATH=$PWD .venv/bin/python benches/bench_startup.py   # the figures, printed
"""

import os
import subprocess
import sys
import tempfile
import time

from report import record

FLOOR = [sys.executable, "-c", "import numba, numpy"]

CMD = [sys.executable, "-m", "rdc.cli", "run", "--set", "run.duration_s=0.001"]


def _run(out, env=None):
    r = subprocess.run([*CMD, "--out", str(out)], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr


def test_import_floor(benchmark):
    benchmark.pedantic(lambda: subprocess.run(FLOOR, check=True), rounds=5, iterations=1)
    record(benchmark, "start-up floor: python -c 'import numba, numpy' (wall)", 16, ref=None)


def test_startup_warm(benchmark, tmp_path):
    _run(tmp_path / "w0")
    n = [0]

    def go():
        n[0] += 1
        _run(tmp_path / f"w{n[0]}")

    benchmark.pedantic(go, rounds=5, iterations=1)
    record(benchmark, "start-up: rdc-emu run 0.001 s, warm cache (wall)", 16, ref=None)


def test_startup_cold(benchmark, tmp_path):
    n = [0]

    def go():
        n[0] += 1
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache{n[0]}"))
        _run(tmp_path / f"c{n[0]}", env)

    benchmark.pedantic(go, rounds=1, iterations=1)
    record(benchmark, "start-up: rdc-emu run 0.001 s, cold cache (wall)", 16, ref=None)


def _best(argv, rounds, env=None):
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True, env=env)
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    """Print the floor, warm and cold start-up [s] (best of 5, 5, 1) and the warm ratio."""
    with tempfile.TemporaryDirectory(prefix="rdc-startup-") as d:
        subprocess.run([*CMD, "--out", os.path.join(d, "w")], check=True, capture_output=True)
        floor = _best(FLOOR, 5)
        warm = _best([*CMD, "--force", "--out", os.path.join(d, "w")], 5)
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(d, "cache"))
        cold = _best([*CMD, "--out", os.path.join(d, "c")], 1, env)
    print(f"import numba, numpy: {floor:.2f} s")
    print(f"run 0.001 s warm:    {warm:.2f} s  ({warm / floor:.2f}x the floor)")
    print(f"run 0.001 s cold:    {cold:.2f} s")


if __name__ == "__main__":
    main()


def test_startup_phases(benchmark):
    """The warm start-up phase by phase (``startup_phases.py`` in a fresh process, CPU s)."""
    import json
    from pathlib import Path

    script = Path(__file__).with_name("startup_phases.py")
    got = {}

    def go():
        r = subprocess.run(
            [sys.executable, str(script), "--json"], capture_output=True, text=True, check=True
        )
        got["phases"] = json.loads(r.stdout)

    go()  # the cache is warm
    benchmark.pedantic(go, rounds=1, iterations=1)
    record(
        benchmark,
        "start-up phases: rdc-emu run 0.001 s in one process (CPU s)",
        16,
        ref=None,
        phases={name: s for name, s in got["phases"]},
    )
