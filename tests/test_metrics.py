"""The summary's metrics: accumulated in the loop at full ISR rate (rdc.sim.metrics.accumulate)
equal to the offline definition (step_metrics, rms) on the full-rate trace, and the same
for every run.decimate and run.record."""

import math

import numpy as np
import pytest

from rdc import scenario
from rdc.analysis.signals import rms
from rdc.io.summary import summarize
from rdc.sim import driver as S
from rdc.sim.metrics import step_metrics

STEP_KEYS = ("rise_time_s", "overshoot_pct", "settling_time_s", "oscillation_cycles")

SCENARIOS = {
    "default": [],
    "negative_fast": [
        "command.amplitude_rpm=-500",
        "firmware.velocity_kvp=1.5",
        "firmware.velocity_kvi=600",
    ],
    "load_step_cuts_the_step": [
        "disturbance.kind=step",
        "disturbance.amplitude_nm=0.3",
        "disturbance.start_s=0.03",
    ],
    "not_settled": ["run.duration_s=0.02"],
    "zero_step": ["command.amplitude_rpm=0"],
    "traditional_noisy": ["firmware.rdc=traditional", "resolver.noise_v_rms=0.05"],
}


def _run(sets, **kw):
    return S.simulate(S.build(scenario.load(None, ["run.duration_s=0.1", *sets])), **kw)


def _oracle(res):
    """The metrics by their offline definition from the full-rate trace."""
    sc = res.model.scenario
    tr = res.trace
    cm, di = sc["command"], sc["disturbance"]
    target = cm["amplitude_rpm"] * math.pi / 30.0
    later = di["kind"] != "none" and di["start_s"] > cm["start_s"]
    upto = tr["t"] < di["start_s"] if later else slice(None)
    out = step_metrics(tr["t"][upto], tr["omega"][upto], target, cm["start_s"])
    half = tr["t"] >= tr["t"][-1] / 2
    out["err_rms"] = rms(tr["err"][half])
    out["v_ripple_rms"] = rms((tr["v_est"] - tr["omega"])[half])
    return out


@pytest.mark.parametrize("name", SCENARIOS)
def test_accumulator_equals_the_offline_definition(name):
    """Step metrics exactly (the same comparisons on the same floats); the rms to 1e-12
    relative: the loop sums the squares in order, np.mean pairwise, so the two sums
    differ by float rounding only (n eps ~ 1e-13 for 1600 terms)."""
    res = _run(SCENARIOS[name])
    got, want = res.metrics, _oracle(res)
    for k in STEP_KEYS:
        assert got[k] == want[k], k
    for k in ("err_rms", "v_ripple_rms"):
        assert got[k] == pytest.approx(want[k], rel=1e-12, abs=0), k
    assert list(got) == list(want)


def test_the_default_step_metrics_are_the_full_rate_ones():
    m = _run([]).metrics
    assert m["rise_time_s"] > 1e-3 and m["settling_time_s"] > 1e-2 and m["overshoot_pct"] > 5


def test_prescribed_motion_has_no_step_metrics():
    res = _run(["motion.kind=constant", "motion.speed_rpm=100"])
    assert set(res.metrics) == {"err_rms", "v_ripple_rms"}
    assert res.metrics["v_ripple_rms"] == pytest.approx(_oracle(res)["v_ripple_rms"], rel=1e-12)


@pytest.mark.parametrize("name", ["default", "load_step_cuts_the_step"])
def test_metrics_identical_for_every_decimate_and_record(name):
    ref = summarize(_run(SCENARIOS[name]))["metrics"]
    for dec in (1, 7, 1000):
        for record in ("true", "false"):
            sets = [*SCENARIOS[name], f"run.decimate={dec}", f"run.record={record}"]
            res = _run(sets, record_regs=record == "true")
            assert summarize(res)["metrics"] == ref, (dec, record)


def test_record_false_keeps_few_rows_and_the_same_metrics(monkeypatch):
    """A run.record = false run keeps at most SUMMARY_ROWS trace rows; with that bound
    forced far below the run's length (as for any run of hours) the metrics are still
    those of the full recording."""
    sets = ["run.duration_s=1"]
    full = _run(sets).metrics
    monkeypatch.setattr(S, "SUMMARY_ROWS", 300)
    res = _run([*sets, "run.record=false"], record_regs=False)
    assert res.trace["t"].size <= 300
    assert res.metrics == full


def test_long_record_false_run_has_the_short_runs_step_metrics():
    """20 s without recording: the step's metrics are those of a 0.1 s run (the loop is
    causal), which the old decimated summary drifted from."""
    short = _run([]).metrics
    long = _run(["run.duration_s=20", "run.record=false"], record_regs=False)
    for k in STEP_KEYS:
        assert long.metrics[k] == short[k], k
    assert np.isfinite(long.metrics["err_rms"])
