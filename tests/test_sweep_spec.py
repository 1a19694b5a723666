"""Sweep files (rdc.exec.sweep_parse, rdc.exec.sweep_spec): axes, numbering, draws, and one
test per kind of bad file."""

import math

import numpy as np
import pytest

from rdc.cli import main
from rdc.exec.sweep_parse import load_sweep, loads_sweep
from rdc.exec.sweep_spec import MAX_SCENARIOS, SweepError

GOOD = """
[sweep]
samples = 3
seed = 7

[set]
"run.duration_s" = 0.02

[axes]
"firmware.rdc" = ["traditional", "observer"]
"firmware.bandwidth_hz" = { linear = [300.0, 900.0], n = 4 }
"plant.inertia_kgm2" = { log = [1e-4, 1e-3], n = 3 }
"firmware.kt_over_j_est" = { uniform = [750.0, 7500.0] }
"resolver.noise_v_rms" = { normal = [0.01, 0.002] }
"resolver.amplitude_imbalance" = { loguniform = [1e-4, 0.05] }
"""


def test_count_and_grid_order():
    sw = loads_sweep(GOOD)
    assert sw.grid_size == 2 * 4 * 3 and sw.samples == 3 and sw.count == 72
    # last grid axis fastest, samples innermost
    v0, v3, v9 = (sw.axis_values(i) for i in (0, 3, 9))
    assert (v0["firmware.rdc"], v0["firmware.bandwidth_hz"], v0["plant.inertia_kgm2"]) == (
        "traditional",
        300.0,
        1e-4,
    )
    assert (
        v3["plant.inertia_kgm2"] == pytest.approx(10**-3.5) and v3["firmware.bandwidth_hz"] == 300
    )
    assert v9["firmware.bandwidth_hz"] == 500.0
    last = sw.axis_values(71)
    assert last["firmware.rdc"] == "observer" and last["plant.inertia_kgm2"] == pytest.approx(1e-3)


def test_draws_depend_on_seed_and_index_only():
    sw = loads_sweep(GOOD)
    a = [sw.axis_values(i) for i in range(sw.count)]
    b = [sw.axis_values(i) for i in reversed(range(sw.count))][::-1]
    assert a == b
    k = np.array([v["firmware.kt_over_j_est"] for v in a])
    assert k.min() >= 750 and k.max() <= 7500 and len(set(k)) == k.size
    im = np.array([v["resolver.amplitude_imbalance"] for v in a])
    assert im.min() >= 1e-4 and im.max() <= 0.05
    other = loads_sweep(GOOD.replace("seed = 7", "seed = 8"))
    assert other.axis_values(5) != sw.axis_values(5)
    # every scenario has its own run.seed, and run.seed appears in the overrides
    seeds = {sw.run_seed(i) for i in range(sw.count)}
    assert len(seeds) == sw.count
    assert ("run", "seed", sw.run_seed(4)) in sw.overrides(4)


def test_scenarios_resolve_with_the_values():
    sw = loads_sweep(GOOD)
    sc = sw.scenario(10)
    v = sw.axis_values(10)
    assert sc["run"]["duration_s"] == 0.02
    assert sc["firmware"]["kt_over_j_est"] == v["firmware.kt_over_j_est"]
    assert sc["resolver"]["noise_v_rms"] == v["resolver.noise_v_rms"]


def test_integer_axis_and_subtable_form():
    sw = loads_sweep('[axes]\n"adc.bits" = { linear = [10, 16], n = 4 }\n')
    assert [sw.axis_values(i)["adc.bits"] for i in range(4)] == [10, 12, 14, 16]
    sw = loads_sweep("[axes.firmware]\nrdc = ['traditional', 'observer']\n")
    assert sw.count == 2 and sw.axis_values(1) == {"firmware.rdc": "observer"}


def test_base_relative_to_sweep_file(tmp_path):
    (tmp_path / "base.toml").write_text("[firmware]\nrdc = 'traditional'\n")
    (tmp_path / "s.toml").write_text('[sweep]\nbase = "base.toml"\n[axes]\n"adc.bits" = [12, 14]\n')
    sw = load_sweep(tmp_path / "s.toml")
    assert sw.scenario(1)["firmware"]["rdc"] == "traditional"
    assert sw.scenario(1)["adc"]["bits"] == 14


def test_fingerprint_changes_with_the_sweep():
    a = loads_sweep(GOOD).fingerprint()
    assert a == loads_sweep(GOOD).fingerprint()
    assert a != loads_sweep(GOOD.replace("n = 4", "n = 5")).fingerprint()


BAD = [
    # (text, key in the error, words in the message)
    ('[axes]\n"firmware.bandwith_hz" = [300.0]\n', "axes.firmware.bandwith_hz", "did you mean"),
    ('[axes]\n"nosuch" = [1]\n', "axes.nosuch", "scenario key"),
    ('[axes]\n"firmware.rdc" = [1, 2]\n', "axes.firmware.rdc", "string"),
    ('[axes]\n"firmware.bandwidth_hz" = ["fast"]\n', "axes.firmware.bandwidth_hz", "number"),
    ('[axes]\n"firmware.bandwidth_hz" = []\n', "axes.firmware.bandwidth_hz", "non-empty"),
    ('[axes]\n"firmware.bandwidth_hz" = { linear = [300.0, 900.0], n = 1 }\n', None, "2.."),
    ('[axes]\n"firmware.bandwidth_hz" = { linear = [300.0, 900.0] }\n', None, "2.."),
    ('[axes]\n"plant.inertia_kgm2" = { log = [0.0, 1e-3], n = 3 }\n', None, "> 0"),
    ('[axes]\n"plant.inertia_kgm2" = { log = [-1e-4, 1e-3], n = 3 }\n', None, "> 0"),
    ('[sweep]\nsamples=2\n[axes]\n"firmware.kii" = { uniform = [5.0, 1.0] }\n', None, "lo < hi"),
    ('[sweep]\nsamples=2\n[axes]\n"firmware.kii" = { normal = [5.0, -1.0] }\n', None, "sd"),
    ('[sweep]\nsamples=2\n[axes]\n"firmware.kii" = { uniform = [1.0] }\n', None, "two numbers"),
    ('[sweep]\nsamples=2\n[axes]\n"firmware.kii" = { gauss = [1.0, 2.0] }\n', None, "linear"),
    ('[sweep]\nsamples=2\n[axes]\n"firmware.rdc" = { uniform = [1.0, 2.0] }\n', None, "list"),
    ('[sweep]\nsamples=2\n[axes]\n"firmware.kii" = { loguniform = [0.0, 2.0] }\n', None, "> 0"),
    ('[axes]\n"firmware.kii" = { uniform = [1.0, 2.0] }\n', "sweep.samples", "required"),
    ("[sweep]\nsamples = 0\n", "sweep.samples", "1.."),
    ("[sweep]\nseed = -1\n", "sweep.seed", "0.."),
    ('[sweep]\nmetrics = ["overshot_pct"]\n', "sweep.metrics", "did you mean"),
    ("[sweep]\nmetrics = []\n", "sweep.metrics", "non-empty"),
    ("[sweep]\nsample = 2\n", "sweep.sample", "unknown key"),
    ("[sweeps]\n", "sweeps", "did you mean"),
    ('[set]\n"run.duration_s" = -1.0\n', "set.run.duration_s", "must be"),
    ('[set]\n"run.nope" = 1\n', "set.run.nope", "scenario key"),
    (
        '[set]\n"adc.bits" = 12\n[axes]\n"adc.bits" = [12, 14]\n',
        "axes.adc.bits",
        "both an axis and in [set]",
    ),
    ("[axes\n", "file", "valid TOML"),
    ('[axes]\n"adc.bits" = { linear = [12, 13], n = 4 }\n', "axes.adc.bits", "repeats"),
]


@pytest.mark.parametrize(("text", "key", "words"), BAD)
def test_bad_sweep_files(text, key, words):
    with pytest.raises(SweepError) as e:
        loads_sweep(text)
    if key is not None:
        assert e.value.key == key, str(e.value)
    assert words in str(e.value)


def test_draw_outside_the_range_names_axis_and_index():
    # a normal distribution straddling 0 draws negative imbalance below -0.5 sometimes
    sw = loads_sweep(
        '[sweep]\nsamples = 200\n[axes]\n"resolver.amplitude_imbalance" = { normal = [0.0, 0.5] }\n'
    )
    bad = [
        i for i in range(sw.count) if abs(sw.axis_values(i)["resolver.amplitude_imbalance"]) > 0.5
    ]
    assert bad
    with pytest.raises(SweepError) as e:
        sw.scenario(bad[0])
    msg = str(e.value)
    assert e.value.key == "axes.resolver.amplitude_imbalance"
    assert f"scenario {bad[0]} " in msg and "-0.5..0.5" in msg


def test_bad_base_file(tmp_path):
    (tmp_path / "s.toml").write_text('[sweep]\nbase = "missing.toml"\n')
    with pytest.raises(SweepError) as e:
        load_sweep(tmp_path / "s.toml")
    assert e.value.key == "sweep.base"
    (tmp_path / "b.toml").write_text("[firmware]\nrdc = 'fast'\n")
    (tmp_path / "s.toml").write_text('[sweep]\nbase = "b.toml"\n')
    with pytest.raises(SweepError) as e:
        load_sweep(tmp_path / "s.toml")
    assert e.value.key == "firmware.rdc" and "sweep.base" in str(e.value)


def test_too_many_scenarios_need_yes(tmp_path, capsys):
    n = int(math.isqrt(MAX_SCENARIOS)) + 1
    p = tmp_path / "big.toml"
    p.write_text(
        f'[axes]\n"firmware.bandwidth_hz" = {{ linear = [300.0, 900.0], n = {n} }}\n'
        f'"plant.inertia_kgm2" = {{ log = [1e-4, 1e-3], n = {n} }}\n'
    )
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{n * n} scenarios" in err and "--yes" in err
    assert not (tmp_path / "o").exists()


def test_bad_sweep_exits_2_and_writes_nothing(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text('[axes]\n"firmware.bandwidth_hz" = []\n')
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "axes.firmware.bandwidth_hz" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_review_bad_sweeps():
    with pytest.raises(SweepError) as e:
        loads_sweep(
            '[axes]\n"firmware.bandwidth_hz" = { linear = [300.0, 900.0], n = 1000000000 }\n'
        )
    assert "2..1000000" in str(e.value)
    with pytest.raises(SweepError) as e:
        loads_sweep('[set]\n"firmware.rdc" = "traditional"\n[set.firmware]\nrdc = "observer"\n')
    assert e.value.key == "set.firmware.rdc" and "twice" in str(e.value)


def test_unbounded_files_are_refused_at_once(tmp_path):
    """A sweep file or base of unbounded size (/dev/zero) is read only up to the scenario
    size cap (it was read whole: the process ran out of memory)."""
    with pytest.raises(SweepError) as e:
        load_sweep("/dev/zero")
    assert e.value.key == "file" and "1 MiB" in str(e.value)
    (tmp_path / "s.toml").write_text('[sweep]\nbase = "/dev/zero"\n')
    with pytest.raises(SweepError) as e:
        load_sweep(tmp_path / "s.toml")
    assert e.value.key == "sweep.base" and "1 MiB" in str(e.value)


def test_the_parser_imports_no_runner():
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys, rdc.exec.sweep_parse; "
        "print(sorted(m for m in sys.modules if m.startswith(('rdc.sim', 'rdc.exec.sweep_run'))))"
    )
    root = str(Path(__file__).resolve().parents[1])
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
        env={"PYTHONPATH": root, "PATH": ""},
    ).stdout
    assert out.strip() == "[]"
