"""rdc.exec.many.simulate_many: the same summaries as each scenario alone, on 1 or 2 processes."""

from rdc import scenario as scn
from rdc.exec.many import simulate_many
from rdc.exec.sweep_run import run_scenario


def _scenarios():
    base = ["run.duration_s=0.03"]
    sets = [
        [],
        ["firmware.rdc=traditional"],
        ["firmware.bandwidth_hz=400", "resolver.noise_v_rms=0.01", "run.seed=3"],
        ["resolver.pole_pairs=3", "firmware.angle=cmsis_q31"],
        ["plant.coulomb_nm=0.01", "firmware.decoupling=true"],
        ["adc.samples_per_isr=4", "firmware.velocity_divider=2"],
        ["motion.kind=constant", "motion.speed_rpm=3000"],
    ]
    return [scn.load(None, base + s) for s in sets]


def _strip(summary):
    # wall time and the real-time factor differ between runs; everything else must not
    return {k: v for k, v in summary.items() if k not in ("wall_s", "compile_s", "realtime_factor")}


def test_many_equals_each_alone_on_one_and_two_processes():
    scs = _scenarios()
    alone = [_strip(run_scenario(sc)) for sc in scs]
    assert [_strip(s) for s in simulate_many(scs, processes=1)] == alone
    assert [_strip(s) for s in simulate_many(scs, processes=2, chunk=2)] == alone
    assert len({repr(a["metrics"]) for a in alone}) == len(alone)  # the scenarios differ


def test_bench_command_json(capsys, monkeypatch):
    import json

    from rdc.analysis import bench
    from rdc.cli import main

    monkeypatch.setattr(bench, "SECONDS", 0.01)
    monkeypatch.setattr(bench, "ROUNDS", 1)
    assert main(["bench", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["results"]
    assert [r["name"] for r in rows][0] == "firmware ISR alone (numba)"
    assert all(r["isr_per_s"] > 0 and r["realtime_factor"] > 0 for r in rows)


def test_api_run_follows_run_record_and_checks_finiteness():
    import pytest

    from rdc import api
    from rdc.scenario import ScenarioError

    r = api.run(None, ["run.duration_s=0.01", "run.record=false"])
    assert r.registers.size == 0
    assert api.run(None, ["run.duration_s=0.01"]).registers.size == 160
    with pytest.raises(ScenarioError, match="stays finite"):
        api.run(
            None,
            [
                "run.duration_s=0.05",
                "plant.load_inertia_kgm2=1e-15",
                "plant.shaft_stiffness_nm_per_rad=1e9",
                "plant.shaft_damping_nms_per_rad=1e6",
            ],
        )
