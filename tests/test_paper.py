"""The paper's claims C1-C7 as acceptance tests, measured through the firmware.

Each test calls the same function as ``rdc-emu paper`` and asserts its pass
criterion; the thresholds are in ``rdc/config.py`` and their justification beside the
measurements in ``rdc/analysis/paper_claims.py`` (restated here so a failure reads).
"""

import pytest

from rdc import config
from rdc.analysis import paper_claims


@pytest.fixture(scope="module")
def c1_c2():
    return paper_claims.claim_c1_c2()


def test_c1_traditional_rdc_is_equation_1(c1_c2):
    c1 = c1_c2[0]
    # Acceptance thresholds (rdc.config): gain within 1 dB, phase within 5 deg up to 1 kHz,
    # after the documented delay (forward-Euler prediction, computed from the model).
    assert c1["measured"]["max_gain_error_db"] <= config.C1_MAX_GAIN_ERROR_DB, c1
    assert c1["measured"]["max_phase_error_deg"] <= config.C1_MAX_PHASE_ERROR_DEG, c1
    # The delay is a fraction of an ISR period (the prediction is one step ahead).
    assert 0 < c1["measured"]["delay_us"] < 62.5
    assert c1["passed"]


def test_c2_default_bandwidth_is_600_hz(c1_c2):
    c2 = c1_c2[1]
    assert abs(c2["measured"]["minus_3db_hz"] - 600.0) <= 60.0, c2
    assert c2["passed"]


def test_c3_observer_allows_higher_crossover():
    c3 = paper_claims.claim_c3()
    m = c3["measured"]
    # "clearly higher": at least 1.4x (the paper: ~200/125 = 1.6).
    assert m["ratio"] >= config.C3_MIN_RATIO, c3
    # both tuned loops really have (about) the requested margin
    assert abs(m["phase_margin_traditional_deg"] - 45) < 8
    assert abs(m["phase_margin_observer_deg"] - 45) < 8
    assert c3["passed"]


def test_c4_traditional_rings_observer_does_not():
    c4 = paper_claims.claim_c4()
    t, o = c4["measured"]["traditional"], c4["measured"]["observer"]
    assert t["overshoot_pct"] >= 25 and t["oscillation_cycles"] >= 1.5, c4
    assert o["overshoot_pct"] <= 10 and o["oscillation_cycles"] <= 0.5, c4
    # "a 200 rpm step in about 10 ms": the observer run settles (2 %) within 20 ms
    assert o["settling_time_s"] is not None and o["settling_time_s"] < 0.02
    assert c4["passed"]


def test_c5_kt_over_j_errors():
    c5 = paper_claims.claim_c5()
    d = c5["measured"]["max_speed_deviation_of_step_by_kt_over_j_ratio"]
    assert max(d["0.8"], d["1.2"]) <= 0.10, c5
    assert d["3.0"] >= 0.20 and d["3.0"] >= 3 * max(d["0.8"], d["1.2"]), c5
    assert c5["passed"]


def test_c6_kiird_removes_the_offset():
    c6 = paper_claims.claim_c6()
    m = c6["measured"]
    assert abs(m["offset_without_kii_rad"] - m["offset_predicted_rad"]) <= 0.05 * abs(
        m["offset_predicted_rad"]
    ), c6
    assert abs(m["offset_with_kii_rad"]) <= 0.05 * abs(m["offset_without_kii_rad"]), c6
    assert c6["passed"]


def test_c7_disturbance_observer_and_decoupling():
    c7 = paper_claims.claim_c7()
    m = c7["measured"]
    assert m["max_abs_db_up_to_200hz"] <= 3.0, c7
    assert m["improvement"] >= 2.0, c7
    assert c7["passed"]


@pytest.mark.parametrize("cid", sorted(paper_claims.REASONS))
def test_reasons_say_what_is_measured_not_where_it_was_asked(cid):
    """report.md's reasons stand on their own: no reference to a tracker, a vendor or a
    document outside the repository."""
    text = paper_claims.REASONS[cid].lower()
    for word in ("issue", "ticket", "kollmorgen", "beckhoff", "mresbw", "http", "the paper"):
        assert word not in text, (cid, word)
