"""The batch build: the vectorised bandwidth placement is bit for bit the one-loop
bisection, and a sweep's batch build leaves every scenario as ``rdc-emu run`` resolves it."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model import loop_model as lm

TARGET = 1.0 / math.sqrt(2.0)


def _reference_omega_n(bw, isr, rdc, kii, kii_fraction):
    """The placement as it was first written: one loop, ``tracking_response`` per step."""

    def third(wn, ki):
        if rdc != "observer":
            return 0.0
        if kii is not None:
            return kii
        return kii_fraction * wn * ki

    lo = 0.2 * lm.TWO_PI * bw / lm.BW_PER_OMEGA_N
    hi = 3.0 * lm.TWO_PI * bw / lm.BW_PER_OMEGA_N
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        kp, ki = 2.0 * mid, mid * mid
        h = abs(lm.tracking_response([bw], kp, ki, third(mid, ki), isr)[0])
        if h < TARGET:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _keys(n, seed):
    rng = np.random.default_rng(seed)
    keys = []
    for _ in range(n):
        bw = float(np.exp(rng.uniform(math.log(1.0), math.log(5000.0))))
        isr = float(rng.choice([8000.0, 10000.0, 16000.0, 20000.0, 40000.0]))
        pick = rng.integers(4)
        if pick == 0:
            keys.append((bw, isr, "traditional", None, 0.0))
        elif pick == 1:
            keys.append((bw, isr, "observer", None, float(rng.uniform(0.0, 1.5))))
        elif pick == 2:
            keys.append((bw, isr, "observer", float(rng.uniform(0.0, 1e9)), 0.1))
        else:
            keys.append((bw, isr, "observer", 0.0, 0.1))
    return keys


def test_vectorised_placement_is_the_one_loop_bisection_bit_for_bit():
    keys = _keys(3000, 7)
    lm._PLACED.clear()
    lm.place_many(keys)
    for k in keys:
        assert lm._PLACED[k] == _reference_omega_n(*k), k
    lm._PLACED.clear()
    for k in keys[:300]:  # the one-loop path (no batch placed first)
        assert lm._placed_omega_n(*k) == _reference_omega_n(*k), k


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(10.0, 4000.0),
            st.floats(1000.0, 100000.0),
            st.sampled_from(["traditional", "observer"]),
            st.one_of(st.none(), st.floats(0.0, 8e15)),
            st.floats(0.0, 1.0),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_place_many_any_settings_bit_for_bit(keys):
    lm._PLACED.clear()
    lm.place_many(keys)
    for k in keys:
        assert lm._PLACED[k] == _reference_omega_n(*k), k


def test_place_many_skips_invalid_keys():
    lm._PLACED.clear()
    lm.place_many([(-1.0, 16000.0, "traditional", None, 0.0), ("x", 1, "observer", None, 0.1)])
    assert lm._PLACED == {}


SWEEP = """
[sweep]
samples = 6
seed = 11
[set]
"run.duration_s" = 0.02
"run.record" = false
[axes]
"firmware.kii_fraction" = [0.0, 0.125]
"firmware.decoupling" = [false, true]
"firmware.bandwidth_hz" = { uniform = [200.0, 1200.0] }
"plant.inertia_kgm2" = { loguniform = [1e-5, 1e-4] }
"""


def _clear():
    from rdc.scenario import firmware_map

    lm._PLACED.clear()
    firmware_map._COMPILED.clear()


def test_batch_built_rows_are_each_scenario_alone():
    from rdc.exec import batch_build
    from rdc.exec.sweep_parse import loads_sweep
    from rdc.exec.sweep_run import METRIC_COLUMNS, metric_columns, run_scenario, sweep_rows

    sw = loads_sweep(SWEEP)
    _clear()
    rows = sweep_rows(sw, range(sw.count))  # placed in one pass
    keys = set(lm._PLACED)
    ahead = set(batch_build.placement_keys(sw, range(sw.count)))
    assert len(ahead) == sw.count and ahead <= keys  # every scenario placed ahead
    for r in rows:
        _clear()  # alone: nothing placed or compiled ahead
        alone = metric_columns(run_scenario(sw.scenario(r["index"]))["metrics"])
        assert {c: r[c] for c in METRIC_COLUMNS} == alone
        assert len(lm._PLACED) == 1 and next(iter(lm._PLACED)) in keys


@pytest.mark.parametrize("bandwidth", [2500.0, 4000.0])
def test_batch_validation_refuses_with_runs_message(bandwidth):
    from rdc.exec import batch_build
    from rdc.exec.sweep_parse import loads_sweep
    from rdc.exec.sweep_spec import SweepError, validate_all

    text = SWEEP.replace(
        '"firmware.bandwidth_hz" = { uniform = [200.0, 1200.0] }',
        f'"firmware.bandwidth_hz" = [500.0, {bandwidth}]',
    ).replace('"run.record" = false', '"run.record" = false\n"run.isr_hz" = 4000.0')
    sw = loads_sweep(text)
    msgs = []
    for validate in (validate_all, batch_build.validate_all):
        _clear()
        with pytest.raises(SweepError) as e:
            validate(sw)
        msgs.append(str(e.value))
    assert msgs[0] == msgs[1]


def test_dask_tasks_group_whole_batches():
    from rdc.exec.sweep import TASK_SCENARIOS, dask_tasks
    from rdc.exec.sweep_store import batches

    for count, threads in ((8, 2), (3000, 2), (100_000, 64), (1_000_000, 8)):
        todo = batches(count)
        groups = dask_tasks(todo, threads)
        assert [b for g in groups for b in g] == todo  # every batch once, in order
        sizes = [sum(e - s for s, e in g) for g in groups]
        assert max(sizes) <= max(TASK_SCENARIOS, max(e - s for s, e in todo))
        if count >= 4 * threads * TASK_SCENARIOS:
            assert min(sizes[:-1]) > TASK_SCENARIOS // 2  # ~10^3 scenarios a task


def test_dask_submission_is_bounded_and_rows_are_the_same(tmp_path):
    distributed = pytest.importorskip("distributed")
    from rdc.exec import sweep as sweep_mod
    from rdc.exec.sweep_parse import loads_sweep

    sw = loads_sweep(SWEEP)
    want = sweep_mod.run_sweep(sw, tmp_path / "local", processes=1).to_pylist()
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        submitted, real = [], client.submit

        def submit(*a, **k):
            in_flight = sum(not f.done() for f in submitted)
            assert in_flight < sweep_mod.TASKS_PER_THREAD  # one worker thread
            f = real(*a, **k)
            submitted.append(f)
            return f

        client.submit = submit
        got = sweep_mod.run_sweep(sw, tmp_path / "dask", client=client).to_pylist()
    assert len(submitted) >= 4  # several tasks of whole batches, not one per scenario
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in got] == [
        {k: v for k, v in r.items() if k != "wall_s"} for r in want
    ]


def test_parallel_validation_raises_the_lowest_bad_index():
    from rdc.exec import batch_build
    from rdc.exec.sweep_parse import loads_sweep
    from rdc.exec.sweep_spec import SweepError, validate_all

    # 640 scenarios; a normal inertia of mean 2.5 sigma is negative in a few of them
    text = SWEEP.replace("samples = 6", "samples = 160").replace(
        '"plant.inertia_kgm2" = { loguniform = [1e-5, 1e-4] }',
        '"plant.inertia_kgm2" = { normal = [2.5e-5, 1e-5] }',
    )
    sw = loads_sweep(text)
    assert sw.count >= batch_build.PARALLEL_MIN
    msgs = []
    for validate in (validate_all, lambda s: batch_build.validate_all(s, processes=2)):
        _clear()
        with pytest.raises(SweepError) as e:
            validate(sw)
        msgs.append(str(e.value))
    assert msgs[0] == msgs[1] and "plant.inertia_kgm2" in msgs[0]
    assert "(scenario 0 " not in msgs[0]
