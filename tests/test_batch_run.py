"""The batch kernel (rdc.sim.batch) == each model run alone (rdc.sim.driver.simulate), bit
for bit, over scenarios of every mode; and sweep rows through it == ``run_scenario``."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rdc import scenario
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_run import metric_columns, run_scenario, sweep_rows
from rdc.sim import batch, driver
from rdc.sim.driver import build, simulate
from rdc.sim.metrics import finish
from rdc.sim.timeline import PLANT_COLUMNS

# Every mode of the loop, short runs: each a list of overrides on the default scenario.
MODES = {
    "default": [],
    "traditional": ["firmware.rdc=traditional"],
    "cmsis_q31": ["firmware.angle=cmsis_q31"],
    "cmsis_q15": ["firmware.angle=cmsis_q15"],
    "four_samples": ["adc.samples_per_isr=4", "resolver.noise_v_rms=0.002"],
    "dc_removal": ["firmware.dc_offset_removal=true", "resolver.offset_sin_v=0.05"],
    "decoupling": [
        "firmware.decoupling=true",
        "disturbance.kind=step",
        "disturbance.amplitude_nm=0.2",
        "disturbance.start_s=0.02",
    ],
    "coulomb": ["plant.coulomb_nm=0.01", "resolver.noise_v_rms=0.003"],
    "two_mass": [
        "plant.load_inertia_kgm2=0.0002",
        "plant.shaft_stiffness_nm_per_rad=200",
        "plant.shaft_damping_nms_per_rad=0.01",
    ],
    "sine_command": ["command.kind=velocity_sine", "command.frequency_hz=50"],
    "chirp_dist": [
        "disturbance.kind=chirp",
        "disturbance.amplitude_nm=0.1",
        "disturbance.frequency_hz=300",
    ],
    "ramp": ["command.kind=velocity_ramp", "command.ramp_rpm_per_s=50000"],
    "fault": ["resolver.fault=sin_open", "resolver.fault_start_s=0.02"],
    "motion": ["motion.kind=sine", "motion.amplitude_deg=30", "motion.frequency_hz=20"],
    "latency": ["plant.latency_us=40"],
    "decimate": ["run.decimate=7", "resolver.noise_v_rms=0.002"],
    "velocity_divider": ["firmware.velocity_divider=4", "resolver.harmonic=0.01"],
}
BASE = ["run.duration_s=0.03", "run.record=false"]


def _model(over):
    return build(scenario.loads("", overrides=BASE + over))


def _same(res, alone):
    """A BatchResult equals the Result of the same model run alone, bit for bit."""
    assert finish(res.metrics) == alone.metrics
    for f in res.fw_state.dtype.names:
        assert res.fw_state[f] == alone.fw_state[f], f
    ok = all(np.all(np.isfinite(alone.trace[c])) for c in PLANT_COLUMNS)
    assert res.finite == ok


def test_every_mode_in_one_batch_is_each_alone():
    """One call of run_batch over every mode (several kernel groups of different shapes)
    and two seeds of each: each result is the model's single run."""
    models = [_model(over + [f"run.seed={s}"]) for over in MODES.values() for s in (1, 2)]
    results = batch.run_batch(models)
    assert len({batch.group_key(m) for m in models}) >= 3  # the batch was split by shape
    for m, r in zip(models, results, strict=True):
        _same(r, simulate(m, record_regs=False))


def test_chunks_and_batch_splits_are_the_same_bits(monkeypatch):
    """A run longer than a chunk, in batch calls of fewer scenarios than the batch."""
    models = [_model(["run.duration_s=0.1", f"run.seed={s}", "resolver.noise_v_rms=0.003"])
              for s in range(5)]  # fmt: skip
    monkeypatch.setattr(batch, "CHUNK", 500)  # 1,600 ISRs: chunks of 500, 500, 500, 100
    monkeypatch.setattr(batch, "BATCH_NOISE_BYTES", 2 * 500 * 16)  # two scenarios a call
    results = batch.run_batch(models)
    monkeypatch.setattr(driver, "CHUNK", 500)
    for m, r in zip(models, results, strict=True):
        _same(r, simulate(m, record_regs=False))


def test_non_finite_run_is_flagged():
    """A plant driven to overflow: the batch flags the row as the single run does."""
    m = _model(["plant.inertia_kgm2=1e-12", "plant.viscous_nms=0", "firmware.kt_over_j_est=2500"])
    alone = simulate(m, record_regs=False)
    (r,) = batch.run_batch([m])
    _same(r, alone)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mode=st.sampled_from(sorted(MODES)),
    inertia=st.floats(1e-4, 4e-4),
    bandwidth=st.floats(300.0, 1200.0),
    noise=st.sampled_from([0.0, 0.002]),
    seed=st.integers(0, 2**32 - 1),
)
def test_batch_is_each_alone_hypothesis(mode, inertia, bandwidth, noise, seed):
    over = MODES[mode] + [
        f"plant.inertia_kgm2={inertia!r}",
        f"firmware.bandwidth_hz={bandwidth!r}",
        f"run.seed={seed}",
    ]
    if noise and not any(o.startswith("resolver.noise_v_rms") for o in over):
        over.append(f"resolver.noise_v_rms={noise}")
    try:
        m = _model(over)
    except scenario.ScenarioError:
        return  # a combination the scenario refuses (e.g. an inert key in this mode)
    # batch it with a neighbour of the same shape so that the outer loop runs twice
    m2 = build(m.scenario)
    r1, r2 = batch.run_batch([m, m2])
    alone = simulate(m, record_regs=False)
    _same(r1, alone)
    _same(r2, alone)


def test_float_twin_and_ranges_are_refused():
    with pytest.raises(ValueError, match="cannot run in a batch"):
        batch.run_batch([build(scenario.loads("", overrides=BASE), reference=True)])
    assert not batch.batchable(_model(["run.ranges=true"]))


SWEEP = """
[sweep]
samples = 3
seed = 11
[set]
"run.duration_s" = 0.03
"run.record" = false
"resolver.noise_v_rms" = 0.002
[axes]
"firmware.rdc" = ["observer", "traditional"]
"adc.samples_per_isr" = [1, 2]
"plant.inertia_kgm2" = { loguniform = [1e-4, 4e-4] }
"""


def test_sweep_rows_through_the_batch_are_run_scenario():
    """Rows of a sweep over modes (several kernel groups in one call of sweep_rows) are
    each scenario's ``run_scenario``, every metric column (wall_s aside)."""
    sw = loads_sweep(SWEEP)
    rows = sweep_rows(sw, range(sw.count))
    assert [r["index"] for r in rows] == list(range(sw.count))
    for r in rows:
        s = run_scenario(sw.scenario(r["index"]))
        alone = metric_columns(s["metrics"])
        for k, v in alone.items():
            if k in r:
                assert r[k] == v or (isinstance(v, float) and math.isnan(v) and math.isnan(r[k]))
