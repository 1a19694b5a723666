"""Injected wiring faults (resolver.fault) trip the firmware's monitors when they appear."""

import numpy as np
import pytest

from firmware_model.registers import FAULT_AMP_LOW
from rdc import scenario as scn
from rdc.sim.driver import build, simulate


@pytest.mark.parametrize("fault", ["sin_open", "cos_open", "both_open", "excitation_lost"])
def test_wiring_fault_trips_loss_of_signal(fault):
    """Before fault_start_s no fault; after it the amplitude monitor latches within one
    carrier half-turn of the rotor: an open winding leaves sin^2 + cos^2 = sin^2 (or cos^2)
    of the angle, which falls below the 0.2 FS threshold twice per electrical turn; with
    both open it is zero at once.  At 200 rpm a quarter turn takes 75 ms."""
    sc = scn.load(
        None, ["run.duration_s=0.15", f"resolver.fault={fault}", "resolver.fault_start_s=0.05"]
    )
    res = simulate(build(sc))
    t = res.trace["t"]
    amp_low = (res.regs["faults"] & FAULT_AMP_LOW) != 0
    assert not amp_low[t < 0.05].any()
    first = t[np.argmax(amp_low)]
    assert amp_low.any() and 0.05 <= first < 0.05 + 0.076, first
    if fault in ("both_open", "excitation_lost"):
        assert first < 0.05 + 2 / 16000  # the first ISR after the fault


def test_no_fault_no_flag():
    res = simulate(build(scn.load(None, ["run.duration_s=0.1"])))
    assert int(res.fw_state["faults"]) == 0


def test_bad_fault_name():
    with pytest.raises(scn.ScenarioError, match="resolver.fault"):
        scn.load(None, ["resolver.fault=short"])
