"""Tests of the ``rdc-emu`` command line (rdc.cli, rdc.io.summary): outputs, overrides, exit codes.

Most calls go through ``rdc.cli.main(argv)`` in-process (no interpreter start-up, the jitted
kernels are already loaded); a few run ``python -m rdc.cli`` in a subprocess for the real
exit codes.  Runs are 20-50 ms of simulated time.
"""

import argparse
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from firmware_model.registers import STATE_DTYPE
from rdc import __version__
from rdc.cli import main
from rdc.cli.parser import build_parser
from rdc.scenario import loads
from rdc.sim import timeline
from rdc.sim.driver import build, simulate

SHORT = ["--set", "run.duration_s=0.05"]
OUTPUTS = [".rdc-emu", "plot.png", "summary.json", "trace.npz"]


def _cli(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "rdc.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def _summary(out):
    with open(out / "summary.json") as f:
        return json.load(f)


def _no_temp_dirs(parent):
    leftovers = [n for n in os.listdir(parent) if n.startswith(".rdc-tmp-")]
    assert leftovers == [], leftovers


# ---- help, version ----------------------------------------------------------------------


def test_help_and_version_exit_0():
    r = _cli("--help")
    assert r.returncode == 0, r.stderr
    assert "run" in r.stdout and "usage" in r.stdout.lower()
    r = _cli("--version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"rdc-emu {__version__}"
    r = _cli("run", "--help")
    assert r.returncode == 0 and "--set" in r.stdout and "--reference" in r.stdout


def test_no_command_prints_usage_and_exits_2(capsys):
    with pytest.raises(SystemExit) as e:
        main([])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: rdc-emu") and "required: COMMAND" in err
    r = _cli()
    assert r.returncode == 2 and r.stderr.startswith("usage: rdc-emu") and r.stdout == ""


def _subparsers():
    """``{command: its argparse parser}`` of the whole ``rdc-emu`` tree."""
    top = build_parser()
    (sub,) = [a for a in top._actions if isinstance(a, argparse._SubParsersAction)]
    return top, sub.choices


def test_every_option_of_every_command_has_help():
    top, commands = _subparsers()
    assert set(commands) == {
        "run", "bode", "tune", "vectors", "calibrate", "capture", "paper", "datasheet",
        "sweep", "plot", "ranges", "export", "sil-header", "bench", "defaults", "cordic-table",
    }  # fmt: skip
    missing = []
    for name, p in [("rdc-emu", top), *commands.items()]:
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                continue
            text = a.help if isinstance(a.help, str) else ""
            if a.help == argparse.SUPPRESS or not text.strip():
                missing.append(f"{name} {a.option_strings or a.dest}")
        assert p.get_default("func") is not None or name == "rdc-emu", name
    assert missing == []


def test_firmware_c_only_on_the_commands_that_run_it():
    _, commands = _subparsers()
    taking = {n for n, p in commands.items() if "--firmware-c" in p._option_string_actions}
    assert taking == {"run", "bode", "sweep"}
    for n, p in commands.items():
        has = {o for o in ("--cflags", "--isr-timeout") if o in p._option_string_actions}
        assert has == ({"--cflags", "--isr-timeout"} if n in taking else set()), n


def test_shared_options_everywhere_a_scenario_is_read():
    _, commands = _subparsers()
    for n in ("run", "bode", "tune", "vectors", "calibrate", "capture", "datasheet", "sil-header"):
        opts = commands[n]._option_string_actions
        assert {"--set", "--overlay", "--out", "--force"} <= set(opts), n
        assert commands[n].get_default("out").startswith("out"), n


def test_sweep_help_says_out_is_required(capsys):
    with pytest.raises(SystemExit) as e:
        main(["sweep", "--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--out DIR" in text and "required" in text


def test_tune_vectors_paper_refuse_firmware_c_with_exit_2(capsys):
    for argv in (["tune", "--phase-margin", "45"], ["vectors"], ["paper"]):
        with pytest.raises(SystemExit) as e:
            main([*argv, "--firmware-c", "isr.c"])
        assert e.value.code == 2
        assert "unrecognized arguments: --firmware-c" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["run"],
        ["bode", "--response", "velocity-open"],
        ["tune", "--phase-margin", "45"],
        ["vectors"],
        ["calibrate"],
        ["datasheet"],
        ["sil-header"],
    ],
)
def test_every_command_refuses_a_scenario_inside_out(argv, tmp_path, capsys):
    """The one set-up of rdc.cli.options, before any work: the output set would replace
    --out whole and delete its input."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "s.toml").write_text("[run]\nduration_s = 0.01\n")
    assert main([argv[0], str(out / "s.toml"), *argv[1:], "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rdc-emu: error: ") and "does not hold the input" in err
    assert sorted(p.name for p in out.iterdir()) == ["s.toml"]


def test_plot_aggregations_are_the_plotters():
    from rdc.cli import plot
    from rdc.exec import sweep_plot

    assert plot.AGGREGATIONS == sweep_plot.AGGREGATIONS


def test_parser_and_help_load_no_heavy_library():
    """Building the whole parser (``rdc-emu --help``) imports no numba, numpy, matplotlib:
    the commands import their work when they run."""
    code = (
        "import sys; from rdc.cli.parser import build_parser; build_parser(); "
        "print(' '.join(sorted(sys.modules)))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = {m.split(".")[0] for m in r.stdout.split()}
    assert not loaded & {"numba", "numpy", "matplotlib", "scipy", "control", "pyarrow"}


# ---- a run and what it writes -----------------------------------------------------------


def test_run_writes_trace_summary_and_plot(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *SHORT]) == 0
    assert "rdc-emu run ->" in capsys.readouterr().out
    assert sorted(os.listdir(out)) == OUTPUTS
    _no_temp_dirs(tmp_path)

    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    s = _summary(out)
    for key in ("scenario", "gains", "metrics", "isr_count", "wall_s", "realtime_factor"):
        assert key in s, key
    for key in ("kp", "ki", "kii", "kt_over_j", "velocity_kvp", "velocity_kvi"):
        assert isinstance(s["gains"][key], float), key
    assert s["isr_count"] == 800 and s["recorded"] == 800
    assert s["wall_s"] > 0 and s["realtime_factor"] > 0
    assert s["reference"] is None
    assert s["scenario"]["run"]["duration_s"] == 0.05
    assert s["scenario"]["firmware"]["rdc"] == "observer"
    m = s["metrics"]
    for key in (
        "rise_time_s",
        "overshoot_pct",
        "settling_time_s",
        "oscillation_cycles",
        "err_rms",
        "v_ripple_rms",
        "saturation",
        "faults",
    ):
        assert key in m, key
    assert m["faults"] == []

    with np.load(out / "trace.npz") as z:
        names = set(z.files)
        expected = set(timeline.TRACE_COLUMNS) | {"reg_" + n for n in STATE_DTYPE.names}
        assert names == expected
        arrays = {n: z[n] for n in names}
    for n in names:
        assert arrays[n].shape == (800,), n
    for n in STATE_DTYPE.names:
        assert arrays["reg_" + n].dtype == STATE_DTYPE[n], n
    # The CLI's trace is the API's run of the same scenario, bit for bit.
    ref = simulate(build(loads("", ["run.duration_s=0.05"])))
    for n in timeline.TRACE_COLUMNS:
        assert np.array_equal(arrays[n], ref.trace[n]), n
    for n in STATE_DTYPE.names:
        assert np.array_equal(arrays["reg_" + n], ref.regs[n]), n


def test_set_overrides_take_effect_after_the_file(tmp_path):
    """The file says observer / 1e-4 kg m^2; --set (applied after it) wins.  (2e-4 is also the
    default inertia, so the file's 1e-4 is what makes the override visible.)"""
    path = tmp_path / "sc.toml"
    path.write_text('[firmware]\nrdc = "observer"\n[plant]\ninertia_kgm2 = 1e-4\n')
    out = tmp_path / "out"
    args = ["run", str(path), "--out", str(out), "--set", "run.duration_s=0.02"]
    args += ["--set", "firmware.rdc=traditional", "--set", "plant.inertia_kgm2=2e-4"]
    assert main(args) == 0
    s = _summary(out)
    assert s["scenario"]["firmware"]["rdc"] == "traditional"
    assert s["scenario"]["plant"]["inertia_kgm2"] == 2e-4
    # ... and they reached the firmware: the traditional RDC has no K_IIRD, no feed-forward.
    assert s["gains"]["kii"] == 0.0 and s["gains"]["kt_over_j"] == 0.0
    assert sorted(os.listdir(out)) == OUTPUTS


def test_record_false_writes_only_the_summary(tmp_path):
    path = tmp_path / "sc.toml"
    path.write_text("[plant]\ninertia_kgm2 = 1e-4\n")
    out = tmp_path / "out"
    args = ["run", str(path), "--out", str(out), *SHORT, "--set", "run.record=false"]
    assert main(args + ["--set", "plant.inertia_kgm2=2e-4"]) == 0
    assert sorted(os.listdir(out)) == [".rdc-emu", "summary.json"]
    _no_temp_dirs(tmp_path)
    s = _summary(out)
    assert s["scenario"]["run"]["record"] is False
    assert s["isr_count"] == 800
    # (K_T/J)_est follows the overridden inertia: 0.5 / 2e-4 (not 0.5 / 1e-4 from the file).
    assert s["gains"]["kt_over_j"] == pytest.approx(2500.0, rel=1e-6)
    assert s["metrics"]["faults"] == []


def test_reference_float_runs_the_twin(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--reference", "float", *SHORT]) == 0
    assert sorted(os.listdir(out)) == OUTPUTS
    s = _summary(out)
    assert s["reference"] == "float"
    assert s["metrics"]["faults"] == []
    with np.load(out / "trace.npz") as z:
        assert set(timeline.TRACE_COLUMNS) <= set(z.files)


def test_rerun_replaces_the_outputs(tmp_path):
    """A second run into the same directory replaces the whole set: nothing of the first
    run is left (the record=false rerun writes no trace.npz or plot.png)."""
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--set", "run.duration_s=0.02"]) == 0
    assert sorted(os.listdir(out)) == OUTPUTS
    assert main(["run", "--out", str(out), *SHORT, "--set", "run.record=false"]) == 0
    assert sorted(os.listdir(out)) == [".rdc-emu", "summary.json"]
    assert _summary(out)["isr_count"] == 800
    assert (out / ".rdc-emu").read_text() == "run\n"
    _no_temp_dirs(tmp_path)


# ---- bad input: exit 2, the message names key and value, nothing written ------------------

BAD = [
    # (id, arguments after "run", key in the message, value in the message)
    ("unknown_key", ["--set", "run.durations=0.1"], "run.durations", "0.1"),
    ("unknown_section", ["--set", "plants.inertia_kgm2=1e-4"], "plants", "inertia_kgm2"),
    ("wrong_type", ["--set", "run.duration_s=true"], "run.duration_s", "true"),
    ("wrong_type_int", ["--set", "run.seed=1.5"], "run.seed", "1.5"),
    ("out_of_range", ["--set", "run.duration_s=-1"], "run.duration_s", "-1"),
    ("bad_enum", ["--set", "firmware.rdc=observr"], "firmware.rdc", "observr"),
    ("cross_field", ["--set", "firmware.bandwidth_hz=4000"], "firmware.bandwidth_hz", "4000"),
    # the firmware cannot represent the gain (found by the parameter compiler, not the schema)
    ("unrepresentable", ["--set", "firmware.kp=1e12"], "firmware.kp", "1000000000000"),
    # the timeline rejects a command that would act before the ISR has its sample
    ("latency", ["--set", "plant.latency_us=10"], "plant.latency_us", "10"),
    ("malformed_set", ["--set", "runduration"], "override", "runduration"),
    ("empty_value", ["--set", "run.duration_s="], "override", "run.duration_s="),
    ("missing_file", ["@missing"], "file", "@missing"),
    ("bad_toml", ["@bad"], "file", "@bad"),
]


def _bad_args(args, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[run\nduration_s = 0.1\n")
    paths = {"@missing": str(tmp_path / "no_such.toml"), "@bad": str(bad)}
    return [paths.get(a, a) for a in args], paths


@pytest.mark.parametrize("out_exists", [False, True], ids=["no_out_dir", "out_dir_exists"])
@pytest.mark.parametrize("args, key, value", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, args, key, value, out_exists):
    argv, paths = _bad_args(args, tmp_path)
    value = paths.get(value, value)
    out = tmp_path / "out"
    if out_exists:
        out.mkdir()
        (out / "summary.json").write_text("old")
    before = sorted(os.listdir(tmp_path))
    assert main(["run", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rdc-emu: error: "), err
    assert key in err and value in err, err
    assert sorted(os.listdir(tmp_path)) == before  # no out dir, no temporary dir
    if out_exists:
        assert os.listdir(out) == ["summary.json"]
        assert (out / "summary.json").read_text() == "old"


def test_bad_input_subprocess_exit_code(tmp_path):
    out = tmp_path / "out"
    r = _cli("run", "--out", str(out), "--set", "firmware.kp=1e12")
    assert r.returncode == 2
    assert "firmware.kp" in r.stderr and "1000000000000" in r.stderr
    assert not out.exists()
    # argparse's own errors use exit code 2 as well
    r = _cli("run", "--out", str(out), "--reference", "fixed")
    assert r.returncode == 2 and "--reference" in r.stderr and "fixed" in r.stderr
    assert not out.exists()
    assert os.listdir(tmp_path) == []


def test_plot_envelope_keeps_the_peaks():
    """The plot draws at most MAX_PLOT_POINTS points a line, keeping each bin's extremes."""
    from rdc.io.plots import MAX_PLOT_POINTS, envelope

    t = np.arange(480_001) / 16000
    y = np.sin(2 * np.pi * 3 * t)
    y[123_457] = 7.0
    y[400_001] = -5.0
    te, ye = envelope(t, y)
    assert te.size <= MAX_PLOT_POINTS and np.all(np.diff(te) >= 0)
    assert ye.max() == 7.0 and ye.min() == -5.0
    assert set(te) <= set(t)  # real samples, not interpolated ones
    short = np.arange(10.0)
    assert np.array_equal(envelope(short, short)[1], short)
