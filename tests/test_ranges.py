"""Range collection (``run.ranges``), the worst case over a sweep, the proposal, the
comparison with the float twin and the ``rdc-emu ranges`` command."""

import json
import math
import types

import numpy as np
import pytest
import synth
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.registers import STATE_NAMES
from rdc import scenario as scn
from rdc.analysis import ranges as ra
from rdc.cli import main
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_run import sweep_rows
from rdc.sil.loop import simulate as simulate_any
from rdc.sim import ranges as rg
from rdc.sim.driver import build, simulate

SHORT = ["run.duration_s=0.01"]
# Scenarios of every mode (structure, atan2, error detector, demodulator, compensation,
# DC removal, decoupling, velocity divider, prescribed motion, wiring fault, saturation).
MODES = [
    [],
    ["firmware.rdc=traditional"],
    ["firmware.angle=cmsis_q31"],
    ["firmware.angle=cmsis_q15", "firmware.error=cross"],
    ["adc.samples_per_isr=4"],
    ["firmware.comp_gain_cos=1.05", "firmware.dc_offset_removal=true"],
    ["firmware.decoupling=true", "firmware.velocity_divider=4"],
    ["motion.kind=constant", "motion.speed_rpm=30000"],
    ["resolver.fault=sin_open", "resolver.fault_start_s=0.004"],
    ["command.amplitude_rpm=3000", "firmware.current_limit_a=2", "command.start_s=0.001"],
    ["firmware.cordic_iterations=6", "adc.bits=10"],
]


def _run(overrides, **kw):
    sc = scn.load(None, [*SHORT, "run.ranges=true", *overrides])
    return simulate(build(sc), **kw)


def _numpy_ranges(regs):
    """The oracle: every register's ranges from a full-rate recording, in numpy."""
    out = {}
    for name in STATE_NAMES:
        v = regs[name].astype(np.int64)
        bl = np.array([abs(int(x)).bit_length() for x in v], np.int64)
        bins = 1 + rg.container_bits(name)
        prev = np.concatenate(([0], v[:-1]))
        if rg.SPECS[name][0] == rg.WRAP:
            d = v - prev
            wraps = int(np.sum((d > 2**31 - 1) | (d < -(2**31))))
        elif name == "isr_count":
            wraps = int(np.sum(v < prev))
        else:
            wraps = 0
        out[name] = {
            "min": int(v.min()),
            "max": int(v.max()),
            "min_isr": int(np.argmin(v)),
            "max_isr": int(np.argmax(v)),
            "wraps": wraps,
            "hist": np.bincount(bl, minlength=bins).tolist(),
        }
    return out


@pytest.mark.parametrize("k", range(len(MODES)))
def test_collected_equal_a_full_rate_recording(k):
    r = _run(MODES[k])
    got = r.extra["ranges"]
    assert got["isr_count"] == r.model.n_isr == r.regs.shape[0]
    want = _numpy_ranges(r.regs)
    params = r.model.compiled.params
    for name in STATE_NAMES:
        g = got["registers"][name]
        for key, val in want[name].items():
            assert g[key] == val, (MODES[k], name, key)
        assert sum(g["hist"]) == r.model.n_isr
        lim = rg.clamp_limits(name, params)
        v = r.regs[name]
        sat = 0 if lim is None else int(np.sum((v == lim[0]) | (v == lim[1])))
        assert g["saturations"] == sat, (name, g["saturations"], sat)
    # the existing counter where both exist: ISRs with the current command at its limit
    assert got["registers"]["i_cmd"]["saturations"] == int(r.fw_state["sat_cur"])


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mode=st.sampled_from(MODES),
    decimate=st.integers(1, 50),
    record=st.booleans(),
    seed=st.integers(0, 5),
)
def test_identical_for_every_decimate_and_record(mode, decimate, record, seed):
    base = _run([*mode, f"run.seed={seed}"]).extra["ranges"]
    other = _run(
        [
            *mode,
            f"run.seed={seed}",
            f"run.decimate={decimate}",
            f"run.record={str(record).lower()}",
        ],
        record_regs=record,
    ).extra["ranges"]
    assert other == base


def test_saturating_scenario_counts_clamps():
    r = _run(["command.amplitude_rpm=3000", "firmware.current_limit_a=2", "command.start_s=0.001"])
    regs = r.extra["ranges"]["registers"]
    assert regs["i_cmd"]["saturations"] > 0
    assert regs["i_cmd"]["saturations"] == int(r.fw_state["sat_cur"])


def test_off_by_default_and_no_summary_section():
    sc = scn.load(None, SHORT)
    assert sc["run"]["ranges"] is False
    r = simulate(build(sc))
    assert "ranges" not in r.extra


def test_refused_with_c_firmware_and_float_twin():
    m = build(scn.load(None, [*SHORT, "run.ranges=true"]))
    with pytest.raises(scn.ScenarioError, match="--firmware-c"):
        simulate_any(m, firmware=object())
    m = build(scn.load(None, [*SHORT, "run.ranges=true"]), reference=True)
    with pytest.raises(scn.ScenarioError, match="float"):
        simulate(m)


@pytest.mark.parametrize("x", [0, 1, 2, 3, -1, -2, -3, 2**31, -(2**31), 2**62, -(2**63), 2**63 - 1])
def test_abs_bit_length(x):
    assert rg.abs_bit_length(x) == abs(x).bit_length()


SWEEP = """
[sweep]
ranges = true
[set]
"run.duration_s" = 0.01
[axes]
"command.amplitude_rpm" = [100.0, 2500.0]
"firmware.bandwidth_hz" = [300.0, 900.0]
"""


def test_worst_case_over_a_sweep_and_its_scenario_alone():
    sweep = loads_sweep(SWEEP)
    rows = sweep_rows(sweep, range(sweep.count))
    per = [(r["index"], r["ranges"]) for r in rows]
    w = ra.worst_case(per)
    assert w["isr_count"] == sum(p[1]["isr_count"] for p in per)
    for name in STATE_NAMES:
        lo = min(p[1]["registers"][name]["min"] for p in per)
        hi = max(p[1]["registers"][name]["max"] for p in per)
        d = w["registers"][name]
        assert (d["min"], d["max"]) == (lo, hi)
        # the named scenario reproduces the extreme alone
        for key, ext in (("min", lo), ("max", hi)):
            i = d[key + "_scenario"]
            alone = simulate(build(sweep.scenario(i))).extra["ranges"]["registers"][name]
            assert alone[key] == ext
            assert alone[key + "_isr"] == d[key + "_isr"]


def _against(compiled, adc_sin, adc_cos, i_fb, v_cmd):
    from firmware_model.runner import run_firmware

    fx, _ = run_firmware(compiled, adc_sin, adc_cos, i_fb, v_cmd)
    res = types.SimpleNamespace(
        model=types.SimpleNamespace(compiled=compiled),
        regs=fx,
        extra={"inputs": {"adc_sin": adc_sin, "adc_cos": adc_cos, "i_fb": i_fb, "v_cmd": v_cmd}},
    )
    return ra.against_float(res, compiled.scales), fx


def test_against_float_is_zero_where_the_arithmetic_is_exact():
    # A resolver standing at angle 0 (SIN at mid-scale, COS rectified positive), no
    # current, no command, the cross-product detector: S cos P - C sin P = 0 exactly at
    # P = 0, so the loop's arithmetic is exact and the float twin agrees to the last bit
    # in every register but the diagnostic atan2 (pres: the CORDIC's own error).
    sc = scn.load(None, [*SHORT, "firmware.error=cross"])
    c = build(sc).compiled
    n, ns = 200, c.config.samples_per_isr
    mid = 2 ** (c.config.adc_bits - 1)
    sign = np.where(np.arange(n) % 2 == 0, 1, -1)  # the carrier table's sign at M = 2
    cos = (mid + 1000 * sign)[:, None].repeat(ns, 1)
    z = np.zeros(n, np.int64)
    a, _ = _against(c, np.full((n, ns), mid), cos, z, z)
    for name, d in a.items():
        if name not in ("consequences", "pres"):
            assert d["max_lsb"] == 0.0, name
    assert 0 < a["pres"]["max_lsb"] <= synth.cordic_bound_lsb(c.config.cordic_iterations)
    assert all(v == 0.0 for v in a["consequences"].values())


def test_against_float_pres_within_the_cordic_and_demodulator_bound():
    sc = scn.load(None, ["run.ranges=true", "run.duration_s=0.05"])
    r = simulate(build(sc), record_regs=True, record_inputs=True)
    c = r.model.compiled
    a = ra.against_float(r, c.scales)
    # Bound: the CORDIC's documented worst case at the configured iterations
    # (docs/cordic.md) plus the angle one Q31 LSB on each demodulated component can
    # turn a vector of the smallest observed radius (the default rectifying demodulator
    # is exact: the ADC code shifted, its sign flipped, no rounding).
    radius = np.hypot(r.regs["sin_res"].astype(float), r.regs["cos_res"].astype(float)).min()
    demod = math.asin(min(1.0, math.sqrt(2.0) / radius)) * 2.0**31 / math.pi
    bound = synth.cordic_bound_lsb(c.config.cordic_iterations) + demod + 1e-3
    assert 0.0 < a["pres"]["max_lsb"] <= bound
    cons = a["consequences"]
    assert cons["angle_error_arcmin_rms"] <= cons["angle_error_arcmin_max"]


@given(
    lo=st.integers(-(2**62), 2**62),
    span=st.integers(0, 2**62),
    w=st.integers(8, 64),
    b=st.integers(0, 16),
)
def test_proposal_holds_the_observed_range_in_w_minus_b_bits(lo, span, w, b):
    hi = lo + span
    text, d = ra.proposal("v_o", lo, hi, b, w, (1.0, "rpm"))
    if lo == hi == 0:
        return
    s = d["lsb_shift"]
    if w - b >= 1:
        lo_s = lo >> s if s >= 0 else lo << -s
        hi_s = hi >> s if s >= 0 else hi << -s
        assert ra.range_bits(lo_s, hi_s) <= w - b
        # and not one bit coarser than needed
        if s > 0:
            assert ra.range_bits(lo >> (s - 1), hi >> (s - 1)) > w - b
    cont = int(d["container"][3:]) if d["container"] else 128
    assert ra.range_bits(lo, hi) + b <= cont


def test_algorithm_registers_are_not_proposed():
    for name in ("pres", "prd", "isr_count", "faults", "prd_frac"):
        text, d = ra.proposal(name, -5, 5, 1, 32, (1.0, "x"))
        assert "set by the algorithm" in text and d["kind"] != "value"


def test_command_writes_the_files(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["ranges", "--out", str(out), "--set", "run.duration_s=0.01"]) == 0
    assert {p.name for p in out.iterdir()} >= {"ranges.md", "ranges.json", "ranges.csv", "bits.png"}
    d = json.loads((out / "ranges.json").read_text())
    for name in STATE_NAMES:
        for key in ("min", "max", "min_isr", "max_isr", "saturations", "wraps", "bits_used"):
            assert key in d["registers"][name]
        assert "headroom_bits" in d["registers"][name] and "proposal" in d["registers"][name]
    assert "least headroom" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--word-length", "7"], "--word-length"),
        (["--word-length", "65"], "--word-length"),
        (["--margin-bits", "17"], "--margin-bits"),
        (["--margin-bits", "-1"], "--margin-bits"),
    ],
)
def test_bad_input_exits_2(tmp_path, capsys, argv, needle):
    assert main(["ranges", "--out", str(tmp_path / "o"), *argv]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_firmware_c_is_not_an_option_of_ranges(tmp_path, capsys):
    """The C firmware's state is opaque: ranges has no --firmware-c (argparse exits 2)."""
    with pytest.raises(SystemExit) as e:
        main(["ranges", "--out", str(tmp_path / "o"), "--firmware-c", "x.c"])
    assert e.value.code == 2
    assert "unrecognized arguments: --firmware-c" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_directory_that_is_not_a_sweep_exits_2(tmp_path, capsys):
    d = tmp_path / "nosweep"
    d.mkdir()
    assert main(["ranges", str(d), "--out", str(tmp_path / "o")]) == 2
    assert "finished sweep" in capsys.readouterr().err


def test_a_sweep_without_ranges_exits_2(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP.replace("ranges = true", "").replace("[2500.0, 100.0]", "[100.0]"))
    d = tmp_path / "sw"
    assert main(["sweep", str(f), "--out", str(d)]) == 0
    capsys.readouterr()
    assert main(["ranges", str(d), "--out", str(tmp_path / "o")]) == 2
    assert "without ranges" in capsys.readouterr().err


def test_budget_writes_its_table_and_figure(tmp_path):
    out = tmp_path / "b"
    assert main(["ranges", "--out", str(out), "--budget", "--set", "run.duration_s=0.02"]) == 0
    d = json.loads((out / "ranges.json").read_text())
    rows = {r["source"]: r for r in d["budget"]}
    assert set(rows) == {
        "as configured",
        "ADC resolution",
        "CORDIC",
        "whole arithmetic",
        "gain quantisation",
    }
    base = rows["as configured"]["angle_error_arcmin_rms"]
    for r in d["budget"][1:]:
        if r["source"] == "gain quantisation":  # quantised - ideal gains, both float twins
            twin = rows["whole arithmetic"]["angle_error_arcmin_rms"]
            want = (r["angle_error_arcmin_rms"] - twin) / base
            assert r["angle_share"] == pytest.approx(want, rel=1e-12)
            continue
        # the share is what the ideal setting removes of the as-configured figure
        want = (base - r["angle_error_arcmin_rms"]) / base
        assert r["angle_share"] == pytest.approx(want, rel=1e-12)
    assert (out / "budget.png").exists() and "Error budget" in (out / "ranges.md").read_text()


def test_run_summary_has_a_ranges_section_only_when_on(tmp_path):
    on, off = tmp_path / "on", tmp_path / "off"
    assert (
        main(["run", "--out", str(on), "--set", "run.duration_s=0.01", "--set", "run.ranges=true"])
        == 0
    )
    assert main(["run", "--out", str(off), "--set", "run.duration_s=0.01"]) == 0
    s_on = json.loads((on / "summary.json").read_text())
    s_off = json.loads((off / "summary.json").read_text())
    assert "ranges" not in s_off
    assert set(s_on["ranges"]["registers"]) == set(STATE_NAMES)
    assert s_on["ranges"]["isr_count"] == s_on["isr_count"]


def test_ranges_of_a_finished_sweep_through_the_cli(tmp_path, capsys):
    """``rdc-emu sweep`` with ``[sweep] ranges = true`` then ``rdc-emu ranges DIR``: the
    worst case written (json, md, csv, png) with the scenario of each extreme."""
    spec = tmp_path / "sw.toml"
    spec.write_text(SWEEP)
    sw = tmp_path / "sw"
    assert main(["sweep", str(spec), "--out", str(sw)]) == 0
    out = tmp_path / "r"
    assert main(["ranges", str(sw), "--word-length", "32", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "bits.png",
        "ranges.csv",
        "ranges.json",
        "ranges.md",
    ]
    data = json.loads((out / "ranges.json").read_text())
    assert {"min_scenario", "max_scenario"} <= set(data["registers"]["v_o"])
