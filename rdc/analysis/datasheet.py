"""The software RDC measured the way a hardware RDC data sheet states its specifications.

Every figure is measured on the firmware the scenario configures (RDC mode, gains, angle
method, ADC bits, resolver errors, noise) under prescribed motion (a resolver simulator: the
control loop is off, so the observer has no current feed-forward and is the pure tracking
loop, third order with ``K_IIRD``).  Angles, rates and accelerations are those of the
resolver signal, electrical (the converter's own units, as hardware data sheets state them;
mechanical = electrical / pole pairs), speeds in rpm mechanical.  Each measurement is a few
independent runs (``rdc.sim.pool.run_jobs`` spreads them over the cores; one module per family:
``ds_accuracy``, ``ds_ka``, ``ds_rate``, ``ds_steps``, ``ds_bandwidth``, ``ds_noise``, on
the shared pieces of ``ds_common``):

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

from dataclasses import dataclass

from rdc import scenario as scn
from rdc.analysis.ad2s1210 import TABLE_29
from rdc.analysis.ds_accuracy import accuracy_figures, accuracy_jobs, resolution
from rdc.analysis.ds_bandwidth import bandwidth_figures, bandwidth_jobs
from rdc.analysis.ds_common import Loop, Plan, loop_of, run_batch
from rdc.analysis.ds_ka import ka_figures, ka_jobs
from rdc.analysis.ds_noise import noise_figures, noise_jobs
from rdc.analysis.ds_rate import bisect_rate, rate_figure, rate_jobs
from rdc.analysis.ds_steps import settling_figures, settling_jobs
from rdc.scenario.rules import EFFECTS
from rdc.scenario.schema import FIELDS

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
    """Every figure of a converter scenario (:func:`converter_scenario`); a :class:`Sheet`.

    Parameters
    ----------
    base : dict
        The converter scenario (:func:`converter_scenario`).
    plan : rdc.analysis.ds_common.Plan
        The measurement plan (lengths, seeds, tolerances).
    processes : int, optional
        Worker processes (default: one per core).
    """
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
    it type III, another shape).

    Parameters
    ----------
    base : dict
        The converter scenario.
    bits : {10, 12, 14, 16}
        The AD2S1210's resolution setting [bit].
    """
    t1, _, ka = TABLE_29[bits]
    fw = dict(rdc="traditional", kp=ka * t1, ki=ka, kii=None)
    # the observer's own settings back at their defaults: the traditional loop does not
    # read them (the inert-settings rule, rdc.scenario.rules.EFFECTS, refuses them set)
    for e in EFFECTS:
        if "firmware.rdc" in e.by:
            key = e.key.split(".")[1]
            fw[key] = FIELDS["firmware"][key].default
    try:
        return scn.derive(base, {"firmware": fw})
    except scn.ScenarioError as e:
        raise scn.ScenarioError(
            "--match",
            "ad2s1210",
            "a loop this firmware can realise",
            f"cannot tune the traditional RDC to the AD2S1210's {bits}-bit loop (K_P = "
            f"{ka * t1:g} 1/s, K_I = {ka:g} 1/s^2) at run.isr_hz = {base['run']['isr_hz']:g}: {e}",
        ) from None
