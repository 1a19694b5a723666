"""``rdc-emu bode``, ``tune`` and ``paper``: outputs and bad input."""

import json
import os

import numpy as np
import pytest

from rdc.cli import main


def test_bode_writes_csv_json_png(tmp_path):
    out = tmp_path / "b"
    rc = main(
        [
            "bode",
            "--response",
            "sensor-position",
            "--from",
            "20",
            "--to",
            "800",
            "--points",
            "6",
            "--out",
            str(out),
            "--set",
            "firmware.rdc=traditional",
        ]
    )
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == [
        ".rdc-emu",
        "bode.csv",
        "bode.json",
        "bode.png",
    ]
    info = json.loads((out / "bode.json").read_text())
    # 6 log-spaced points: the interpolated -3 dB point is coarse but near 600 Hz
    assert len(info["f_hz"]) == 6 and 500 < info["minus_3db_hz"] < 700
    assert any("equation (1)" in k for k in info["analytic"])
    lines = (out / "bode.csv").read_text().splitlines()
    assert lines[0] == "f_hz,mag_db,phase_deg,reliable" and len(lines) == 7
    assert all(x in (True, False) for x in info["reliable"])


def test_bode_stiffness_has_td_est_column(tmp_path):
    out = tmp_path / "s"
    assert (
        main(
            [
                "bode",
                "--response",
                "stiffness",
                "--from",
                "20",
                "--to",
                "200",
                "--points",
                "3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "h2_mag_db" in (out / "bode.csv").read_text().splitlines()[0]


def test_bode_bad_input_exit_2_nothing_written(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["bode", "--response", "speed", "--out", str(out)]) == 2
    assert "--response" in capsys.readouterr().err
    assert (
        main(["bode", "--response", "stiffness", "--from", "500", "--to", "100", "--out", str(out)])
        == 2
    )
    assert "--to = 100" in capsys.readouterr().err
    assert (
        main(
            [
                "bode",
                "--response",
                "stiffness",
                "--out",
                str(out),
                "--set",
                "firmware.bandwidth_hz=-1",
            ]
        )
        == 2
    )
    assert "firmware.bandwidth_hz" in capsys.readouterr().err
    assert not out.exists()


def test_tune_reports_the_gain(tmp_path):
    out = tmp_path / "t"
    assert (
        main(
            ["tune", "--phase-margin", "45", "--out", str(out), "--set", "firmware.rdc=traditional"]
        )
        == 0
    )
    res = json.loads((out / "tune.json").read_text())
    assert res["kvp"] > 0 and 100 < res["measured"]["crossover_hz"] < 1000
    assert abs(res["measured"]["phase_margin_deg"] - 45) < 8
    assert main(["tune", "--phase-margin", "120", "--out", str(tmp_path / "x")]) == 2


def test_paper_writes_report(tmp_path):
    """... into a directory of an earlier run, whose files are all gone afterwards."""
    out = tmp_path / "p"
    assert main(["run", "--out", str(out), "--set", "run.duration_s=0.01"]) == 0
    assert main(["paper", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert not names & {"trace.npz", "plot.png", "summary.json"}
    assert (out / ".rdc-emu").read_text() == "paper\n"
    assert {"report.md", "paper.json", "c4_fig7.png", "c7_decoupling.png"} <= names
    claims = json.loads((out / "paper.json").read_text())["claims"]
    assert [c["id"] for c in claims] == ["C1", "C2", "C3", "C4", "C5", "C6", "C7"]
    assert all(c["passed"] for c in claims)
    report = (out / "report.md").read_text()
    for fig in ("c1_rdc_bode.png", "c3_open_loops.png", "sensor_bode.png"):
        assert fig in report and (out / fig).exists()


BODE = ["bode", "--response", "sensor-position"]


def _refused(capsys, argv, *words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    for w in words:
        assert w in err, err
    return err


def test_bode_bounds_points_and_from_before_measuring(tmp_path, capsys, monkeypatch):
    def no_measurement(*a, **k):
        raise AssertionError("measured before refusing")

    monkeypatch.setattr("rdc.analysis.freqresp.measure", no_measurement)
    out = str(tmp_path / "b")
    _refused(capsys, [*BODE, "--points", "1000000000", "--out", out], "--points", "2..500")
    _refused(capsys, [*BODE, "--points", "100000", "--out", out], "--points")
    _refused(capsys, [*BODE, "--points", "1", "--out", out], "--points")
    # a lowest frequency whose dwell would last hours names --from and its range
    err = _refused(
        capsys, [*BODE, "--from", "1e-6", "--to", "10", "--points", "2", "--out", out], "--from"
    )
    assert "run.duration_s" not in err and "0.1..8000 Hz" in err
    _refused(capsys, [*BODE, "--from", "nan", "--out", out], "--from")
    _refused(capsys, [*BODE, "--to", "9000", "--out", out], "--to", "8000")
    # an estimated run time above the limit is refused unless --yes
    long = [*BODE, "--from", "0.1", "--to", "0.5", "--points", "500", "--out", out]
    _refused(capsys, long, "--yes", "min")
    assert not os.path.exists(out)


def test_bode_estimate_counts_every_dwell():
    from rdc.analysis import bode

    f = np.geomspace(0.1, 0.5, 500)
    t, n = bode.estimate_s(f, 16000)
    assert t > bode.TIME_LIMIT_S and n > 4e8
    t, n = bode.estimate_s(np.geomspace(10, 2000, 30), 16000)
    assert t < 5 and 1e5 < n < 2e5  # the default measurement: seconds


@pytest.mark.parametrize(
    "sets, response, key",
    [
        (["run.duration_s=2"], "sensor-position", "run.duration_s"),
        (["run.decimate=10"], "sensor-position", "run.decimate"),
        (["run.record=false"], "velocity-open", "run.record"),
        (["motion.kind=sine", "motion.frequency_hz=10"], "sensor-position", "motion.kind"),
        (["motion.speed_rpm=100"], "velocity-closed", "motion"),
    ],
)
def test_bode_refuses_settings_it_would_ignore(tmp_path, capsys, sets, response, key):
    argv = ["bode", "--response", response, "--out", str(tmp_path / "b")]
    for s in sets:
        argv += ["--set", s]
    err = _refused(capsys, argv, key, "does not apply")
    assert err.startswith(f"rdc-emu: error: {key}")


@pytest.mark.parametrize(
    "setting", ["command.amplitude_rpm=5000", "disturbance.kind=step", "command.kind=velocity_ramp"]
)
def test_bode_refuses_a_scenario_command_or_load(setting, capsys):
    args = ["bode", "--response", "velocity-closed", "--points", "2", "--set", setting]
    assert main([*args, "--out", "/tmp/never-written-bode"]) == 2
    assert setting.split("=")[0] in capsys.readouterr().err
