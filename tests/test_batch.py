"""``rdc-emu run a.toml b.toml ... --out DIR`` (rdc.exec.batch): each run's outputs in
DIR/<stem>/, summary.csv, the same metrics as single runs, bad files named."""

import csv
import json

import pytest

from rdc.cli import main

A = "[run]\nduration_s = 0.03\n"
B = '[run]\nduration_s = 0.03\n[firmware]\nrdc = "traditional"\n'
BAD = '[firmware]\nrdc = "fast"\n'


@pytest.fixture
def files(tmp_path):
    (tmp_path / "a.toml").write_text(A)
    (tmp_path / "b.toml").write_text(B)
    (tmp_path / "bad.toml").write_text(BAD)
    return tmp_path


def _csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_batch_writes_each_run_and_summary_csv(files, capsys):
    out = files / "o"
    assert main(["run", str(files / "a.toml"), str(files / "b.toml"), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [".rdc-emu", "a", "b", "summary.csv"]
    for stem in ("a", "b"):
        assert {p.name for p in (out / stem).iterdir()} == {"plot.png", "summary.json", "trace.npz"}
    rows = _csv(out / "summary.csv")
    assert [r["scenario"] for r in rows] == ["a", "b"]
    # the same metrics as the single run of each file
    for r in rows:
        single = files / f"single-{r['scenario']}"
        assert main(["run", str(files / f"{r['scenario']}.toml"), "--out", str(single)]) == 0
        m = json.loads((single / "summary.json").read_text())["metrics"]
        assert float(r["overshoot_pct"]) == m["overshoot_pct"]
        assert float(r["err_rms"]) == m["err_rms"]
        assert r["faults"] == ";".join(m["faults"])
        assert json.loads((out / r["scenario"] / "summary.json").read_text())["metrics"] == m


def test_a_directory_of_files(files):
    d = files / "many"
    d.mkdir()
    (d / "x.toml").write_text(A)
    (d / "y.toml").write_text(B)
    out = files / "o"
    assert main(["run", str(d), "--out", str(out)]) == 0
    assert [r["scenario"] for r in _csv(out / "summary.csv")] == ["x", "y"]


def test_bad_file_named_and_nothing_run(files, capsys):
    out = files / "o"
    args = ["run", str(files / "a.toml"), str(files / "bad.toml"), "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "firmware.rdc" in err and "nothing was run" in err
    assert not out.exists()


def test_keep_going_runs_the_good_ones(files, capsys):
    out = files / "o"
    args = ["run", str(files / "a.toml"), str(files / "bad.toml"), "--out", str(out)]
    assert main([*args, "--keep-going"]) == 2
    assert "bad files not run: " in capsys.readouterr().err
    assert [r["scenario"] for r in _csv(out / "summary.csv")] == ["a"]


def test_same_stem_twice_refused(files, capsys):
    (files / "sub").mkdir()
    (files / "sub" / "a.toml").write_text(B)
    out = files / "o"
    assert (
        main(["run", str(files / "a.toml"), str(files / "sub" / "a.toml"), "--out", str(out)]) == 2
    )
    assert "same stem" in capsys.readouterr().err


def test_rerun_keeps_nothing_of_the_old_batch(files):
    out = files / "o"
    assert main(["run", str(files / "a.toml"), str(files / "b.toml"), "--out", str(out)]) == 0
    assert main(["run", str(files / "b.toml"), str(files / "a.toml"), "--out", str(out)]) == 0
    assert (
        main(
            [
                "run",
                str(files / "a.toml"),
                str(files / "a.toml").replace("a.toml", "b.toml"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    (files / "c.toml").write_text(A)
    assert main(["run", str(files / "c.toml"), str(files / "b.toml"), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [".rdc-emu", "b", "c", "summary.csv"]


def test_keep_going_with_every_file_bad_leaves_out_as_it_was(files, capsys):
    out = files / "o"
    assert main(["run", str(files / "a.toml"), str(files / "b.toml"), "--out", str(out)]) == 0
    before = sorted(p.name for p in out.iterdir())
    (files / "bad2.toml").write_text(BAD)
    args = ["run", str(files / "bad.toml"), str(files / "bad2.toml"), "--out", str(out)]
    assert main([*args, "--keep-going"]) == 2
    assert "left as it was" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == before


def test_a_file_named_like_the_marker_is_refused(files, capsys):
    (files / ".rdc-emu.toml").write_text(A)
    args = ["run", str(files / ".rdc-emu.toml"), str(files / "b.toml"), "--out", str(files / "m")]
    assert main(args) == 2
    assert "rename it" in capsys.readouterr().err
