"""The data sheet's shared pieces: the plan of the measurements, the converter under test
and its loop, one run under prescribed motion, the jobs on the cores, and the wording of
the conditions.  The measurement families are ``ds_accuracy``, ``ds_ka``, ``ds_rate``,
``ds_steps``, ``ds_bandwidth`` and ``ds_noise``; :mod:`rdc.analysis.datasheet` assembles
the sheet."""

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from firmware_model.params import sample_offset, tracking_loop, tracking_poles
from firmware_model.registers import VEL_LIMIT
from rdc import scenario as scn
from rdc.analysis import freqresp as fr
from rdc.config import SETTLE_TAU, TEST_LAG_DEG
from rdc.scenario.ignored import IGNORED_KEYS, refuse_ignored
from rdc.scenario.schema import FIELDS
from rdc.sim.driver import build, simulate
from rdc.sim.pool import run_jobs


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


_IGNORED_RUN = IGNORED_KEYS["datasheet"]

# The datasheet measures a converter, not a noise floor: the SIN/COS amplitude
# (resolver.ratio x resolver.excitation_v) must be at least this many times the noise's rms
# (20 dB).  Below it every trial faults (a maximum tracking rate of 0 rps) and the
# bandwidth's peaking is the noise's.
MIN_SIGNAL_TO_NOISE = 10.0


def converter_scenario(sc):
    """The scenario the measurements start from: ``sc`` without its stimuli.

    Refused (ScenarioError, exit 2) when set: what the datasheet would ignore (the run's
    length and recording, ``[motion]``, ``[command]``, ``[disturbance]``), noise above
    ``MIN_SIGNAL_TO_NOISE``, a wiring fault and a firmware pole-pair count other than the
    resolver's.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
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
    rs = sc["resolver"]
    amplitude = rs["ratio"] * rs["excitation_v"]
    if rs["noise_v_rms"] > amplitude / MIN_SIGNAL_TO_NOISE:
        allowed = (
            f"at most {amplitude / MIN_SIGNAL_TO_NOISE:.6g} V rms for a datasheet (a "
            f"{MIN_SIGNAL_TO_NOISE:g}th of the SIN/COS amplitude resolver.ratio x "
            f"resolver.excitation_v = {amplitude:.6g} V: 20 dB signal to noise)"
        )
        raise scn.ScenarioError(
            "resolver.noise_v_rms",
            rs["noise_v_rms"],
            allowed,
            reason=f"must be {allowed}; more drowns the signal (every measurement would "
            "fault or measure the noise)",
        )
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
        + alpha tau^2 / 2``, exact for the prescribed motions between their corners.

        Parameters
        ----------
        r : rdc.sim.driver.Result
            A run of a prescribed motion.
        """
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
        k = 0 (``H(z)`` of ``params.tracking_loop``, quantised gains; ``P_RD[0] = 0``).

        Parameters
        ----------
        n : int >= 1
            Number of ISRs.
        size : float
            Step height [rad, electrical].
        """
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
    demodulation reference (the correlation weights each sample by the carrier).

    Parameters
    ----------
    base : dict
        The converter scenario.
    compiled : firmware_model.params.Compiled
        Its compiled firmware (sample instants, demodulation reference).
    """
    n = base["adc"]["samples_per_isr"]
    if n == 1:
        return 0.0
    T = 1.0 / base["run"]["isr_hz"]
    t0 = base["adc"]["sample_time_us"] * 1e-6
    offs = np.array([sample_offset(t0, j, n, T) for j in range(n)])
    w = np.mean(np.asarray(compiled.tables[0], np.float64) ** 2, axis=0)
    return float(np.sum(w * offs) / np.sum(w) - offs.min())


def loop_of(base):
    """The :class:`Loop` of a converter scenario (its quantised gains).

    Parameters
    ----------
    base : dict
        The converter scenario.
    """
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


TRACE_KEYS = ("t", "theta", "omega", "alpha", "p_est", "v_est")


def with_motion(base, motion, duration_s, seed=None):
    """``base`` with ``[motion]`` = ``motion`` (a dict of [motion] keys) for ``duration_s``,
    validated as a scenario file would be.

    Parameters
    ----------
    base : dict
        The converter scenario.
    motion : dict
        The ``[motion]`` keys.
    duration_s : float > 0
        Run length [s].
    seed : int, optional
        ``run.seed`` (default: the scenario's).
    """
    run = {"duration_s": duration_s}
    if seed is not None:
        run["seed"] = seed
    # [motion] replaced whole, not updated: drop the base's (if any) first
    rest = {k: v for k, v in base.items() if k != "motion"}
    return scn.derive(rest, {"motion": dict(motion), "run": run})


def run_motion(base, motion, duration_s, seed=None, trace=True, regs=()):
    """Simulate ``base`` under ``motion``; the trace columns TRACE_KEYS (``trace``), the
    registers named in ``regs`` (every ISR) and the final fault flags and clamp counts.

    Parameters
    ----------
    base : dict
        The converter scenario.
    motion : dict
        The ``[motion]`` keys.
    duration_s : float > 0
        Run length [s].
    seed : int, optional
        ``run.seed`` (default: the scenario's).
    trace : bool
        Return the trace columns.
    regs : iterable of str
        Register names recorded at every ISR.
    """
    r = simulate(build(with_motion(base, motion, duration_s, seed)), record_regs=bool(regs))
    st = r.fw_state
    out = {k: int(st[k]) for k in ("faults", "sat_vel", "sat_acc")}
    if trace:
        out.update({k: np.array(r.trace[k]) for k in TRACE_KEYS})
    out.update({k: np.array(r.regs[k]) for k in regs})
    return out


def _dwell(base, f):
    """The sensor-position response at ``f`` [Hz] by one sine dwell (complex)."""
    return complex(fr.measure(base, "sensor-position", [f])["h"][0])


def _job(key, what, args):
    """One job of :func:`run_batch` (in a worker)."""
    return run_motion(*args) if what == "motion" else _dwell(*args)


def run_batch(jobs, processes=None):
    """``{key: result}`` of jobs ``(key, "motion" | "dwell", args)`` on the cores.

    Parameters
    ----------
    jobs : list of tuple
        ``(key, "motion" | "dwell", args)``.
    processes : int, optional
        Worker processes (default: one per core).
    """
    out = {}

    def done(job, result):
        out[job[0]] = result

    run_jobs(_job, jobs, done, processes=processes)
    return out


def seeds_of(base, plan):
    """The seeds of a noise-dependent figure: ``plan.seeds`` from the scenario's, or just the
    scenario's when it has no noise (the runs would be identical).

    Parameters
    ----------
    base : dict
        The converter scenario.
    plan : Plan
        The measurement plan (``plan.seeds``).
    """
    s0 = base["run"]["seed"]
    n = plan.seeds if base["resolver"]["noise_v_rms"] > 0 else 1
    return [(s0 + i) % 2**63 for i in range(n)]


def conditions(base, runs, extra=""):
    """The conditions text of a figure: ``extra``, then the noise, ADC, ISR rate and runs.

    Parameters
    ----------
    base : dict
        The converter scenario.
    runs : int >= 0
        Runs behind the figure.
    extra : str
        What was measured how.
    """
    adc, rs = base["adc"], base["resolver"]
    return (
        f"{extra}; noise {rs['noise_v_rms']:g} V rms, {adc['bits']}-bit ADC, "
        f"{base['run']['isr_hz'] / 1e3:g} kHz ISR; {runs} run{'s' if runs != 1 else ''}"
    )


def instant_note(loop):
    """Where the reference angle is taken, when not at the single ADC sample.

    Parameters
    ----------
    loop : Loop
        The converter's loop.
    """
    if loop.sample_delay_s == 0.0:
        return ""
    return (
        f"; reference: the true angle {loop.sample_delay_s * 1e6:.3g} us after the first ADC "
        "sample (the correlation's centroid)"
    )


def spread_note(values, fmt=".3g"):
    """`` (spread over N seeds lo..hi)`` of the values that are not None, or ``""``
    for fewer than two.

    Parameters
    ----------
    values : sequence of float or None
        Per-seed values [the figure's unit].
    fmt : str
        Format of lo and hi.
    """
    v = [x for x in values if x is not None]
    if len(v) < 2:
        return ""
    return f" (spread over {len(v)} seeds {min(v):{fmt}}..{max(v):{fmt}})"


def entry(value, conditions, **extra):
    """One figure: ``{"value", "conditions", **extra}``.

    Parameters
    ----------
    value : float, dict or None
        The figure [its unit] (None: not measurable, why in ``conditions``).
    conditions : str
        How it was measured.
    **extra
        Further keys (closed form, bounds, analytic values).
    """
    return {"value": value, "conditions": conditions, **extra}
