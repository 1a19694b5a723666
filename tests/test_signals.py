"""rdc.analysis.signals: the one estimator of the angle-error harmonics recovers known
harmonics within a bound derived from float rounding, whatever the angles cover, and the
data sheet, the calibration and the capture report the identical figure (==) for the same
error."""

import dataclasses
import json
import math

import numpy as np
import pytest

from rdc import scenario as scn
from rdc.analysis import ds_accuracy, ds_common, signals
from rdc.analysis.capture import settle_s
from rdc.analysis.signals import angle_error, angle_error_stats, error_harmonics
from rdc.cli import main
from rdc.config import ARCMIN_PER_RAD, ERROR_ORDERS

U = 2.0**-53  # unit roundoff of float64


def _design(theta):
    cols = [np.ones_like(theta)]
    for k in ERROR_ORDERS:
        cols += [np.cos(k * theta), np.sin(k * theta)]
    return np.column_stack(cols)


def _signal(theta, seed, c0=0.05):
    """An error made of orders 1..10 of known amplitudes (1e-4..1e-3 rad), computed from the
    same cos/sin columns the estimator builds: ``(e, x, amplitudes)``."""
    rng = np.random.default_rng(seed)
    amp = rng.uniform(1e-4, 1e-3, len(ERROR_ORDERS))
    phase = rng.uniform(-math.pi, math.pi, len(ERROR_ORDERS))
    x = np.empty(1 + 2 * len(ERROR_ORDERS))
    x[0] = c0
    x[1::2] = amp * np.sin(phase)  # cos(k theta) coefficient
    x[2::2] = amp * np.cos(phase)  # sin(k theta) coefficient
    a = _design(theta)
    e = a[:, 0] * x[0]
    for j in range(1, x.size):
        e = e + a[:, j] * x[j]
    return e, x, np.hypot(x[1::2], x[2::2])


def _bound(theta, x, db_extra=0.0):
    """The largest error of any amplitude, derived from the float rounding (``db_extra``: a
    further rounding of each sample of the error [rad]).

    The synthetic error is ``A x`` with the estimator's own design ``A`` (the same cos/sin
    bits), so only these perturb the fit:

    - the signal: each sample is a sum of m = 21 products of terms |A_ij| <= 1, rounded by
      at most ``(m + 1) u |x|_1``; the centring subtracts one constant (a shift the fitted
      ``c_0`` absorbs exactly) with a rounding of ``u |e|``, and the wrap adds ``pi`` (at most
      half an ulp of pi, ``2^-52``) and removes it exactly (Sterbenz): ``db`` per sample;
    - the solver: Householder QR is backward stable (Higham, Accuracy and Stability of
      Numerical Algorithms, 2nd ed., Thm 19.4 and 20.3): the computed solution is the exact
      least-squares solution for ``A + dA``, ``b + dB`` with column norms
      ``|dA_j| <= g |A_j|``, ``g = m N u`` (the constant of the theorem taken as 1), doubled
      for the second stage (the minimum-norm solve of the triangular factor).

    The system is consistent (residual 0), so to first order
    ``|x_hat - x|_2 <= |A^+|_2 (|dA|_2 |x|_2 + |db|_2)`` with ``|A^+|_2 = 1 / sigma_min(A)``;
    an amplitude ``hypot(a_k, b_k)`` moves by at most the 2-norm of its pair's errors.
    """
    a = _design(theta)
    n, m = a.shape
    g = 2.0 * m * n * U
    db = (m + 1) * U * np.sum(np.abs(x)) + U * np.max(np.abs(a @ x)) + 2.0**-52 + db_extra
    sigma_min = np.linalg.svd(a, compute_uv=False)[-1]
    col = np.linalg.norm(a, axis=0)
    da = g * np.linalg.norm(col)  # >= |dA|_F >= |dA|_2
    dbn = math.sqrt(n) * db + g * np.linalg.norm(a @ x)
    return (da * np.linalg.norm(x) + dbn) / sigma_min


def _projection(theta, e):
    """The estimator this one replaced: ``2 |mean(e exp(-j k theta))|`` after the mean."""
    e = signals.remove_mean_angle(e)
    return np.array([2.0 * abs(np.mean(e * np.exp(-1j * k * theta))) for k in ERROR_ORDERS])


COVERAGES = {
    # the calibration's: four whole electrical turns, uniform
    "whole turns": lambda n: 2 * math.pi * 4 * np.arange(n) / n,
    # an accelerating rotor over 1.37 turns: neither uniform nor whole (the last turn fitted)
    "1.37 turns accelerating": lambda n: 2 * math.pi * 1.37 * (np.arange(n) / n) ** 2,
}
#: The old example capture's: 0.8 of a turn after the start-up is left out.
PART_TURN = lambda n: 2 * math.pi * 0.8 * np.arange(n) / n + 0.3  # noqa: E731


def _fitted(theta):
    """The angles the estimator fits (:func:`signals.whole_turn_rows`)."""
    start, _ = signals.whole_turn_rows(theta)
    return theta[start:]


@pytest.mark.parametrize("coverage", sorted(COVERAGES))
@pytest.mark.parametrize("n", [1278, 4000])
def test_known_harmonics_are_recovered_within_the_rounding_bound(coverage, n):
    theta = COVERAGES[coverage](n)
    e, x, amp = _signal(theta, n)
    got = np.array(error_harmonics(theta, e))
    bound = _bound(_fitted(theta), x)
    assert np.all(np.abs(got - amp) <= bound), (np.max(np.abs(got - amp)), bound)
    assert bound < 1e-4 * amp.min()  # the bound means something
    if coverage != "whole turns":  # where the projection would have leaked between orders
        assert np.max(np.abs(_projection(theta, e) - amp)) > 1e3 * bound


def test_the_turns_covered_count_each_sample_as_its_step():
    """``n`` samples ``2 pi / n`` apart cover one turn (not ``(n - 1) / n``), wrapped or
    not; a constant speed over ``T`` seconds sampled every ``dt`` covers at least ``T``."""
    for n in (7, 1000, 12345):
        th = 2 * math.pi * np.arange(n) / n
        assert abs(signals.turns_covered(th) - 1) < 1e-12
        assert abs(signals.turns_covered(signals.wrap(3 * th)) - 3) < 1e-12
        assert signals.whole_turn_rows(th) == (0, signals.turns_covered(th))
        assert signals.whole_turn_rows(th[1:])[0] is None  # one step short of a turn
    t = np.arange(0, 0.1, 1 / 16000)
    for speed in (1.0 / 0.1, 1.0 / 0.1 * (1 - 1e-6)):  # turns per second
        th = 2 * math.pi * speed * t[t >= t[-1] - 0.1]
        assert signals.turns_covered(th) >= speed * 0.1 * (1 - 1e-12)


def test_less_than_one_turn_gives_no_harmonics_and_says_how_much_is_covered():
    """Over 0.8 of a turn the ten orders are not identifiable (condition number ~250):
    None, and the statistics carry ``turns``; rms and max are still given."""
    theta = PART_TURN(1278)
    e, _, _ = _signal(theta, 1)
    assert error_harmonics(theta, e) is None
    assert signals.whole_turn_rows(theta) == (None, signals.turns_covered(theta))
    assert abs(signals.turns_covered(theta) - 0.8) < 1e-12
    t = np.arange(theta.size) / 16000
    trace = {"t": t, "theta": theta, "p_est": theta + e}
    s = angle_error_stats(trace, 1)
    assert s["h1_arcmin"] is s["h2_arcmin"] is s["harmonics_arcmin"] is None
    assert abs(s["turns"] - 0.8) < 1e-12 and s["rms_arcmin"] > 0 and s["max_arcmin"] > 0
    assert "need one whole electrical turn (the capture covers 0.8)" in signals.harmonics_text(
        s, "the capture"
    )
    json.dumps(s, allow_nan=False)  # JSON null, not NaN


def test_whole_turn_selection_keeps_an_unfitted_order_out_of_the_fitted_ones():
    """2.5 uniform turns, 1000 samples a turn, with order 13 (not fitted) added: the last
    2000 samples (two whole turns) are fitted, over which the sampled orders are orthogonal,
    so orders 1..10 come out within the rounding bound plus what order 13 can move them by
    in float; over all 2.5 turns it would leak far beyond that.

    With the residual ``z`` (order 13) no longer 0 the first-order bound of the solver
    gains ``|A^+|^2 |dA| |z|`` (Higham, Thm 20.1), and the exact least-squares solution
    moves by ``A^+ z``, ``|A^+ z| <= |A^T z| / sigma_min^2``, where the computed ``A^T z``
    is within ``n u |A|^T |z|`` of the exact one (componentwise)."""
    n = 2500
    theta = 2 * math.pi * 2.5 * np.arange(n) / n
    e, x, amp = _signal(theta, 5)
    z = 5e-4 * np.cos(13 * theta + 0.7)
    start, turns = signals.whole_turn_rows(theta)
    assert (start, round(turns, 12)) == (500, 2.5)
    got = np.array(error_harmonics(theta, e + z))
    a, zf = _design(theta[start:]), z[start:]
    sigma_min = np.linalg.svd(a, compute_uv=False)[-1]
    g = 2.0 * a.shape[1] * a.shape[0] * U
    da = g * np.linalg.norm(np.linalg.norm(a, axis=0))
    atz = np.abs(a.T @ zf) + a.shape[0] * U * (np.abs(a).T @ np.abs(zf))
    leak = np.linalg.norm(atz) / sigma_min**2
    bound = _bound(theta[start:], x, 2 * U * 5e-4) + da * np.linalg.norm(zf) / sigma_min**2
    bound += leak
    assert np.all(np.abs(got - amp) <= bound), (np.max(np.abs(got - amp)), bound)
    assert bound < 1e-6 * amp.min()
    c, *_ = np.linalg.lstsq(_design(theta), signals.remove_mean_angle(e + z), rcond=None)
    over_all = np.hypot(c[1::2], c[2::2])
    assert np.max(np.abs(over_all - amp)) > 1e3 * bound


def test_an_offset_near_half_a_turn_is_not_split_across_the_wrap():
    """The same ripple about an offset of pi - 1e-3 rad, given wrapped (so it jumps by a
    turn): the same amplitudes within the bound, plus the rounding of that first wrap (an
    addition and a subtraction of pi near 2 pi: two ulps of 2 pi, ``8 pi u``, per sample)."""
    theta = COVERAGES["1.37 turns accelerating"](3000)
    e, x, amp = _signal(theta, 7, c0=math.pi - 1e-3)
    wrapped = signals.wrap(e)
    start, _ = signals.whole_turn_rows(theta)
    assert wrapped[start:].min() < -3 and wrapped[start:].max() > 3
    got = np.array(error_harmonics(theta, wrapped))
    assert np.all(np.abs(got - amp) <= _bound(theta[start:], x, 8 * math.pi * U)), got - amp


def test_blocks_agree_with_one_factorisation(monkeypatch):
    """A long capture is factored in blocks of rows: the same amplitudes within the bound."""
    theta = COVERAGES["1.37 turns accelerating"](5000)
    e, x, _ = _signal(theta, 3)
    one = np.array(error_harmonics(theta, e))
    monkeypatch.setattr(signals, "_LSQ_BLOCK", 333)
    blocks = np.array(error_harmonics(theta, e))
    assert np.all(np.abs(blocks - one) <= 2 * _bound(_fitted(theta), x))


def test_degenerate_inputs_give_no_harmonics_or_finite_ones():
    """A standstill, no samples, one sample, less than a turn: None (no whole turn); fewer
    samples than unknowns over a whole turn: finite (the minimum-norm solution)."""
    rng = np.random.default_rng(0)
    assert error_harmonics(np.full(200, 0.4), 1e-4 * rng.standard_normal(200)) is None
    assert error_harmonics(np.zeros(0), np.zeros(0)) is None
    assert error_harmonics(np.zeros(1), np.zeros(1)) is None
    assert error_harmonics(np.arange(5.0), 1e-3 * np.arange(5.0)) is None
    few = error_harmonics(2 * math.pi * np.arange(5) / 5, 1e-3 * np.arange(5.0))
    assert np.all(np.isfinite(few))


# ---- the same figure from the data sheet, the calibration and the capture


def _exact_trace(pp=2, n=4096, first=600):
    """A trace whose data sheet error ``wrap(pp p_est - pp theta)`` and calibration error
    ``pp (p_est - theta)`` are the same bits: dyadic instants, angles on a 2^-30 grid and
    errors on a 2^-40 grid (every sum, difference, product by pp and the wrap are exact)."""
    t = np.arange(n) * 2.0**-14
    th_true = 2 * math.pi * 0.9 * (t / t[-1]) ** 1.5
    theta = np.round(th_true * 2.0**30) / 2.0**30
    e, _, _ = _signal(pp * theta, 11, c0=0.002)
    err = np.round(e * 2.0**40) / 2.0**40
    p_est = theta + err / pp
    assert np.array_equal(pp * (p_est - theta), err)
    assert np.array_equal(signals.wrap(pp * p_est - pp * theta), err)
    zero = np.zeros(n)
    return {"t": t, "theta": theta, "p_est": p_est, "omega": zero, "alpha": zero}, t[first]


def test_datasheet_and_calibration_report_the_same_figure_for_the_same_error():
    pp = 2
    trace, skip = _exact_trace(pp)
    turn_s = trace["t"][-1] - skip  # the data sheet's last "turn": the same rows
    base = ds_common.converter_scenario(scn.load(None))
    loop = ds_common.Loop(1.0, 1.0, 0.0, 16000.0, pp, 0.01, 0.1, 0.0)
    plan = dataclasses.replace(ds_common.QUICK, turn_s=turn_s)
    figs, _ = ds_accuracy.accuracy_figures(base, loop, plan, {("acc", 0): trace})
    stats = angle_error_stats(trace, pp, skip)  # what calibrate and capture report
    assert stats["rows"] == np.count_nonzero(trace["t"] >= trace["t"][-1] - turn_s)
    assert figs["accuracy_h1_arcmin"]["value"] == stats["h1_arcmin"]
    assert figs["accuracy_h2_arcmin"]["value"] == stats["h2_arcmin"]
    # and the datasheet's estimator on the calibration's error directly
    th_e, err = angle_error(trace, pp, skip)
    h1, h2 = ds_accuracy.harmonics(th_e, err)
    assert [h1 * ARCMIN_PER_RAD, h2 * ARCMIN_PER_RAD] == stats["harmonics_arcmin"][:2]


def test_capture_and_calibrate_commands_report_the_same_figure(tmp_path):
    """``capture FILE`` and ``calibrate --capture FILE --apply`` on the same capture: the
    identical statistics, equal to the estimator's on the written trace and to the data
    sheet's harmonics of that error."""
    ex = tmp_path / "ex"
    assert main(["capture", "--write-example", str(ex)]) == 0
    assert main(["capture", str(ex / "example.csv"), "--out", str(tmp_path / "cap")]) == 0
    cal = ["calibrate", "--capture", str(ex / "example.csv"), "--apply"]
    assert main([*cal, "--out", str(tmp_path / "cal")]) == 0
    got = json.loads((tmp_path / "cap" / "summary.json").read_text())["angle_error"]
    rep = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert rep["angle_error_before"] == got
    # the example covers more than a turn after start-up: an ideal resolver's harmonics
    assert 1 <= got["turns"] < 2 and max(got["harmonics_arcmin"][:3]) < 1e-3, got
    with np.load(tmp_path / "cap" / "trace.npz") as z:
        trace = {k: z[k] for k in ("t", "theta", "p_est")}
    pp = scn.load(None)["resolver"]["pole_pairs"]
    assert angle_error_stats(trace, pp, settle_s(trace)) == got
    h1, h2 = ds_accuracy.harmonics(*angle_error(trace, pp, settle_s(trace)))
    assert [h1 * ARCMIN_PER_RAD, h2 * ARCMIN_PER_RAD] == [got["h1_arcmin"], got["h2_arcmin"]]


def test_a_capture_of_less_than_a_turn_reports_null_harmonics(tmp_path, capsys):
    """``capture`` and ``calibrate --capture --apply`` of a capture covering less than a
    turn after start-up: JSON null harmonics, ``turns`` < 1, the printed reason; the same
    dict from both."""
    from rdc.analysis.capture_io import example_capture, write_capture

    path = tmp_path / "short.npz"
    write_capture(path, example_capture(n_isr=400, speed_rpm=600.0))
    assert main(["capture", str(path), "--out", str(tmp_path / "cap")]) == 0
    cal = ["calibrate", "--capture", str(path), "--apply", "--out", str(tmp_path / "c")]
    assert main(cal) == 0
    got = json.loads((tmp_path / "cap" / "summary.json").read_text())["angle_error"]
    rep = json.loads((tmp_path / "c" / "calibration.json").read_text())
    assert rep["angle_error_before"] == got
    assert got["h1_arcmin"] is got["h2_arcmin"] is got["harmonics_arcmin"] is None
    assert 0 < got["turns"] < 1 and got["rms_arcmin"] > 0
    out = capsys.readouterr().out
    why = f"need one whole electrical turn (the capture after start-up covers {got['turns']:.2g})"
    assert out.count(why) == 2, out
