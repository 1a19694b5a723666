"""What ``rdc-emu bode`` and ``rdc-emu tune`` (``rdc.cli.bode``, ``rdc.cli.tune``) measure
with: the analytic overlays, the limits of a measurement and the settings they refuse."""

import math

import numpy as np

from rdc import scenario as scn
from rdc.analysis import freqresp as fr
from rdc.analysis import loop_models as lm
from rdc.scenario.ignored import IGNORED_KEYS, refuse_ignored
from rdc.scenario.schema import FIELDS


def analytic_overlays(sc, response, f, g):
    """(label, h) curves from the quantised gains ``g``, where an analytic form exists.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    response : str
        The measured response (``rdc.analysis.freqresp.RESPONSES``).
    f : ndarray of float > 0
        Frequencies [Hz].
    g : dict
        The compiled firmware's quantised SI gains (``Compiled.gains``).
    """
    isr = sc["run"]["isr_hz"]
    out = []
    if response == "sensor-position":
        kii = g["kii"] if sc["firmware"]["rdc"] == "observer" else 0.0
        name = "equation (1)" if not kii else "third-order observer form"
        h1 = lm.eq1_response(f, g["kp"], g["ki"], kii)
        out.append((f"{name}, continuous (python-control)", h1))
        tau = lm.eq1_delay_s(g["kp"], g["ki"], isr)
        out.append(
            (f"{name} with the timing delay {tau * 1e6:.1f} us", h1 * np.exp(-2j * np.pi * f * tau))
        )
        out.append(
            (
                "as implemented: forward Euler at the ISR rate",
                lm.discrete_tracking_response(f, g["kp"], g["ki"], kii, isr),
            )
        )
    elif response in ("velocity-open", "velocity-closed"):
        loop, closed, tau = lm.velocity_loop_model(sc, f, g)
        out.append(
            (
                f"analytic (rigid plant, current loop, {tau * 1e6:.1f} us delay)",
                loop if response == "velocity-open" else closed,
            )
        )
    elif response in ("sensor-velocity", "velocity-estimate"):
        in_op = response == "velocity-estimate"
        label = (
            "forward difference only (feed-forward carries the current)"
            if in_op and sc["firmware"]["rdc"] == "observer"
            else "implemented tracking loop x forward difference"
        )
        out.append((label, lm.velocity_estimate_model(sc, f, g, in_op)))
    return out


POINTS_MAX = 500
# One dwell (settling + fit window) may last this long: it bounds --from from below.
MAX_DWELL_S = 60.0
# A measurement estimated to take longer is refused without --yes.
TIME_LIMIT_S = 600.0
# Stated cost of a measurement (measured on a 2-core machine for the default scenario,
# 30 points 10..2000 Hz: 0.8-1.0 s for 60 dwells of 144k ISRs in all), rounded up: the loop
# per simulated ISR, and the per-dwell overhead (scenario validation, build, fit).
COST_PER_ISR_S = 1.5e-6
COST_PER_DWELL_S = 0.02
_SETTLE_S = 0.02  # fr.measure's default settling time


def _dwell_s(f):
    return sum(fr._dwell_times(f, _SETTLE_S))


def lowest_from_hz():
    """The lowest frequency whose dwell lasts at most MAX_DWELL_S (bisection: the dwell
    length falls with frequency)."""
    lo, hi = 1e-9, 1e3
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _dwell_s(mid) > MAX_DWELL_S else (lo, mid)
    return hi


def estimate_s(f, isr_hz, repeats=2):
    """Estimated wall time [s] of measuring at frequencies ``f`` (``repeats`` dwells per
    frequency: the check at half the excitation doubles them).

    Parameters
    ----------
    f : ndarray of float > 0
        Frequencies to measure [Hz].
    isr_hz : float > 0
        The ISR rate [Hz].
    repeats : int >= 1
        Dwells per frequency.
    """
    n_isr = sum(round(_dwell_s(float(x)) * isr_hz) for x in f) * repeats
    return n_isr * COST_PER_ISR_S + len(f) * repeats * COST_PER_DWELL_S, n_isr


def check_estimate(f, isr_hz, yes):
    """Refuse (exit 2) before starting a measurement estimated to exceed TIME_LIMIT_S.

    Parameters
    ----------
    f : ndarray of float > 0
        Frequencies to measure [Hz].
    isr_hz : float > 0
        The ISR rate [Hz].
    yes : bool
        True (``--yes``): run however long the estimate.
    """
    t, n_isr = estimate_s(f, isr_hz)
    if t > TIME_LIMIT_S and not yes:
        raise scn.ScenarioError(
            "--from/--points",
            f"{f[0]:g}..{f[-1]:g} Hz, {len(f)} points",
            f"a measurement estimated at most {TIME_LIMIT_S / 60:g} min, or --yes",
            reason=f"the measurement is estimated at {t / 60:.3g} min ({n_isr} simulated ISRs "
            f"at {COST_PER_ISR_S * 1e6:g} us plus {COST_PER_DWELL_S * 1e3:g} ms per dwell), "
            f"above the limit of {TIME_LIMIT_S / 60:g} min: raise --from, lower --points, "
            "or pass --yes to run it anyway",
        )
    return t


# Keys every measurement sets itself (a value given for them would be ignored).
_RUN_IGNORED = IGNORED_KEYS["bode"]
_WHY = "bode and tune set each dwell's length and record every ISR themselves"


# The measurement drives the loop itself: a velocity command or a load torque of the
# scenario would be overridden (command) or mixed into the measured response (disturbance).
_EXCITATION_KEYS = tuple(f.name for sec in ("command", "disturbance") for f in FIELDS[sec].values())


def refuse_ignored_settings(sc, response, command):
    """Refuse (ScenarioError, exit 2) the settings a frequency-response measurement would ignore.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    response : str
        The response to measure: a ``sensor-*`` one prescribes its own sine motion (only
        ``motion.speed_rpm`` is used), the others measure the closed loop (no ``[motion]``).
    command : str
        The command named in the message (``"bode"``, ``"tune"``).
    """
    refuse_ignored(sc, _RUN_IGNORED, command, _WHY)
    refuse_ignored(
        sc,
        _EXCITATION_KEYS,
        command,
        "it applies its own sine excitation; a scenario command or load torque would be "
        "overridden or mixed into the measured response",
    )
    if response.startswith("sensor"):
        refuse_ignored(
            sc,
            ("motion.kind", "motion.amplitude_deg", "motion.frequency_hz"),
            command,
            "it prescribes the sine motion itself; only motion.speed_rpm is used",
        )
    elif "motion" in sc:
        raise scn.ScenarioError(
            "motion",
            "present",
            "no [motion] section",
            reason=f"does not apply to {command} --response {response}: it measures the "
            "closed loop, which a prescribed motion would switch off",
        )
