"""The Python API validates its arguments with the CLI's messages (ScenarioError naming the
argument, the value and what is allowed), before anything is written."""

from pathlib import Path

import numpy as np
import pytest

from rdc import api
from rdc.scenario import ScenarioError

ROBUSTNESS = Path(__file__).resolve().parent.parent / "examples" / "robustness.toml"


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"overrides": "run.duration_s=0.01"}, "overrides"),
        ({"overrides": [3]}, "overrides"),
        ({"reference": "yes"}, "reference"),
        ({"reference": 2}, "reference"),
    ],
)
def test_run_refuses_bad_arguments(kwargs, key):
    with pytest.raises(ScenarioError) as e:
        api.run(None, **kwargs)
    assert e.value.key == key


def test_numpy_integers_and_floats_accepted_alike():
    r = api.run({"run": {"seed": np.int64(3), "duration_s": np.float64(0.005)}})
    assert r.scenario["run"]["seed"] == 3 and type(r.scenario["run"]["seed"]) is int
    assert r.scenario["run"]["duration_s"] == 0.005


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"processes": "2"}, "processes"),
        ({"processes": 0}, "processes"),
        ({"processes": -2}, "processes"),
        ({"processes": True}, "processes"),
        ({"workers": 0}, "workers"),
    ],
)
def test_sweep_refuses_bad_counts_before_writing(tmp_path, kwargs, key):
    out = tmp_path / "sw"
    with pytest.raises(ScenarioError) as e:
        api.sweep(ROBUSTNESS, out, **kwargs)
    assert e.value.key == key
    assert not out.exists()


def test_sweep_refuses_a_dict_spec(tmp_path):
    with pytest.raises(ScenarioError, match="the path of a sweep TOML file"):
        api.sweep({"sweep": {"samples": 3}}, tmp_path / "sw")
