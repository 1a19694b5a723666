"""The software RDC measured the way a hardware RDC data sheet states its specifications.

Every figure is measured on the firmware the scenario configures (RDC mode, gains, angle
method, ADC bits, resolver errors, noise) under prescribed motion (a resolver simulator: the
control loop is off, so the observer has no current feed-forward and is the pure tracking
loop, third order with ``K_IIRD``).  Angles, rates and accelerations are those of the
resolver signal, electrical (the converter's own units, as hardware data sheets state them;
mechanical = electrical / pole pairs), speeds in rpm mechanical.  Each measurement is a few
independent runs (``rdc.exec.pool.run_jobs`` spreads them over the cores):

* accuracy: one mechanical turn at constant slow speed; the peak of ``P_RD - theta`` and its
  1st and 2nd electrical harmonics (least squares in the electrical angle);
* ``Ka``: a ramp (``motion.kind = "ramp"``) from rest at the acceleration whose lag peaks at
  ``TEST_LAG_DEG`` in the loop's closed form; ``Ka = a / lag`` from the steady lag, with a
  derived error bound (the l1 norm of the loop's impulse response times the largest error of
  the measured angle ``P_RES`` in the run).  With ``K_IIRD`` the loop is
  type III: the lag decays to zero, and ``a / integral(lag dt)`` is the jerk error constant
  (the steady lag under constant jerk ``j`` is ``j / K_jerk``; by linearity it is ``j`` times
  the integral of the lag after a unit acceleration step, ``1 / K_IIRD``);
* maximum tracking rate: bisection on the speed reached by such a ramp and then held, the
  highest with no fault flag; the run just above it says which limit binds;
* settling after a 179 deg and a 1 deg position step (``motion.kind = "step"``) at
  standstill, to 1 LSB of a 16-bit angle and to 0.1 deg of the settled output, against the
  closed-form step response of the implemented loop (``firmware_model.params.tracking_loop``);
* -3 dB bandwidth and peaking of ``P_RD / theta`` by sine dwell (``rdc.analysis.freqresp.measure``,
  as ``bode --response sensor-position``);
* velocity noise: rms of ``V_O - omega`` at standstill and at 1000 rpm.

Figures that depend on the noise are measured with :attr:`Plan.seeds` seeds when the scenario
has noise (``resolver.noise_v_rms > 0``) and once otherwise (the emulator is deterministic).
A figure that cannot be measured meaningfully is ``None`` with the reason in its conditions.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from firmware_model.params import tracking_loop, tracking_poles, tracking_response
from firmware_model.registers import FAULT_NAMES, STATE_FIELDS, VEL_LIMIT
from rdc import scenario as scn
from rdc.analysis import freqresp as fr
from rdc.exec.pool import cores, run_jobs
from rdc.io.output import IGNORED_KEYS, refuse_ignored
from rdc.scenario.schema import FIELDS
from rdc.sim.driver import build, simulate

ARCMIN_PER_RAD = 180.0 * 60.0 / math.pi
LSB16_RAD = 2.0 * math.pi / 65536  # 1 LSB of a 16-bit angle
BAND_DEG = 0.1  # the second settling band
LAG_LIMIT_DEG = 5.0  # maximum acceleration is stated at 5 deg of lag (AD2S1210 eq. (20))
# The ramps run at the acceleration whose lag peaks at this (closed form): half the 5 deg (or
# half of firmware.tracking_fault_deg if lower), so no tracking fault trips and the atan2 or
# cross detector is linear.
TEST_LAG_DEG = 2.5
STEP_START_S = 0.002  # the steps and ramps start after 2 ms at rest
NOISE_SPEED_RPM = 1000.0
SMALL_STEP_DEG = 1.0
LARGE_STEP_DEG = 179.0
# The Ka ramp's speed stays below this fraction of the velocity register's limit.
SPEED_MARGIN = 0.4
# The transient has decayed to exp(-SETTLE_TAU) after this many slowest time constants.
SETTLE_TAU = 10.0


@dataclass(frozen=True)
class Plan:
    """Lengths and counts of the measurements (the defaults make the datasheet; tests
    use shorter ones).

    ``turn_s``: one mechanical turn in this time (accuracy); ``seeds``: runs per
    noise-dependent figure when the scenario has noise; ``bode_points``: sine dwells;
    ``rate_tol``: the bisection stops at this fraction of the aliasing limit isr_hz / 2;
    ``hold_s``: time a trial speed is held; ``window_s``: averaging window (lag, noise).
    """

    turn_s: float = 1.0
    seeds: int = 5
    bode_points: int = 16
    rate_tol: float = 0.002
    hold_s: float = 0.02
    window_s: float = 0.1


QUICK = Plan(turn_s=0.25, seeds=2, bode_points=7, rate_tol=0.02, hold_s=0.01, window_s=0.03)


# --------------------------------------------------------------------------------------
# The converter under test and its loop
# --------------------------------------------------------------------------------------

_IGNORED_RUN = IGNORED_KEYS["datasheet"]


def converter_scenario(sc):
    """The scenario the measurements start from: ``sc`` without its stimuli.

    Refused (ScenarioError, exit 2) when set: what the datasheet would ignore (the run's
    length and recording, ``[motion]``, ``[command]``, ``[disturbance]``), a wiring fault
    and a firmware pole-pair count other than the resolver's.
    """
    why = "it sets each measurement's length, recording and motion itself"
    refuse_ignored(sc, _IGNORED_RUN, "datasheet", why)
    if "motion" in sc:
        raise scn.ScenarioError(
            "motion",
            "present",
            "no [motion] section",
            reason=f"does not apply to datasheet ({why})",
        )
    for section in ("command", "disturbance"):
        names = [f"{section}.{k}" for k in FIELDS[section]]
        refuse_ignored(sc, names, "datasheet", "it measures the converter under prescribed motion")
    if sc["resolver"]["fault"] != "none":
        raise scn.ScenarioError(
            "resolver.fault", sc["resolver"]["fault"], '"none" for a datasheet (a wired converter)'
        )
    pp = sc["firmware"]["pole_pairs"]
    if pp is not None and pp != sc["resolver"]["pole_pairs"]:
        raise scn.ScenarioError(
            "firmware.pole_pairs",
            pp,
            f"resolver.pole_pairs = {sc['resolver']['pole_pairs']} (or absent) for a datasheet",
        )
    base = {k: dict(v) for k, v in sc.items()}
    base["run"]["decimate"] = 1
    base["run"]["record"] = True
    return base


@dataclass(frozen=True)
class Loop:
    """The tracking loop of a converter scenario, from its quantised gains."""

    kp: float
    ki: float
    kii: float
    isr_hz: float
    pole_pairs: int
    settle_s: float  # SETTLE_TAU slowest closed-loop time constants
    lag_rad: float  # the ramps' peak lag: TEST_LAG_DEG, at most half the tracking fault
    sample_delay_s: float = 0.0  # the measurement instant after the first ADC sample

    def angle(self, r):
        """The true electrical angle at the converter's measurement instant for each ISR of
        run ``r`` (the trace holds the motion at the first ADC sample): ``theta + omega tau
        + alpha tau^2 / 2``, exact for the prescribed motions between their corners."""
        tau = self.sample_delay_s
        return self.pole_pairs * (r["theta"] + r["omega"] * tau + 0.5 * r["alpha"] * tau * tau)

    @property
    def type3(self):
        return self.kii > 0.0

    @property
    def vel_limit_rps(self):
        """The velocity register's clamp, electrical rps: VEL_LIMIT (Q16) angle LSB per ISR."""
        return VEL_LIMIT / 2.0**16 / 2.0**32 * self.isr_hz

    def step(self, n, size=1.0):
        """Closed-form response ``P_RD[k]`` of the implemented loop to a step of ``size`` at
        k = 0 (``H(z)`` of ``params.tracking_loop``, quantised gains; ``P_RD[0] = 0``)."""
        return size * lfilter(*self._z(), np.ones(n))

    def impulse_l1(self):
        """The l1 norm of the loop's impulse response: the most a measurement error of
        amplitude q can move the output (by |q| times it)."""
        n = int(self.settle_s * self.isr_hz) * 4 + 16
        x = np.zeros(n)
        x[0] = 1.0
        return float(np.abs(lfilter(*self._z(), x)).sum())

    def _z(self):
        num, den = tracking_loop(self.kp, self.ki, self.kii, self.isr_hz)
        z1 = np.poly1d([1.0, -1.0])  # d = z - 1
        b = np.poly1d(num)(z1).coeffs
        a = np.poly1d(den)(z1).coeffs
        return np.concatenate([np.zeros(len(a) - len(b)), b]), a


def sample_delay_s(base, compiled):
    """When the converter measures, after the first ADC sample of an ISR [s]: one sample, at
    it; several (synchronous correlation), at their centroid weighted by the square of the
    demodulation reference (the correlation weights each sample by the carrier)."""
    from firmware_model.params import sample_offset

    n = base["adc"]["samples_per_isr"]
    if n == 1:
        return 0.0
    T = 1.0 / base["run"]["isr_hz"]
    t0 = base["adc"]["sample_time_us"] * 1e-6
    offs = np.array([sample_offset(t0, j, n, T) for j in range(n)])
    w = np.mean(np.asarray(compiled.tables[0], np.float64) ** 2, axis=0)
    return float(np.sum(w * offs) / np.sum(w) - offs.min())


def loop_of(base):
    """The :class:`Loop` of a converter scenario (its quantised gains)."""
    c = build(base).compiled
    g = c.gains
    observer = base["firmware"]["rdc"] == "observer"
    kii = g["kii"] if observer else 0.0
    isr = base["run"]["isr_hz"]
    z = np.abs(tracking_poles(g["kp"], g["ki"], kii, isr))
    tau = max(-1.0 / (isr * math.log(min(r, 1.0 - 1e-12))) for r in z)  # (stable: r < 1)
    lag = math.radians(min(TEST_LAG_DEG, 0.5 * base["firmware"]["tracking_fault_deg"]))
    pp = base["resolver"]["pole_pairs"]
    return Loop(g["kp"], g["ki"], kii, isr, pp, SETTLE_TAU * tau, lag, sample_delay_s(base, c))


# --------------------------------------------------------------------------------------
# One run, and the jobs for the pool
# --------------------------------------------------------------------------------------

TRACE_KEYS = ("t", "theta", "omega", "alpha", "p_est", "v_est")


def with_motion(base, motion, duration_s, seed=None):
    """``base`` with ``[motion]`` = ``motion`` (a dict of [motion] keys) for ``duration_s``,
    validated as a scenario file would be."""
    s = {k: dict(v) for k, v in base.items()}
    s["motion"] = dict(motion)
    s["run"]["duration_s"] = duration_s
    if seed is not None:
        s["run"]["seed"] = seed
    return scn.loads(scn.dumps(s))


def run_motion(base, motion, duration_s, seed=None, trace=True, regs=()):
    """Simulate ``base`` under ``motion``; the trace columns TRACE_KEYS (``trace``), the
    registers named in ``regs`` (every ISR) and the final fault flags and clamp counts."""
    r = simulate(build(with_motion(base, motion, duration_s, seed)), record_regs=bool(regs))
    st = r.fw_state
    out = {k: int(st[k]) for k in ("faults", "sat_vel", "sat_acc")}
    if trace:
        out.update({k: np.array(r.trace[k]) for k in TRACE_KEYS})
    out.update({k: np.array(r.regs[k]) for k in regs})
    return out


def _dwell(base, f):
    return complex(fr.measure(base, "sensor-position", [f])["h"][0])


def _job(key, what, args):
    return run_motion(*args) if what == "motion" else _dwell(*args)


def run_batch(jobs, processes=None):
    """``{key: result}`` of jobs ``(key, "motion" | "dwell", args)`` on the cores."""
    out = {}

    def done(job, result):
        out[job[0]] = result

    run_jobs(_job, jobs, done, processes=processes)
    return out


def _seeds(base, plan):
    """The seeds of a noise-dependent figure: ``plan.seeds`` from the scenario's, or just the
    scenario's when it has no noise (the runs would be identical)."""
    s0 = base["run"]["seed"]
    n = plan.seeds if base["resolver"]["noise_v_rms"] > 0 else 1
    return [(s0 + i) % 2**63 for i in range(n)]


def _conditions(base, runs, extra=""):
    adc, rs = base["adc"], base["resolver"]
    return (
        f"{extra}; noise {rs['noise_v_rms']:g} V rms, {adc['bits']}-bit ADC, "
        f"{base['run']['isr_hz'] / 1e3:g} kHz ISR; {runs} run{'s' if runs != 1 else ''}"
    )


def _instant(loop):
    """Where the reference angle is taken, when not at the single ADC sample."""
    if loop.sample_delay_s == 0.0:
        return ""
    return (
        f"; reference: the true angle {loop.sample_delay_s * 1e6:.3g} us after the first ADC "
        "sample (the correlation's centroid)"
    )


def _spread(values, fmt=".3g"):
    v = [x for x in values if x is not None]
    if len(v) < 2:
        return ""
    return f" (spread over {len(v)} seeds {min(v):{fmt}}..{max(v):{fmt}})"


def _entry(value, conditions, **extra):
    return {"value": value, "conditions": conditions, **extra}


# --------------------------------------------------------------------------------------
# Resolution
# --------------------------------------------------------------------------------------


def resolution(base):
    """Bits of the angle output and the velocity register's LSB (register formats)."""
    fields = {f[0]: f for f in STATE_FIELDS}
    bits = np.dtype(fields["p_mech"][1]).itemsize * 8
    frac = 16  # the vel format: Q16 angle LSB per ISR (registers.py)
    c = build(base).compiled
    lsb_rpm = c.scales["vel_rad_s"] * 30.0 / math.pi
    return {
        "resolution_bits": _entry(
            bits,
            f"p_mech: binary angle, 2^{bits} LSB per mechanical turn "
            f"(P_RD: 2^{bits} per electrical turn plus {frac} fractional bits); how many are "
            "meaningful is the accuracy below",
        ),
        "velocity_lsb_rpm": _entry(
            lsb_rpm,
            f"V_O: Q{frac} angle LSB per ISR at {base['run']['isr_hz']:g} Hz "
            f"(2 pi / 2^{bits + frac} rad per ISR), mechanical rpm",
        ),
    }


# --------------------------------------------------------------------------------------
# Accuracy over one slow turn
# --------------------------------------------------------------------------------------


def _wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def accuracy_jobs(base, loop, plan):
    rpm = 60.0 / plan.turn_s
    motion = {"kind": "constant", "speed_rpm": rpm}
    dur = loop.settle_s + plan.turn_s
    return [(("acc", s), "motion", (base, motion, dur, s)) for s in _seeds(base, plan)]


def accuracy_error(r, loop, turn_s):
    """Electrical angle and the output's error ``P_RD - theta`` [rad] over the last turn."""
    m = r["t"] >= r["t"][-1] - turn_s
    th_e = loop.angle(r)[m]
    return th_e, _wrap(loop.pole_pairs * r["p_est"][m] - th_e)


def harmonics(theta_e, err):
    """Amplitudes of the 1st and 2nd electrical harmonics of ``err`` (least squares)."""
    cols = [np.ones_like(theta_e)]
    for k in (1, 2):
        cols += [np.cos(k * theta_e), np.sin(k * theta_e)]
    c, *_ = np.linalg.lstsq(np.column_stack(cols), err, rcond=None)
    return math.hypot(c[1], c[2]), math.hypot(c[3], c[4])


_NOT_ERRORS = ("pole_pairs", "excitation_hz", "excitation_v", "ratio", "noise_v_rms")


def resolver_errors(base):
    """The scenario's resolver non-idealities: every other [resolver] key not at its default
    (``"none (ideal)"`` if there are none)."""
    rs = base["resolver"]
    got = [
        f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
        for k, v in rs.items()
        if k not in _NOT_ERRORS and v != FIELDS["resolver"][k].default
    ]
    return ", ".join(got) if got else "none (ideal)"


def accuracy_figures(base, loop, plan, res):
    keys = sorted(k for k in res if k[0] == "acc")
    peaks, h1s, h2s, curves = [], [], [], []
    for k in keys:
        th, e = accuracy_error(res[k], loop, plan.turn_s)
        h1, h2 = harmonics(th, e)
        peaks.append(float(np.max(np.abs(e))) * ARCMIN_PER_RAD)
        h1s.append(h1 * ARCMIN_PER_RAD)
        h2s.append(h2 * ARCMIN_PER_RAD)
        curves.append((th, e * ARCMIN_PER_RAD))
    rpm = 60.0 / plan.turn_s
    errs = resolver_errors(base)
    cond = _conditions(
        base,
        len(keys),
        f"one mechanical turn at {rpm:g} rpm after {loop.settle_s * 1e3:.3g} ms of settling, "
        f"peak |P_RD - theta| (electrical arcmin){_instant(loop)}; resolver errors: {errs}",
    )
    n = len(keys)
    meaningful = math.log2(360 * 60 / (2 * max(peaks))) if max(peaks) > 0 else None
    bits = f"; about {meaningful:.1f} meaningful bits of angle" if meaningful else ""
    return {
        "accuracy_arcmin": _entry(float(np.mean(peaks)), cond + _spread(peaks) + bits),
        "accuracy_h1_arcmin": _entry(
            float(np.mean(h1s)),
            f"1st electrical harmonic of the same error{_spread(h1s)}; {n} run(s)",
        ),
        "accuracy_h2_arcmin": _entry(
            float(np.mean(h2s)),
            f"2nd electrical harmonic of the same error{_spread(h2s)}; {n} run(s)",
        ),
    }, curves


# --------------------------------------------------------------------------------------
# Ka (type II), or the jerk error constant (type III), under a ramp
# --------------------------------------------------------------------------------------


MIN_WINDOW_S = 0.005


def closed_form_lag(loop, a_e, n):
    """Lag ``theta - P_RD`` [rad] of the implemented loop over ``n`` ISRs after an
    acceleration step ``a_e`` from rest (closed form: ``H(z)`` on the sampled ramp)."""
    t = np.arange(n) / loop.isr_hz
    theta = 0.5 * a_e * t * t
    return theta - lfilter(*loop._z(), theta)


def ramp_acceleration(loop):
    """The electrical acceleration [rad/s^2] whose lag peaks at ``loop.lag_rad`` (closed
    form; for a well-damped type-II loop that is the steady lag, ``a = K_I lag``)."""
    n = int(2 * loop.settle_s * loop.isr_hz) + 16
    return loop.lag_rad / float(np.max(closed_form_lag(loop, 1.0, n)))


def ramp_plan(loop, plan):
    """(electrical acceleration [rad/s^2], duration [s]) of the Ka ramp: settling, then the
    averaging window; window and acceleration cut where the speed would come near the
    velocity limit (SPEED_MARGIN of it)."""
    a_e = ramp_acceleration(loop)
    window = plan.window_s
    v_max = SPEED_MARGIN * loop.vel_limit_rps * 2 * math.pi
    if a_e * (loop.settle_s + window) > v_max:
        window = max(min(plan.window_s, MIN_WINDOW_S), v_max / a_e - loop.settle_s)
        a_e = min(a_e, v_max / (loop.settle_s + window))
    return a_e, STEP_START_S + loop.settle_s + window


def ramp_motion(loop, a_e, top_rps=None):
    """A ramp from rest at electrical acceleration ``a_e`` from STEP_START_S (to ``top_rps``
    electrical, held, or without end)."""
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
    a_e, dur = ramp_plan(loop, plan)
    motion = ramp_motion(loop, a_e)
    args = (base, motion, dur)
    return [(("ka", s), "motion", (*args, s, True, ("pres",))) for s in _seeds(base, plan)]


def measurement_error(r, loop):
    """Largest error of the firmware's measured angle P_RES against the true electrical
    angle over a run [rad] (ADC quantisation, angle method, resolver errors, noise)."""
    pres = r["pres"].astype(np.float64) * (2 * math.pi / 2**32)
    return float(np.max(np.abs(_wrap(pres - loop.angle(r)))))


def ka_figures(base, loop, plan, res):
    """``ka_per_s2``, ``jerk_per_s3``, ``max_accel_rps2_5deg``; and the lag curves."""
    a_e, dur = ramp_plan(loop, plan)
    keys = sorted(k for k in res if k[0] == "ka")
    # Derived error of a lag measurement: the output P_RD = H (theta + q) moves by at most
    # l1(h) times the largest error q of the measured angle P_RES over the run.
    q = max(measurement_error(res[k], loop) for k in keys)
    delta = loop.impulse_l1() * q
    kas, jerks, peaks, residuals, curves = [], [], [], [], []
    for k in keys:
        r = res[k]
        t = r["t"]
        lag = _wrap(loop.angle(r) - loop.pole_pairs * r["p_est"])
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
    n = len(keys)
    a_rps2 = a_e / (2 * math.pi)
    ramp = (
        f"ramp from rest at {a_rps2:.4g} rps^2 (electrical) for {(dur - STEP_START_S) * 1e3:.3g} "
        f"ms, lag averaged after {loop.settle_s * 1e3:.3g} ms{_instant(loop)}"
    )
    limit = math.radians(LAG_LIMIT_DEG)
    if not loop.type3:
        ka = float(np.mean([x for x in kas if x is not None])) if any(kas) else None
        lag_ss = float(np.mean(residuals))
        rel = delta / lag_ss if lag_ss > 0 else math.inf
        ka_fig = _entry(
            ka,
            _conditions(
                base,
                n,
                f"{ramp}: a / steady lag {math.degrees(lag_ss):.4g} deg; +-{rel * 100:.2g} % "
                f"(derived: l1 norm of the loop's impulse response x the largest error of the "
                f"measured angle P_RES = {delta * ARCMIN_PER_RAD:.3g} arcmin); implied by the "
                "gains: K_I = "
                f"{loop.ki:.6g} 1/s^2 (quantised)",
            )
            + _spread(kas, ".6g"),
            bound_rel=rel,
            implied=loop.ki,
        )
        jerk = _entry(
            None, "type II: the lag under constant jerk grows without bound (no jerk constant)"
        )
        overshoot = max(peaks) / lag_ss - 1.0 if lag_ss > 0 else 0.0
        a5 = ka * limit / (2 * math.pi) if ka else None
        over = (
            f"; the transient peak lag exceeds the steady one by {overshoot * 100:.2g} %"
            if overshoot > 0.01
            else ""
        )
        accel = _entry(a5, f"Ka x 5 deg (steady lag 5 deg, electrical rps^2){over}")
    else:
        span = loop.settle_s
        js = [x for x in jerks if x is not None]
        kj = float(np.mean(js)) if js else None
        integral = a_e / kj if kj else math.inf
        rel = delta * span / integral
        ka_fig = _entry(
            None,
            _conditions(
                base,
                n,
                f"type III (observer with K_IIRD = {loop.kii:.4g} 1/s^3): the lag under constant "
                f"acceleration decays to zero ({ramp}: residual mean lag "
                f"{np.mean(residuals) * ARCMIN_PER_RAD:.3g} arcmin, within the derived +-"
                f"{delta * ARCMIN_PER_RAD:.3g} arcmin), so Ka is "
                "unbounded; see the jerk error constant",
            ),
        )
        jerk = _entry(
            kj,
            f"a / integral of the lag over the first {loop.settle_s * 1e3:.3g} ms of a ramp from "
            f"rest at {a_rps2:.4g} rps^2 (electrical); +-{rel * 100:.2g} % "
            f"(derived bound); implied by the gains: K_IIRD = {loop.kii:.6g} 1/s^3"
            + _spread(jerks, ".6g"),
            bound_rel=rel,
            implied=loop.kii,
        )
        pk = float(np.mean(peaks))
        a5 = a_e * limit / pk / (2 * math.pi) if pk > 0 else None
        accel = _entry(
            a5,
            f"type III: the acceleration step from rest whose transient peak lag is 5 deg "
            f"(peak {math.degrees(pk):.3g} deg at {a_rps2:.4g} rps^2, scaled: the loop is "
            "linear), electrical rps^2",
        )
    return {"ka_per_s2": ka_fig, "jerk_per_s3": jerk, "max_accel_rps2_5deg": accel}, (
        curves,
        a_e,
    )


# --------------------------------------------------------------------------------------
# Maximum tracking rate: bisection
# --------------------------------------------------------------------------------------


def rate_trial(base, loop, plan, rps):
    """The job of one trial: ramp to ``rps`` (electrical) at :func:`ramp_acceleration`,
    hold ``plan.hold_s``."""
    a_e = ramp_acceleration(loop)
    dur = STEP_START_S + rps * 2 * math.pi / a_e + loop.settle_s + plan.hold_s
    return (("rate", rps), "motion", (base, ramp_motion(loop, a_e, rps), dur, None, False))


def rate_jobs(base, loop, plan):
    return [rate_trial(base, loop, plan, loop.isr_hz / 2)]


def bisect_rate(base, loop, plan, first, processes=None):
    """Bisect (n-section, one trial per core and round) the highest speed whose trial ends
    with no fault flag; ``first``: the trial at the aliasing limit isr_hz / 2.  Returns
    (highest passing rps, the lowest failing trial's rps and result, trials)."""
    trials = {loop.isr_hz / 2: first}
    lo, hi = 0.0, loop.isr_hz / 2
    if first["faults"] == 0:
        return hi, None, None, trials
    k = max(1, processes or cores())
    while hi - lo > plan.rate_tol * loop.isr_hz / 2:
        pts = [lo + (hi - lo) * (i + 1) / (k + 1) for i in range(k)]
        res = run_batch([rate_trial(base, loop, plan, p) for p in pts], processes)
        for p in pts:
            trials[p] = res[("rate", p)]
        ok = [p for p in pts if trials[p]["faults"] == 0]
        bad = [p for p in pts if trials[p]["faults"] != 0]
        if bad:
            hi = min(bad)
        lo = max([p for p in ok if p < hi], default=lo)
    return lo, hi, trials[hi], trials


def rate_figure(base, loop, plan, lo, hi, fail, trials):
    a_rps2 = ramp_acceleration(loop) / (2 * math.pi)
    v_lim = loop.vel_limit_rps
    alias = loop.isr_hz / 2
    fw = base["firmware"]
    how = (
        f"the highest speed (electrical rps) held for {plan.hold_s * 1e3:g} ms after a ramp from "
        f"rest at {a_rps2:.4g} rps^2 (peak lag {math.degrees(loop.lag_rad):.3g} deg) with no "
        "fault flag; "
        f"bisection to {plan.rate_tol * alias:.3g} rps"
    )
    if fail is None:
        why = f"held at the aliasing limit isr_hz / 2 = {alias:g} rps (the bisection's top)"
    else:
        flags = [name for bit, name in FAULT_NAMES.items() if fail["faults"] & bit]
        lim = fw["tracking_fault_deg"]
        if fail["sat_vel"] > 0:
            binds = (
                f"the velocity register's clamp binds: VEL_LIMIT = 2^46 (Q16) = a quarter "
                f"electrical turn per ISR = isr_hz / 4 = {v_lim:g} rps; above it V_O cannot "
                f"follow, the error grows past firmware.tracking_fault_deg = {lim:g} deg"
            )
        elif "tracking" in flags:
            binds = (
                f"the error detector binds: the tracking error exceeded "
                f"firmware.tracking_fault_deg = {lim:g} deg (below the "
                f"velocity clamp at {v_lim:g} rps)"
            )
        else:
            binds = f"the amplitude monitor binds ({', '.join(flags)})"
        clamps = f"{fail['sat_vel']} velocity clamps"
        why = f"at {hi:.5g} rps: faults {', '.join(flags)}, {clamps}; {binds}"
    return {
        "max_tracking_rps": _entry(
            lo,
            _conditions(
                base,
                len(trials),
                f"{how}; {why}; limits: velocity clamp isr_hz / 4 = {v_lim:g} rps, aliasing and "
                f"the error detector's +-180 deg isr_hz / 2 = {alias:g} rps; the emulated "
                "resolver has no speed voltage",
            ),
            limit_rps=min(v_lim, alias),
        )
    }


# --------------------------------------------------------------------------------------
# Settling after a position step
# --------------------------------------------------------------------------------------


def step_start_s(loop):
    """The step comes after the loop has settled on the angle at rest."""
    return max(STEP_START_S, loop.settle_s)


def step_duration(loop, step_deg):
    """Run length for a step: 3x the closed-form 1-LSB settling of the step, at least
    3 settling times of the slowest pole and 30 ms."""
    n = int(loop.settle_s * loop.isr_hz * 6) + 64
    y = loop.step(n, math.radians(step_deg))
    cf = _settle_index(y, y[-1], LSB16_RAD) / loop.isr_hz
    return step_start_s(loop) + max(0.03, 3 * cf, 3 * loop.settle_s)


def settling_jobs(base, loop, plan):
    jobs = []
    t0 = step_start_s(loop)
    for deg in (LARGE_STEP_DEG, SMALL_STEP_DEG):
        motion = {"kind": "step", "amplitude_deg": deg / loop.pole_pairs, "start_s": t0}
        dur = step_duration(loop, deg)
        jobs += [(("step", deg, s), "motion", (base, motion, dur, s)) for s in _seeds(base, plan)]
    return jobs


def _settle_index(y, y_final, band):
    """Index of the first sample after which ``|y - y_final| <= band`` for good (0 if never
    outside)."""
    out = np.flatnonzero(np.abs(y - y_final) > band)
    return 0 if out.size == 0 else int(out[-1]) + 1


def settle_times(t, y, start_s, bands):
    """Settling times [s] of ``y`` after a step at ``start_s`` (counted from the first sample
    at or after it) into each of ``bands`` around the settled value (the mean of the last
    10 %); None for a band the last 10 % itself leaves (noise larger than the band).
    Returns (times, settled value, index of the first sample of the step)."""
    k0 = int(np.searchsorted(t, start_s))
    tail = y[-max(1, y.size // 10) :]
    y_f = float(np.mean(tail))
    out = []
    for band in bands:
        if np.any(np.abs(tail - y_f) > band):
            out.append(None)
            continue
        k = _settle_index(y[k0:], y_f, band)
        out.append(float(t[k0 + k] - t[k0]))
    return out, y_f, k0


BANDS = (LSB16_RAD, math.radians(BAND_DEG))
BAND_KEYS = ("1_lsb16", "0.1_deg")


def _ms(x):
    return None if x is None else x * 1e3


def settling_figures(base, loop, plan, res):
    """``settling_179_ms`` and ``settling_1deg_ms`` (each {"1_lsb16", "0.1_deg"} [ms]),
    with the closed-form times of the implemented loop; and the curves."""
    figs, curves = {}, {}
    t0 = step_start_s(loop)
    for deg, key in ((LARGE_STEP_DEG, "settling_179_ms"), (SMALL_STEP_DEG, "settling_1deg_ms")):
        runs = sorted(k for k in res if k[:2] == ("step", deg))
        meas, cfs = [], []
        for k in runs:
            r = res[k]
            y = loop.pole_pairs * r["p_est"]
            times, y_f, k0 = settle_times(r["t"], y, t0, BANDS)
            y0 = float(y[k0 - 1])
            cf = y0 + loop.step(y.size - k0, y_f - y0)
            cf_times, _, _ = settle_times(r["t"][k0:], cf, t0, BANDS)
            meas.append(times)
            cfs.append(cf_times)
            curves.setdefault(deg, (r["t"], y, np.concatenate([np.full(k0, y0), cf]), y_f))
        value = {}
        for i, name in enumerate(BAND_KEYS):
            got = [m[i] for m in meas]
            value[name] = None if None in got else _ms(float(np.mean(got)))
        cf0 = {name: _ms(cfs[0][i]) for i, name in enumerate(BAND_KEYS)}
        if base["firmware"]["error"] == "atan2":
            linear = "the atan2 detector is linear over +-180 deg, so the closed form applies"
        else:
            dev = 1.0 - math.sin(math.radians(deg)) / math.radians(deg)
            linear = (
                f"the cross-product detector's sin(e) falls {dev * 100:.2g} % short of e at "
                f"{deg:g} deg" + (": not linear at this size" if dev > 0.01 else "")
            )
        cf_txt = ", ".join(f"{v:.4g}" if v is not None else "-" for v in cf0.values())
        noisy = (
            "; None: the output's noise at rest exceeds that band" if None in value.values() else ""
        )
        figs[key] = _entry(
            value,
            _conditions(
                base,
                len(runs),
                f"position step of {deg:g} deg (electrical) at rest at {t0 * 1e3:.3g} ms, "
                f"counted from the first sample after it, into 1 LSB of 16 bits "
                f"({LSB16_RAD * ARCMIN_PER_RAD:.3g} arcmin) and into {BAND_DEG:g} deg of the "
                f"settled output; closed form (implemented loop, quantised gains, the same step): "
                f"{cf_txt} ms ({linear}){noisy}",
            )
            + _spread([m[0] for m in meas]),
            closed_form=cf0,
        )
    return figs, curves


# --------------------------------------------------------------------------------------
# Bandwidth and peaking by sine dwell
# --------------------------------------------------------------------------------------


def analytic_bandwidth(loop):
    """-3 dB frequency [Hz] and peaking [dB] of the implemented loop (quantised gains)."""
    f = np.geomspace(0.1, 0.499 * loop.isr_hz, 8000)
    h = tracking_response(f, loop.kp, loop.ki, loop.kii, loop.isr_hz)
    return fr.minus_3db_hz(f, h), float(np.max(fr.db(h)))


def bode_freqs(loop, plan):
    f3, _ = analytic_bandwidth(loop)
    f3 = f3 or 0.2 * loop.isr_hz  # (a loop that never falls to -3 dB below Nyquist)
    return np.geomspace(f3 / 5.0, min(2.5 * f3, 0.45 * loop.isr_hz), plan.bode_points)


def bandwidth_jobs(base, loop, plan):
    return [(("bode", float(f)), "dwell", (base, float(f))) for f in bode_freqs(loop, plan)]


def bandwidth_figures(base, loop, plan, res):
    f = np.array(sorted(k[1] for k in res if k[0] == "bode"))
    h = np.array([res[("bode", x)] for x in f])
    f3 = fr.minus_3db_hz(f, h)
    peak = float(np.max(fr.db(h)))
    f3a, peak_a = analytic_bandwidth(loop)
    amp = fr.DEFAULT_AMPLITUDE["sensor-position"]
    how = (
        f"sine dwell of {amp:g} deg mechanical at {f.size} frequencies {f[0]:.4g}..{f[-1]:.4g} Hz "
        f"(log spaced), P_RD / theta fitted over whole periods (bode --response sensor-position)"
    )
    f3_txt = "; the measured response does not fall to -3 dB in the range" if f3 is None else ""
    return {
        "bandwidth_hz": _entry(
            f3,
            _conditions(
                base,
                f.size,
                f"{how}; analytic (implemented loop, quantised gains): {f3a:.4g} Hz{f3_txt}"
                if f3a is not None
                else f"{how}{f3_txt}",
            ),
            analytic=f3a,
        ),
        "peaking_db": _entry(
            peak,
            f"largest |P_RD / theta| at the same dwells; analytic {peak_a:.3g} dB",
            analytic=peak_a,
        ),
    }, (f, h)


# --------------------------------------------------------------------------------------
# Velocity noise
# --------------------------------------------------------------------------------------

NOISE_SPEEDS = (("standstill", 0.0), ("1000_rpm", NOISE_SPEED_RPM))


def noise_jobs(base, loop, plan):
    dur = loop.settle_s + plan.window_s
    return [
        (("vnoise", name, s), "motion", (base, {"kind": "constant", "speed_rpm": rpm}, dur, s))
        for name, rpm in NOISE_SPEEDS
        for s in _seeds(base, plan)
    ]


def noise_figures(base, loop, plan, res):
    value, spreads, n = {}, [], 0
    for name, rpm in NOISE_SPEEDS:
        vals = []
        for k in sorted(k for k in res if k[:2] == ("vnoise", name)):
            r = res[k]
            m = r["t"] >= loop.settle_s
            omega = r["omega"][m] + r["alpha"][m] * loop.sample_delay_s
            d = (r["v_est"][m] - omega) * 30.0 / math.pi
            vals.append(float(np.sqrt(np.mean(d * d))))
        n += len(vals)
        value[name] = float(np.mean(vals))
        spreads.append(f"{rpm:g} rpm{_spread(vals)}" if len(vals) > 1 else "")
    spread = "; ".join(s for s in spreads if s)
    return {
        "velocity_noise_rpm_rms": _entry(
            value,
            _conditions(
                base,
                n,
                f"rms of V_O - omega [rpm, mechanical] over {plan.window_s * 1e3:g} ms after "
                f"{loop.settle_s * 1e3:.3g} ms, at standstill and at {NOISE_SPEED_RPM:g} rpm"
                + (f"; {spread}" if spread else "")
                + (
                    "; noise-free: the figure is the ADC quantisation's"
                    if base["resolver"]["noise_v_rms"] == 0
                    else ""
                ),
            ),
        )
    }


# --------------------------------------------------------------------------------------
# The whole sheet
# --------------------------------------------------------------------------------------

#: The figures, in the order of the table: (key, parameter, unit).
ROWS = (
    ("resolution_bits", "Resolution, angle output", "bits"),
    ("velocity_lsb_rpm", "Velocity LSB", "rpm"),
    ("accuracy_arcmin", "Accuracy (peak error, one slow turn)", "arcmin"),
    ("accuracy_h1_arcmin", "- its 1st electrical harmonic", "arcmin"),
    ("accuracy_h2_arcmin", "- its 2nd electrical harmonic", "arcmin"),
    ("ka_per_s2", "Acceleration error constant Ka", "1/s^2"),
    ("jerk_per_s3", "Jerk error constant", "1/s^3"),
    ("max_accel_rps2_5deg", "Max acceleration for 5 deg lag", "rps^2"),
    ("max_tracking_rps", "Max tracking rate", "rps"),
    ("settling_179_ms", "Settling, 179 deg step (1 LSB16 / 0.1 deg)", "ms"),
    ("settling_1deg_ms", "Settling, 1 deg step (1 LSB16 / 0.1 deg)", "ms"),
    ("bandwidth_hz", "-3 dB bandwidth", "Hz"),
    ("peaking_db", "Peaking", "dB"),
    ("velocity_noise_rpm_rms", "Velocity noise (standstill / 1000 rpm)", "rpm rms"),
)
KEYS = tuple(r[0] for r in ROWS)

_MEASUREMENTS = (
    (accuracy_jobs, accuracy_figures, "accuracy"),
    (ka_jobs, ka_figures, "ramp"),
    (settling_jobs, settling_figures, "steps"),
    (bandwidth_jobs, bandwidth_figures, "bode"),
    (noise_jobs, noise_figures, None),
)


@dataclass
class Sheet:
    """One measured column: ``figures`` (KEYS, each {"value", "conditions", ...}), the
    loop, the curves behind the figures (``data``) and the number of runs."""

    figures: dict
    loop: Loop
    data: dict
    runs: int


DEFAULT_PLAN = Plan()


def measure(base, plan=DEFAULT_PLAN, processes=None):
    """Every figure of a converter scenario (:func:`converter_scenario`); a :class:`Sheet`."""
    loop = loop_of(base)
    jobs = rate_jobs(base, loop, plan)
    for make, _, _ in _MEASUREMENTS:
        jobs += make(base, loop, plan)
    res = run_batch(jobs, processes)
    figs = resolution(base)
    data = {}
    for _, finish, name in _MEASUREMENTS:
        out = finish(base, loop, plan, res)
        if isinstance(out, tuple):
            out, data[name] = out
        figs.update(out)
    lo, hi, fail, trials = bisect_rate(base, loop, plan, res[("rate", loop.isr_hz / 2)], processes)
    figs.update(rate_figure(base, loop, plan, lo, hi, fail, trials))
    data["rate"] = trials
    runs = len(jobs) + len(trials) - 1
    return Sheet({k: figs[k] for k in KEYS}, loop, data, runs)


def matched_scenario(base, bits):
    """``base`` with the traditional RDC tuned to the AD2S1210's loop at ``bits``: ``K_I = Ka``
    and ``K_P = Ka t1`` make ``(K_P s + K_I) / s^2 = Ka (1 + s t1) / s^2``; the lag pole
    ``1 / t2`` has no counterpart in a PI + integrator (and the observer's K_IIRD would make
    it type III, another shape)."""
    from rdc.analysis.ad2s1210 import TABLE_29

    t1, _, ka = TABLE_29[bits]
    s = {k: dict(v) for k, v in base.items()}
    s["firmware"].update(rdc="traditional", kp=ka * t1, ki=ka, kii=None)
    try:
        return scn.loads(scn.dumps(s))
    except scn.ScenarioError as e:
        raise scn.ScenarioError(
            "--match",
            "ad2s1210",
            "a loop this firmware can realise",
            f"cannot tune the traditional RDC to the AD2S1210's {bits}-bit loop (K_P = "
            f"{ka * t1:g} 1/s, K_I = {ka:g} 1/s^2) at run.isr_hz = {base['run']['isr_hz']:g}: {e}",
        ) from None
