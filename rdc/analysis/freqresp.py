"""Frequency responses measured through the emulator: the sine dwell.

The margins and the -3 dB point of a measured response are in
:mod:`rdc.analysis.margins`, the analytic loops in :mod:`rdc.analysis.loop_models`, the
velocity-gain tuning in :mod:`rdc.analysis.tuning`.

Estimator: for each frequency ``f`` one closed-loop (or dynamometer) run with a
sine excitation at ``f``; after a settling time the input and output traces
are fitted by least squares with ``c + a sin(2 pi f t) + b cos(2 pi f t)`` over
a whole number of periods; the response is the ratio of the fitted phasors
(``b + j a`` each, so phase is referred to the same sine).  Both signals are
sampled at the same instants (the first ADC sample of each ISR), so the ratio
carries no artificial sample delay.

Responses (name: output / input, excitation):

* ``sensor-position``: ``p_est / theta``, prescribed sine motion (dynamometer).
* ``sensor-velocity``: ``v_est / omega``, prescribed sine motion.
* ``velocity-closed``: ``omega / v_cmd``, sine velocity command, closed loop.
* ``velocity-open``: the open velocity loop ``L``.  Measured in closed loop as
  ``L = T_v / (1 - T_v)`` with ``T_v = v_est / v_cmd`` (exact for a single
  loop that the command enters at the summing junction ``v_cmd - v_est``).
* ``stiffness``: ``td / omega`` (dynamic stiffness [Nm s/rad]), sine load torque,
  closed loop; the second column ``td_est / td``.
* ``velocity-estimate``: ``v_est / omega`` in closed loop under a sine velocity
  command: the lag of the velocity feedback in operation, where the observer has
  its current feed-forward (under prescribed motion it has none).
"""

import math

import numpy as np

from rdc import scenario as scn
from rdc.analysis.signals import fit_phasor
from rdc.config import MIN_MOTION_CODES, RELIABLE, rad_s_to_rpm
from rdc.sil.loop import simulate
from rdc.sim.driver import build

RESPONSES = (
    "sensor-position",
    "sensor-velocity",
    "velocity-closed",
    "velocity-open",
    "stiffness",
    "velocity-estimate",
)


def _dwell_times(f, settle_s):
    """Settling time and fit window for frequency f: at least 4 periods and 50 ms of fit
    (the fit averages the angle-quantisation noise of the velocity estimate)."""
    period = 1.0 / f
    n_fit = max(4, math.ceil(0.05 / period))
    settle = max(settle_s, 2 * period)
    return settle, n_fit * period


def _overrides_for(response, f, amp):
    if response in ("sensor-position", "sensor-velocity"):
        return [
            ("motion", "kind", "sine"),
            ("motion", "amplitude_deg", amp),
            ("motion", "frequency_hz", f),
        ]
    if response in ("velocity-closed", "velocity-open", "velocity-estimate"):
        return [
            ("command", "kind", "velocity_sine"),
            ("command", "amplitude_rpm", amp),
            ("command", "frequency_hz", f),
            ("command", "start_s", 0.0),
        ]
    return [
        ("command", "kind", "none"),
        ("disturbance", "kind", "sine"),
        ("disturbance", "amplitude_nm", amp),
        ("disturbance", "frequency_hz", f),
        ("disturbance", "start_s", 0.0),
    ]


DEFAULT_AMPLITUDE = {
    "sensor-position": 2.0,
    "sensor-velocity": 2.0,
    "velocity-closed": 50.0,
    "velocity-open": 50.0,
    "stiffness": 0.05,
    "velocity-estimate": 50.0,
}


def _dwell(base, response, f, amp, settle_s, firmware=None):
    """One sine dwell at ``f``: (response, td_est/td or None, rotor motion in ADC codes).
    ``firmware``: a C ISR (``rdc.sil``) in place of the model."""
    settle, window = _dwell_times(f, settle_s)
    changes = {}
    for sec, key, val in _overrides_for(response, f, amp):
        changes.setdefault(sec, {})[key] = val
    changes.setdefault("run", {}).update(duration_s=settle + window, decimate=1)
    s = scn.derive(base, changes)
    tr = simulate(build(s), record_regs=False, firmware=firmware).trace
    need = NEEDS_ESTIMATES.get(response)
    if firmware is not None and need is not None and need not in tr:
        raise scn.ScenarioError(
            "--response",
            response,
            "velocity-closed or stiffness: this firmware reports no estimates (has_estimates)",
        )
    m = tr["t"] >= tr["t"][-1] - window + 0.5 / s["run"]["isr_hz"]
    t = tr["t"][m]

    def ph(name):
        return fit_phasor(t, tr[name][m], f)

    # The rotor's oscillation in ADC codes of the demodulated signal: below a few codes
    # the firmware sees a quantised angle and the fit measures the quantiser.
    pp = s["resolver"]["pole_pairs"]
    amp_codes = (
        s["resolver"]["excitation_v"]
        * s["resolver"]["ratio"]
        / s["adc"]["full_scale_v"]
        * 2 ** (s["adc"]["bits"] - 1)
    )
    codes = abs(ph("theta")) * pp * amp_codes
    if response == "sensor-position":
        return ph("p_est") / ph("theta"), None, codes
    if response in ("sensor-velocity", "velocity-estimate"):
        return ph("v_est") / ph("omega"), None, codes
    if response == "velocity-closed":
        return ph("omega") / ph("v_cmd"), None, codes
    if response == "velocity-open":
        tv = ph("v_est") / ph("v_cmd")
        return tv / (1.0 - tv), None, codes
    td = ph("td")
    return td / ph("omega"), (ph("td_est") / td if "td_est" in tr else None), codes


# The estimate a response reads (a C firmware reports it only with has_estimates).
NEEDS_ESTIMATES = {
    "sensor-position": "p_est",
    "sensor-velocity": "v_est",
    "velocity-open": "v_est",
    "velocity-estimate": "v_est",
}


def measure(
    sc,
    response,
    freqs,
    amplitude=None,
    settle_s=0.02,
    progress=None,
    check=False,
    firmware=None,
):
    """Sine-dwell frequency response of ``response`` at ``freqs`` [Hz] through the emulator.

    Parameters
    ----------
    sc : dict
        Resolved scenario (the base; the excitation keys are overridden).
    response : str
        One of RESPONSES.
    freqs : array of float > 0
        [Hz]
    amplitude : float or None
        Excitation amplitude: [deg] mechanical (sensor-*), [rpm] (velocity-*),
        [Nm] (stiffness); defaults in DEFAULT_AMPLITUDE.
    settle_s : float >= 0
        Minimum settling time before the fit window [s].
    progress : callable, optional
        ``progress(done, total)``, called as frequencies are measured.
    check : bool
        Measure every point again at half the excitation and report ``rel_err``
        (relative change of the response) and ``reliable`` (``rel_err <= RELIABLE``).
    firmware : rdc.sil.build.FirmwareC or None
        A C ISR measured in place of the model (stiffness then has no ``h2``).

    Returns
    -------
    dict with ``f`` [Hz], ``h`` (complex response), for stiffness ``h2``
    (td_est / td), and with ``check`` ``rel_err`` and ``reliable``.
    """
    if response not in RESPONSES:
        raise scn.ScenarioError("--response", response, f"one of {', '.join(RESPONSES)}")
    amp = DEFAULT_AMPLITUDE[response] if amplitude is None else amplitude
    if amplitude is None and response == "stiffness":
        # The load torque must move the rotor by more than the angle resolution at high
        # frequency (0.01 rad of T_D / (J w^2)), but not saturate the current at low
        # frequency (a quarter of the firmware's limit in torque).
        pl = sc["plant"]
        j = pl["inertia_kgm2"] + pl["load_inertia_kgm2"]
        t_max = 0.25 * pl["kt_nm_per_a"] * sc["firmware"]["current_limit_a"]
        amps = [min(t_max, max(amp, 0.01 * j * (2 * math.pi * f) ** 2)) for f in freqs]
    else:
        amps = None
    if amplitude is None and response.startswith("velocity"):
        # Keep the current well inside its limit: |i| <= KVP |S| |v_cmd| with a sensitivity
        # peak |S| <= 2, at most a quarter of the limit, so the loop stays linear.
        fw = sc["firmware"]
        lim_rad_s = 0.5 * fw["current_limit_a"] / (1.5 * fw["velocity_kvp"])
        amp = min(amp, rad_s_to_rpm(lim_rad_s))
    base = {k: dict(v) for k, v in sc.items()}
    if response.startswith("sensor"):
        base.setdefault(
            "motion", {"kind": "sine", "speed_rpm": 0.0, "amplitude_deg": 0.0, "frequency_hz": 0.0}
        )
    else:
        base.pop("motion", None)
    hs, h2s, rels, motion = [], [], [], []
    for i, f in enumerate(freqs):
        a_f = amps[i] if amps is not None else amp
        h, h2, codes = _dwell(base, response, float(f), a_f, settle_s, firmware)
        motion.append(codes)
        if check:
            # Repeat at half the excitation: a linear, well-measured point gives the same
            # response; angle quantisation (too little motion) or saturation does not.
            h_half, h2_half, _ = _dwell(base, response, float(f), 0.5 * a_f, settle_s, firmware)
            rel = abs(h - h_half) / max(abs(h), 1e-300)
            if h2 is not None:  # stiffness: td_est / td must be reliable too
                rel = max(rel, abs(h2 - h2_half) / max(abs(h2), 1e-300))
            rels.append(float(rel))
        hs.append(h)
        if h2 is not None:
            h2s.append(h2)
        if progress is not None:
            progress(i + 1, len(freqs))
    out = {"f": np.asarray(freqs, float), "h": np.array(hs)}
    if check:
        out["rel_err"] = np.array(rels)
        out["motion_codes"] = np.array(motion)
        out["reliable"] = (out["rel_err"] <= RELIABLE) & (out["motion_codes"] >= MIN_MOTION_CODES)
    if h2s:
        out["h2"] = np.array(h2s)
    return out
