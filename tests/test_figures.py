"""Every figure the product writes passes the legibility checks of ``figcheck``: no legend
over data, no text cut by the edge, units on axes, one colour per series.

Each command runs as a user would run it (short runs), every PNG it saves is checked."""

import os

import numpy as np
import pytest
from figcheck import capture_figures, problems

from rdc.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIL_C = os.path.join(ROOT, "examples", "sil", "atan2f_isr.c")
SHORT = ["--set", "run.duration_s=0.06"]

COMMANDS = {
    "run": ["run", *SHORT],
    "run_fault": [
        "run",
        "--set",
        "resolver.fault=cos_open",
        "--set",
        "resolver.fault_start_s=0.05",
    ],
    "run_sil": ["run", *SHORT, "--firmware-c", SIL_C],
    "bode_position": ["bode", "--response", "sensor-position", "--points", "8"],
    "bode_open": [
        "bode",
        "--response",
        "velocity-open",
        "--points",
        "8",
        "--from",
        "20",
        "--to",
        "1000",
    ],
    "tune": ["tune", "--phase-margin", "45", "--set", "firmware.rdc=traditional"],
    "calibrate": [
        "calibrate",
        "--apply",
        "--set",
        "resolver.quadrature_deg=5",
        "--set",
        "resolver.amplitude_imbalance=0.03",
    ],
    "datasheet": ["datasheet"],
    "datasheet_match": ["datasheet", "--compare", "ad2s1210", "--match", "ad2s1210"],
    "paper": ["paper"],
    "ranges": ["ranges", *SHORT, "--budget"],
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_figure_is_legible(name, tmp_path):
    with capture_figures() as found:
        rc = main([*COMMANDS[name], "--out", str(tmp_path / "out")])
    assert rc in (0, 1)
    assert found, "the command saved no figure"
    bad = [f"{os.path.basename(path)}: {p}" for path, probs in found for p in probs]
    assert bad == []


@pytest.mark.parametrize("angle", [True, False])
def test_capture_figure_is_legible(angle, tmp_path):
    """A capture has no plant: its plot shows the estimates, the angle error against the
    reference (when the capture has one) and the envelopes, not a command or a current."""
    from rdc.analysis.capture_io import example_capture, write_capture

    cap = example_capture()
    if not angle:
        del cap["angle"]
    path = tmp_path / "cap.npz"
    write_capture(path, cap)
    with capture_figures() as found:
        assert main(["capture", str(path), "--out", str(tmp_path / "out")]) == 0
    assert [os.path.basename(p) for p, _ in found] == ["plot.png"]
    assert found[0][1] == []
    labels = " ".join(found.labels[0])
    assert "command" not in labels and "i_q" not in labels  # no plant in a capture
    assert "envelope" in labels
    assert ("angle error" in labels) == angle


def test_sweep_and_plot_figures_are_legible(tmp_path):
    spec = tmp_path / "sw.toml"
    spec.write_text(
        '[sweep]\nsamples = 6\nseed = 1\nmetrics = ["overshoot_pct"]\n'
        '[set]\n"run.duration_s" = 0.05\n"run.record" = false\n'
        '[axes]\n"firmware.rdc" = ["traditional", "observer"]\n'
        '"resolver.amplitude_imbalance" = { uniform = [0.0, 0.05] }\n'
    )
    out = tmp_path / "sw"
    with capture_figures() as found:
        assert main(["sweep", str(spec), "--out", str(out)]) == 0
        png = tmp_path / "heat.png"
        argv = [
            "plot",
            str(out),
            "--metric",
            "overshoot_pct",
            "--x",
            "resolver.amplitude_imbalance",
        ]
        assert main([*argv, "--png", str(png)]) == 0
    bad = [f"{os.path.basename(path)}: {p}" for path, probs in found for p in probs]
    assert bad == []
    sweep_labels = found.labels[0]  # sweep.png: a cloud and a line per converter
    for rdc in ("traditional", "observer"):
        assert f"firmware.rdc = {rdc}" in sweep_labels
        assert f"mean per bin ({rdc})" in sweep_labels


def test_open_loop_bode_marks_its_margins(tmp_path, capsys):
    """velocity-open: crossover and phase margin marked; a gain margin that the measured
    range does not reach is said so, on the figure and on stdout."""
    with capture_figures() as found:
        assert main([*COMMANDS["bode_open"], "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    labels = found.labels[0]
    assert any(lab.startswith("crossover ") for lab in labels)
    assert any(lab.startswith("phase margin ") for lab in labels)
    gm = next(line for line in out.splitlines() if "gain_margin_db" in line)
    if gm.split()[1] == "-":
        assert "no phase crossover" in gm
        assert any(lab.startswith("gain margin not measured") for lab in labels)
    else:
        assert any(lab.startswith("gain margin ") for lab in labels)


def _open_loop(f, fc, tau):
    """A synthetic velocity open loop: an integrator crossing 0 dB at ``fc``, a delay."""
    s = 2j * np.pi * f
    return (2 * np.pi * fc / s) * (1 + 2 * np.pi * fc / 4 / s) * np.exp(-s * tau)


def test_paper_c3_open_loops_mark_each_loops_margins(tmp_path, monkeypatch):
    """c3_open_loops.png marks each loop's crossover, phase and gain margins (as bode
    velocity-open does), in its curve's colour; the figure stays legible.  The tuning is
    replaced by synthetic loops (the real one takes a minute): this is the figure's test."""
    from rdc.analysis import margins as mg
    from rdc.analysis import paper_claims

    f = np.geomspace(20.0, 2500.0, 48)

    def tune(sc, phase_margin, freqs=None):
        fc, tau = (190.0, 3e-4) if sc["firmware"]["rdc"] == "traditional" else (430.0, 2e-4)
        h = _open_loop(f, fc, tau)
        m = mg.margin_marks(f, h)
        return {
            "kvp": 1.0,
            "measured": {k: m[k] for k in ("crossover_hz", "phase_margin_deg", "gain_margin_db")},
            "analytic": {"gain_margin_db": m["gain_margin_db"]},
            "f": f,
            "L": h,
            "reliable": np.ones(f.size, bool),
        }

    monkeypatch.setattr(paper_claims.tuning, "tune_velocity_gain", tune)
    with capture_figures() as found:
        paper_claims.claim_c3(tmp_path)
    assert [os.path.basename(p) for p, _ in found] == ["c3_open_loops.png"]
    assert found[0][1] == []
    labels = found.labels[0]
    for loop in ("traditional RDC", "observer"):
        for what in ("crossover ", "phase margin ", "gain margin "):
            assert any(lab.startswith(f"{loop}: {what}") for lab in labels), (loop, what)


def test_checker_finds_a_legend_over_data():
    """The checks can fail: a legend placed over the only line is found."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    ax = fig.subplots()
    ax.plot([0, 1], [0.5, 0.5], label="flat")
    ax.set_xlabel("time")
    ax.legend(loc="center")
    found = problems(fig)
    assert any("legend" in p for p in found)
    assert any("no unit" in p for p in found)


def test_checker_finds_a_figure_legend_over_data_and_accepts_categories():
    """A figure legend over the data counts as an axes legend does; an axis of words
    (a converter's name) needs no unit, an axis of numbers does."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    ax = fig.subplots()
    ax.bar(["traditional", "observer"], [0.2, 0.8])
    for y in np.linspace(0.0, 0.8, 17):  # lines everywhere: any legend inside covers one
        ax.plot([-0.4, 1.4], [y, y], color="C1", label="flat" if y == 0 else "_flat")
    ax.set_xlabel("firmware.rdc")
    ax.set_ylabel("overshoot")
    fig.legend(loc="center")
    found = problems(fig)
    assert any(p.startswith("figure legend covers") for p in found)
    assert not any("'firmware.rdc' has no unit" in p for p in found)
    assert any("'overshoot' has no unit" in p for p in found)
