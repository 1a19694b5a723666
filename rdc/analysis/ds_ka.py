"""Data sheet: the acceleration error constant ``Ka`` (type II) or the jerk error constant
(type III) under a ramp from rest, and the largest acceleration for 5 deg of lag."""

import math

import numpy as np
from scipy.signal import lfilter

from rdc.analysis.ds_common import conditions, entry, instant_note, seeds_of, spread_note
from rdc.analysis.signals import wrap
from rdc.config import ARCMIN_PER_RAD, LAG_LIMIT_DEG, MIN_WINDOW_S, SPEED_MARGIN, STEP_START_S


def closed_form_lag(loop, a_e, n):
    """Lag ``theta - P_RD`` [rad] of the implemented loop over ``n`` ISRs after an
    acceleration step ``a_e`` from rest (closed form: ``H(z)`` on the sampled ramp).

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    a_e : float
        Electrical acceleration [rad/s^2].
    n : int >= 1
        Number of ISRs.
    """
    t = np.arange(n) / loop.isr_hz
    theta = 0.5 * a_e * t * t
    return theta - lfilter(*loop._z(), theta)


def ramp_acceleration(loop):
    """The electrical acceleration [rad/s^2] whose lag peaks at ``loop.lag_rad`` (closed
    form; for a well-damped type-II loop that is the steady lag, ``a = K_I lag``).

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    """
    n = int(2 * loop.settle_s * loop.isr_hz) + 16
    return loop.lag_rad / float(np.max(closed_form_lag(loop, 1.0, n)))


def ramp_plan(loop, plan):
    """(electrical acceleration [rad/s^2], duration [s]) of the Ka ramp: settling, then the
    averaging window; window and acceleration cut where the speed would come near the
    velocity limit (SPEED_MARGIN of it).

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    plan : rdc.analysis.ds_common.Plan
        The measurement plan.
    """
    a_e = ramp_acceleration(loop)
    window = plan.window_s
    v_max = SPEED_MARGIN * loop.vel_limit_rps * 2 * math.pi
    if a_e * (loop.settle_s + window) > v_max:
        window = max(min(plan.window_s, MIN_WINDOW_S), v_max / a_e - loop.settle_s)
        a_e = min(a_e, v_max / (loop.settle_s + window))
    return a_e, STEP_START_S + loop.settle_s + window


def ramp_motion(loop, a_e, top_rps=None):
    """A ramp from rest at electrical acceleration ``a_e`` from STEP_START_S (to ``top_rps``
    electrical, held, or without end).

    Parameters
    ----------
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    a_e : float
        Electrical acceleration [rad/s^2].
    top_rps : float, optional
        Electrical speed the ramp ends at [rev/s] (default: no end).
    """
    m = {
        "kind": "ramp",
        "speed_rpm": 0.0,
        "acceleration_rps2": a_e / (2 * math.pi) / loop.pole_pairs,
        "start_s": STEP_START_S,
    }
    if top_rps is not None:
        m["max_speed_rpm"] = top_rps / loop.pole_pairs * 60.0
    return m


def ka_jobs(base, loop, plan):
    """The ramp runs of ``Ka`` (or the jerk constant): one per seed, recording ``P_RES``.

    Parameters
    ----------
    base : dict
        The converter scenario (:func:`rdc.analysis.ds_common.converter_scenario`).
    loop : rdc.analysis.ds_common.Loop
        Its loop.
    plan : rdc.analysis.ds_common.Plan
        Lengths and counts of the measurements.

    Returns
    -------
    list of tuple
        Jobs ``(key, "motion" | "dwell", args)`` for :func:`rdc.analysis.ds_common.run_batch`.
    """
    a_e, dur = ramp_plan(loop, plan)
    motion = ramp_motion(loop, a_e)
    args = (base, motion, dur)
    return [(("ka", s), "motion", (*args, s, True, ("pres",))) for s in seeds_of(base, plan)]


def measurement_error(r, loop):
    """Largest error of the firmware's measured angle P_RES against the true electrical
    angle over a run [rad] (ADC quantisation, angle method, resolver errors, noise).

    Parameters
    ----------
    r : rdc.sim.driver.Result
        A run with the ``pres`` register recorded.
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    """
    pres = r["pres"].astype(np.float64) * (2 * math.pi / 2**32)
    return float(np.max(np.abs(wrap(pres - loop.angle(r)))))


def lag_figures(res, keys, loop, a_e):
    """Per ramp run of ``keys``: ``Ka`` estimate (``a_e`` / mean steady lag), jerk estimate
    (``a_e`` / integral of the lag over the settling), peak lag [rad], mean steady lag [rad]
    and the lag curve ``(t, lag)``; each a list (None where the lag is not positive).

    Parameters
    ----------
    res : dict
        Results of :func:`rdc.analysis.ds_common.run_batch`.
    keys : list of tuple
        The ``("ka", seed)`` keys of the ramp runs.
    loop : rdc.analysis.ds_common.Loop
        The converter's loop.
    a_e : float > 0
        Electrical acceleration of the ramp [rad/s^2].
    """
    kas, jerks, peaks, residuals, curves = [], [], [], [], []
    for k in keys:
        r = res[k]
        t = r["t"]
        lag = wrap(loop.angle(r) - loop.pole_pairs * r["p_est"])
        on = t >= STEP_START_S
        win = t >= STEP_START_S + loop.settle_s
        curves.append((t, lag))
        peaks.append(float(np.max(np.abs(lag[on]))))
        mean_lag = float(np.mean(lag[win]))
        residuals.append(mean_lag)
        kas.append(a_e / mean_lag if mean_lag > 0 else None)
        # The lag has decayed to exp(-SETTLE_TAU) of its peak after settle_s: integrate up
        # to there (beyond it the integral would only gather measurement error).
        integral = float(np.sum(lag[on & ~win])) / loop.isr_hz
        jerks.append(a_e / integral if integral > 0 else None)
    return kas, jerks, peaks, residuals, curves


def ka_figures(base, loop, plan, res):
    """``ka_per_s2``, ``jerk_per_s3``, ``max_accel_rps2_5deg``; and the lag curves.

    Parameters
    ----------
    base : dict
        The converter scenario (:func:`rdc.analysis.ds_common.converter_scenario`).
    loop : rdc.analysis.ds_common.Loop
        Its loop.
    plan : rdc.analysis.ds_common.Plan
        Lengths and counts of the measurements.
    res : dict
        Results of the jobs of :func:`ka_jobs` (and others).
    """
    a_e, dur = ramp_plan(loop, plan)
    keys = sorted(k for k in res if k[0] == "ka")
    # Derived error of a lag measurement: the output P_RD = H (theta + q) moves by at most
    # l1(h) times the largest error q of the measured angle P_RES over the run.
    q = max(measurement_error(res[k], loop) for k in keys)
    delta = loop.impulse_l1() * q
    kas, jerks, peaks, residuals, curves = lag_figures(res, keys, loop, a_e)
    n = len(keys)
    a_rps2 = a_e / (2 * math.pi)
    ramp = (
        f"ramp from rest at {a_rps2:.4g} rps^2 (electrical) for {(dur - STEP_START_S) * 1e3:.3g} "
        f"ms, lag averaged after {loop.settle_s * 1e3:.3g} ms{instant_note(loop)}"
    )
    args = (base, loop, n, a_e, ramp, delta, kas, jerks, peaks, residuals)
    figs = _type2(*args) if not loop.type3 else _type3(*args)
    return figs, (curves, a_e)


def _type2(base, loop, n, a_e, ramp, delta, kas, jerks, peaks, residuals):
    """The figures of a type-II loop: ``Ka`` from the steady lag, no jerk constant."""
    limit = math.radians(LAG_LIMIT_DEG)
    ka = float(np.mean([x for x in kas if x is not None])) if any(kas) else None
    lag_ss = float(np.mean(residuals))
    rel = delta / lag_ss if lag_ss > 0 else math.inf
    ka_fig = entry(
        ka,
        conditions(
            base,
            n,
            f"{ramp}: a / steady lag {math.degrees(lag_ss):.4g} deg; +-{rel * 100:.2g} % "
            f"(derived: l1 norm of the loop's impulse response x the largest error of the "
            f"measured angle P_RES = {delta * ARCMIN_PER_RAD:.3g} arcmin); implied by the "
            "gains: K_I = "
            f"{loop.ki:.6g} 1/s^2 (quantised)",
        )
        + spread_note(kas, ".6g"),
        bound_rel=rel,
        implied=loop.ki,
    )
    jerk = entry(
        None, "type II: the lag under constant jerk grows without bound (no jerk constant)"
    )
    overshoot = max(peaks) / lag_ss - 1.0 if lag_ss > 0 else 0.0
    a5 = ka * limit / (2 * math.pi) if ka else None
    over = (
        f"; the transient peak lag exceeds the steady one by {overshoot * 100:.2g} %"
        if overshoot > 0.01
        else ""
    )
    accel = entry(a5, f"Ka x 5 deg (steady lag 5 deg, electrical rps^2){over}")
    return {"ka_per_s2": ka_fig, "jerk_per_s3": jerk, "max_accel_rps2_5deg": accel}


def _type3(base, loop, n, a_e, ramp, delta, kas, jerks, peaks, residuals):
    """The figures of a type-III loop: no ``Ka`` (the lag decays to zero), the jerk
    constant from the integral of the lag, the acceleration for a 5 deg peak lag."""
    limit = math.radians(LAG_LIMIT_DEG)
    a_rps2 = a_e / (2 * math.pi)
    span = loop.settle_s
    js = [x for x in jerks if x is not None]
    kj = float(np.mean(js)) if js else None
    integral = a_e / kj if kj else math.inf
    rel = delta * span / integral
    ka_fig = entry(
        None,
        conditions(
            base,
            n,
            f"type III (observer with K_IIRD = {loop.kii:.4g} 1/s^3): the lag under constant "
            f"acceleration decays to zero ({ramp}: residual mean lag "
            f"{np.mean(residuals) * ARCMIN_PER_RAD:.3g} arcmin, within the derived +-"
            f"{delta * ARCMIN_PER_RAD:.3g} arcmin), so Ka is "
            "unbounded; see the jerk error constant",
        ),
    )
    jerk = entry(
        kj,
        f"a / integral of the lag over the first {loop.settle_s * 1e3:.3g} ms of a ramp from "
        f"rest at {a_rps2:.4g} rps^2 (electrical); +-{rel * 100:.2g} % "
        f"(derived bound); implied by the gains: K_IIRD = {loop.kii:.6g} 1/s^3"
        + spread_note(jerks, ".6g"),
        bound_rel=rel,
        implied=loop.kii,
    )
    pk = float(np.mean(peaks))
    a5 = a_e * limit / pk / (2 * math.pi) if pk > 0 else None
    accel = entry(
        a5,
        f"type III: the acceleration step from rest whose transient peak lag is 5 deg "
        f"(peak {math.degrees(pk):.3g} deg at {a_rps2:.4g} rps^2, scaled: the loop is "
        "linear), electrical rps^2",
    )
    return {"ka_per_s2": ka_fig, "jerk_per_s3": jerk, "max_accel_rps2_5deg": accel}
