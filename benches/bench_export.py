"""Export speed (``rdc-emu export``): a 10 s run at full rate (16 kHz, 160 000 rows of 13
SI columns and 41 registers) written as MDF4, VCD (+ .gtkw), CSV and Parquet.  The run
and one export per format (imports, the VCD kernel's compile or cache load, the scenario's
register scales) are outside the timing; the figure is the export alone, from trace.npz
on disk to the renamed file.  No assertions on speed.
"""

import os

import pytest
from report import record

from rdc.cli import main
from rdc.io.export import FORMATS, export_run

DURATION = 10.0
ISR_HZ = 16000


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("bench_export") / "run")
    assert main(["run", "--set", f"run.duration_s={DURATION}", "--out", d]) == 0
    return d


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_export(benchmark, run_dir, fmt, tmp_path):
    pytest.importorskip({"mf4": "asammdf", "vcd": "vcd"}.get(fmt, "pyarrow"))
    out = str(tmp_path / f"trace{FORMATS[fmt]}")
    export_run(run_dir, fmt, out, force=True)  # warm: imports, compile, scales
    info = benchmark.pedantic(
        lambda: export_run(run_dir, fmt, out, force=True), rounds=3, iterations=1
    )
    size = sum(os.path.getsize(p) for p in info["paths"])
    npz = os.path.getsize(os.path.join(run_dir, "trace.npz"))
    record(
        benchmark,
        f"export: {DURATION:g} s full-rate run as {fmt}",
        int(DURATION * ISR_HZ),
        sim_seconds=DURATION,
        ref=None,
        file_mb=size / 1e6,
        trace_npz_mb=npz / 1e6,
        mb_per_s=size / 1e6 / benchmark.stats.stats.min,
    )
