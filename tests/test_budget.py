"""The --budget error budget's gain quantisation row (``rdc.analysis.ranges.budget``) and
the float twin with the firmware's quantised gains (``reference_params(gains=...)``)."""

import math

import numpy as np
import pytest

from firmware_model import reference as fr
from rdc import scenario as scn
from rdc.analysis import ranges as ra
from rdc.io.summary import simulate_scenario
from rdc.sim.driver import build

SHORT = ["run.duration_s=0.02"]

# The default scenario's budget at 0.02 s before the gain quantisation row was added
# (angle error [arcmin rms], velocity noise [rpm rms]): the other rows are unchanged.
BEFORE = {
    "as configured": (0.6834930604581952, 5.45326492840275),
    "ADC resolution": (0.045984178682082176, 1.2757217953316824),
    "CORDIC": (0.6870296963722607, 5.475634434588829),
    "whole arithmetic": (0.6836385136307614, 5.456558757548169),
}


def _budget(overrides=()):
    return ra.budget(
        lambda ov: scn.load(None, [*SHORT, *overrides, *ov]),
        lambda s, ref, gains="ideal": simulate_scenario(s, ref, gains=gains)[2]["metrics"],
    )


def test_reference_params_default_is_the_ideal_gains():
    c = build(scn.load(None, SHORT)).compiled
    ideal = fr.reference_params(c)
    assert ideal.tobytes() == fr.reference_params(c, "ideal").tobytes()
    quant = fr.reference_params(c, gains="quantised")
    p = c.params
    for k in fr.LOOP_GAINS:
        assert ideal[k] == c.ideal[k]
        assert quant[k] == int(p[k + "_m"]) * 2.0 ** -int(p[k + "_s"])
        # the rounding of a 31-bit mantissa: within half an LSB of the shift
        assert abs(quant[k] - ideal[k]) <= 2.0 ** -(int(p[k + "_s"]) + 1)
    assert any(quant[k] != ideal[k] for k in fr.LOOP_GAINS)
    # the firmware's SI gains are the same quantised gains (kp: integer units T 2^16 per 1/s)
    assert quant["kp"] == pytest.approx(c.gains["kp"] * 2.0**16 / c.config.isr_hz, rel=1e-12)
    others = [f for f in fr.REF_PARAM_FIELDS if f not in fr.LOOP_GAINS]
    assert all(quant[f] == ideal[f] for f in others)  # compensation off: kc 1, kq 0
    with pytest.raises(ValueError, match="gains"):
        fr.reference_params(c, gains="rounded")


def test_reference_params_quantised_compensation_gains():
    ov = [*SHORT, "firmware.comp_gain_cos=1.01", "firmware.comp_quadrature_deg=0.7"]
    c = build(scn.load(None, ov)).compiled
    quant = fr.reference_params(c, gains="quantised")
    ideal = fr.reference_params(c)
    for k in fr.COMP_GAINS:
        assert quant[k] == int(c.params[k + "_m"]) * 2.0 ** -int(c.params[k + "_s"])
        assert quant[k] == pytest.approx(ideal[k], rel=1e-8)
    assert quant["comp_off_sin"] == ideal["comp_off_sin"]


def test_budget_has_the_gain_quantisation_row_and_the_others_unchanged():
    rows = {r["source"]: r for r in _budget()}
    assert list(rows) == ["as configured", *(s[0] for s in ra.BUDGET_SOURCES)]
    g = rows["gain quantisation"]
    for k in ("angle_error_arcmin_rms", "velocity_noise_rpm_rms", "angle_share", "velocity_share"):
        assert math.isfinite(g[k])
    a0 = rows["as configured"]["angle_error_arcmin_rms"]
    v0 = rows["as configured"]["velocity_noise_rpm_rms"]
    # the ideal-gains float twin is the whole-arithmetic row's run
    twin = rows["whole arithmetic"]
    assert g["angle_share"] == (g["angle_error_arcmin_rms"] - twin["angle_error_arcmin_rms"]) / a0
    assert (
        g["velocity_share"] == (g["velocity_noise_rpm_rms"] - twin["velocity_noise_rpm_rms"]) / v0
    )
    for source, (a, v) in BEFORE.items():
        assert rows[source]["angle_error_arcmin_rms"] == pytest.approx(a, rel=1e-12)
        assert rows[source]["velocity_noise_rpm_rms"] == pytest.approx(v, rel=1e-12)


def test_gain_quantisation_share_is_zero_when_quantised_equals_ideal(monkeypatch):
    # both float twin runs with the same (ideal) gains: the quantised record is the ideal one
    monkeypatch.setattr(fr, "_quantised", lambda compiled, k: compiled.ideal[k])
    c = build(scn.load(None, SHORT)).compiled
    assert fr.reference_params(c, "quantised").tobytes() == fr.reference_params(c).tobytes()
    gain_row = [s for s in ra.BUDGET_SOURCES if s[0] == "gain quantisation"]
    monkeypatch.setattr(ra, "BUDGET_SOURCES", tuple(gain_row))
    calls = []

    def metrics(s, ref, gains="ideal"):
        calls.append((ref, gains))
        return simulate_scenario(s, ref, gains=gains)[2]["metrics"]

    rows = ra.budget(lambda ov: scn.load(None, [*SHORT, *ov]), metrics)
    assert calls == [(False, "ideal"), (True, "quantised"), (True, "ideal")]
    g = rows[1]
    assert g["source"] == "gain quantisation"
    assert g["angle_share"] == 0.0 and g["velocity_share"] == 0.0
    assert g["angle_error_arcmin_rms"] > 0


def test_gain_quantisation_share_definition():
    """(quantised - ideal) / as given, for both figures, from stand-in metrics."""
    figs = {
        (False, "ideal"): (2.0, 10.0),
        (True, "ideal"): (1.0, 4.0),
        (True, "quantised"): (1.5, 5.0),
    }
    arcmin = 180.0 / math.pi * 60.0

    def metrics(s, ref, gains="ideal"):
        a, v = figs[(ref, gains)] if ref else figs[(False, "ideal")]
        return {"err_rms": a / arcmin, "v_ripple_rms": v / ra.RPM}

    rows = {r["source"]: r for r in ra.budget(lambda ov: scn.load(None, [*SHORT, *ov]), metrics)}
    g = rows["gain quantisation"]
    assert g["angle_share"] == pytest.approx(0.25, rel=1e-12)
    assert g["velocity_share"] == pytest.approx(0.1, rel=1e-12)
    assert np.isclose(g["angle_error_arcmin_rms"], 1.5)
