"""Sweeps end to end (rdc.exec.sweep): same bits inline, on a process pool, on a Dask
LocalCluster, resumed after SIGKILL, after a lost Dask worker, and row by row with
``rdc-emu run``; the output store's rules."""

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from figcheck import capture_figures

from rdc.cli import main
from rdc.exec.sweep import run_sweep, scenario_toml
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_run import METRIC_COLUMNS, metric_columns, run_scenario
from rdc.exec.sweep_spec import SweepError
from rdc.exec.sweep_store import batches, read_results

SMALL = """
[sweep]
samples = 2
seed = 3

[set]
"run.duration_s" = 0.03

[axes]
"firmware.rdc" = ["traditional", "observer"]
"firmware.bandwidth_hz" = { linear = [400.0, 800.0], n = 2 }
"firmware.kt_over_j_est" = { uniform = [1000.0, 5000.0] }
"resolver.noise_v_rms" = { normal = [0.01, 0.002] }
"""


def _rows(table):
    """Rows without the wall time (the only column that may differ between runs)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in table.to_pylist()]


@pytest.fixture(scope="module")
def inline(tmp_path_factory):
    sw = loads_sweep(SMALL)
    out = tmp_path_factory.mktemp("inline") / "out"
    return sw, _rows(run_sweep(sw, out, processes=1))


def test_inline_equals_each_scenario_alone(inline):
    sw, rows = inline
    assert [r["index"] for r in rows] == list(range(sw.count)) == list(range(8))
    for r in rows:
        alone = metric_columns(run_scenario(sw.scenario(r["index"]))["metrics"])
        assert {c: r[c] for c in METRIC_COLUMNS} == alone
        assert r["run.seed"] == sw.run_seed(r["index"])


def test_process_pool_equals_inline(inline, tmp_path):
    sw, rows = inline
    assert _rows(run_sweep(sw, tmp_path / "pool", processes=2)) == rows
    # the results files agree with the table
    assert _rows(read_results(tmp_path / "pool")) == rows
    lines = (tmp_path / "pool" / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + len(rows)
    assert lines[0].split(",")[:5] == [
        "index",
        "firmware.rdc",
        "firmware.bandwidth_hz",
        "firmware.kt_over_j_est",
        "resolver.noise_v_rms",
    ]
    meta = json.loads((tmp_path / "pool" / "sweep.json").read_text())
    assert meta["count"] == 8 and meta["axes"][1]["values"] == [400.0, 800.0]
    assert (tmp_path / "pool" / "sweep.png").stat().st_size > 0


def test_printed_scenario_runs_to_the_same_row(inline, tmp_path, capsys):
    sw, rows = inline
    out = tmp_path / "s"
    run_sweep(sw, out, processes=1)
    capsys.readouterr()
    assert main(["sweep", str(out), "--scenario", "5"]) == 0
    text = capsys.readouterr().out
    assert text == scenario_toml(sw.scenario(5))
    (tmp_path / "row5.toml").write_text(text)
    assert main(["run", str(tmp_path / "row5.toml"), "--out", str(tmp_path / "r5")]) == 0
    summary = json.loads((tmp_path / "r5" / "summary.json").read_text())
    want = {c: rows[5][c] for c in METRIC_COLUMNS}
    assert metric_columns(summary["metrics"]) == want


def test_dask_local_cluster_equals_inline(inline, tmp_path):
    distributed = pytest.importorskip("distributed")
    sw, rows = inline
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        got = _rows(run_sweep(sw, tmp_path / "dask", client=client))
    assert got == rows


SLOW = """
[sweep]
seed = 11
[set]
"run.duration_s" = 0.8
[axes]
"firmware.bandwidth_hz" = { linear = [300.0, 900.0], n = 40 }
"""


def test_dask_worker_killed_mid_sweep(tmp_path):
    distributed = pytest.importorskip("distributed")
    sw = loads_sweep(SLOW)
    want = _rows(run_sweep(sw, tmp_path / "ref", processes=1))
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())
        box = {}
        t = threading.Thread(
            target=lambda: box.update(table=run_sweep(sw, tmp_path / "dask", client=client))
        )
        t.start()
        bdir = tmp_path / "dask" / "batches"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (bdir.exists() and any(bdir.glob("*.json"))):
            time.sleep(0.01)
        os.kill(pids[0], signal.SIGKILL)  # a worker dies while it holds a batch
        t.join(300)
        assert not t.is_alive()
    assert _rows(box["table"]) == want


def test_sigkill_then_resume_loses_and_duplicates_nothing(tmp_path):
    sw = loads_sweep(SLOW)
    want = _rows(run_sweep(sw, tmp_path / "ref", processes=1))
    (tmp_path / "s.toml").write_text(SLOW)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rdc.cli", "sweep", str(tmp_path / "s.toml"), "--out", str(out)]
    p = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    bdir = out / "batches"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
        bdir.exists() and len(list(bdir.glob("*.json"))) >= 2
    ):
        time.sleep(0.005)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(30)
    n_done = len(list(bdir.glob("*.json")))
    assert 2 <= n_done < len(batches(sw.count)), "the kill came too late to test a resume"
    assert not (out / "results.csv").exists() and not (out / "results.parquet").exists()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    assert _rows(read_results(out)) == want
    csv_idx = [int(line.split(",")[0]) for line in (out / "results.csv").read_text().split()[1:]]
    assert csv_idx == list(range(sw.count))


def test_a_different_sweep_in_the_directory_is_refused(inline, tmp_path):
    sw, _ = inline
    out = tmp_path / "o"
    run_sweep(sw, out, processes=1)
    other = loads_sweep(SMALL.replace("seed = 3", "seed = 4"))
    with pytest.raises(SweepError) as e:
        run_sweep(other, out, processes=1)
    assert e.value.key == "--out" and "different sweep" in str(e.value)
    # --force replaces it
    run_sweep(other, out, processes=1, force=True)
    assert json.loads((out / "sweep.json").read_text())["seed"] == 4


def test_foreign_directory_is_refused(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("x")
    with pytest.raises(SweepError) as e:
        run_sweep(loads_sweep(SMALL), out, processes=1)
    assert "holds no sweep" in str(e.value)
    assert (out / "thesis.tex").exists()


def test_missing_dask_says_how_to_install(monkeypatch, tmp_path):
    import builtins

    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(SweepError) as e:
        run_sweep(loads_sweep(SMALL), tmp_path / "o", workers=2)
    assert e.value.key == "--workers" and "rdc-emu[cluster]" in str(e.value)


@pytest.mark.parametrize(
    "args",
    [
        ["--metric", "overshoot_pct"],
        ["--metric", "overshoot_pct", "--x", "firmware.bandwidth_hz", "--y", "firmware.rdc"],
        ["--metric", "err_rms", "--x", "firmware.rdc", "--where", "firmware.bandwidth_hz=800"],
        ["--metric", "err_rms", "--x", "firmware.kt_over_j_est", "--y", "firmware.rdc"],
        ["--metric", "err_rms", "--x", "firmware.kt_over_j_est", "--y", "resolver.noise_v_rms"],
        [
            "--metric",
            "err_rms",
            "--x",
            "firmware.kt_over_j_est",
            "--y",
            "resolver.noise_v_rms",
            "--bins",
            "3",
            "--agg",
            "p95",
        ],
    ],
)
def test_plot_modes_write_png(inline, tmp_path, args):
    sw, _ = inline
    out = tmp_path / "s"
    run_sweep(sw, out, processes=1)
    png = tmp_path / "p.png"
    with capture_figures() as found:  # and legible (tests/figcheck.py)
        assert main(["plot", str(out), *args, "--png", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p for _, probs in found for p in probs] == []


@pytest.mark.parametrize(
    ("args", "key"),
    [
        (["--metric", "overshot"], "--metric"),
        (["--metric", "index"], "--metric"),
        (["--metric", "err_rms", "--x", "nope"], "--x"),
        (["--metric", "err_rms", "--where", "firmware.rdc=fast"], "--where"),
        (["--metric", "err_rms", "--where", "firmware.kt_over_j_est=1"], "--where"),
        (["--metric", "err_rms", "--bins", "1", "--x", "firmware.kt_over_j_est"], "--bins"),
    ],
)
def test_plot_bad_arguments_exit_2(inline, tmp_path, capsys, args, key):
    sw, _ = inline
    out = tmp_path / "s"
    run_sweep(sw, out, processes=1)
    capsys.readouterr()
    assert main(["plot", str(out), *args, "--png", str(tmp_path / "p.png")]) == 2
    assert key in capsys.readouterr().err
    assert not (tmp_path / "p.png").exists()


# ---- found in review


def test_a_diverging_scenario_is_a_row_with_a_fault(tmp_path):
    text = """
[set]
"run.duration_s" = 0.05
"plant.load_inertia_kgm2" = 1e-15
"plant.shaft_stiffness_nm_per_rad" = 1e9
[axes]
"plant.shaft_damping_nms_per_rad" = [0.0, 1e6]
"""
    rows = run_sweep(loads_sweep(text), tmp_path / "o", processes=1).to_pylist()
    assert len(rows) == 2
    assert any("non_finite" in r["faults"] for r in rows)
    for r in rows:  # every figure finite or None (JSON and parquet never carry NaN)
        assert all(v is None or math.isfinite(v) for v in r.values() if isinstance(v, float))


def test_resuming_under_other_code_is_refused(inline, tmp_path, monkeypatch):
    import rdc.exec.sweep_store as ST

    sw, _ = inline
    run_sweep(sw, tmp_path / "o", processes=1)
    monkeypatch.setattr(ST, "code_hash", lambda: "0000000000000000")
    with pytest.raises(SweepError) as e:
        run_sweep(sw, tmp_path / "o", processes=1)
    assert "other code" in str(e.value)
    run_sweep(sw, tmp_path / "o", processes=1, force=True)  # starts again
    assert json.loads((tmp_path / "o" / "sweep.json").read_text())["code"] == "0000000000000000"


def test_no_default_figure_is_not_a_crash(tmp_path):
    only_faults = '[sweep]\nmetrics = ["faults"]\n[set]\n"run.duration_s" = 0.01\n'
    only_faults += '[axes]\n"firmware.rdc" = ["traditional", "observer"]\n'
    one_value = '[set]\n"run.duration_s" = 0.01\n[axes]\n"adc.bits" = [12]\n'
    for i, text in enumerate((only_faults, one_value)):
        t = run_sweep(loads_sweep(text), tmp_path / f"o{i}", processes=1)
        assert t.num_rows >= 1 and not (tmp_path / f"o{i}" / "sweep.png").exists()


def test_workers_run_the_code_of_the_call(monkeypatch):
    """A fresh pool per call: a patch made between two calls is what the workers run."""
    import rdc.exec.sweep_run as R
    from rdc.exec.many import simulate_many

    scs = [scn_load(["run.duration_s=0.01"]) for _ in range(4)]
    simulate_many(scs, processes=2, chunk=1)
    monkeypatch.setattr(R, "run_scenario", lambda sc, firmware=None: {"patched": True})
    assert simulate_many(scs, processes=2, chunk=1) == [{"patched": True}] * 4


def scn_load(over):
    from rdc import scenario

    return scenario.load(None, over)


def test_plot_png_must_be_a_png_in_an_existing_directory(inline, tmp_path, capsys):
    sw, _ = inline
    out = tmp_path / "s"
    run_sweep(sw, out, processes=1)
    for png in (str(tmp_path / "nodir" / "x.png"), str(tmp_path / "x.svgz")):
        assert main(["plot", str(out), "--metric", "err_rms", "--png", png]) == 2
        assert "--png" in capsys.readouterr().err
    assert (
        main(
            [
                "plot",
                str(out),
                "--metric",
                "err_rms",
                "--x",
                "firmware.rdc",
                "--where",
                "firmware.bandwidth_hz=800",
            ]
        )
        == 0
    )
    assert (out / "plot-err_rms-firmware_rdc-firmware_bandwidth_hz_800.png").exists()
