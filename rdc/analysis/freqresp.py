"""Frequency responses measured through the emulator (sine dwell), analytic overlays,
and stability margins.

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

from firmware_model.params import tracking_response
from rdc import scenario as scn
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


# A point is reliable when measuring it again at half the excitation changes the response
# by at most 25 %: the half-excitation run has twice the relative noise, so the full one
# is then within about 1 dB / 7 deg; beyond that the motion is down at the angle
# quantisation (or the loop is not linear).  Unreliable points are drawn hollow; the
# margins and the tuning use the range up to the first two unreliable points in a row.
RELIABLE = 0.25
# ... and when the rotor's oscillation spans at least this many ADC codes of the
# demodulated signal (below it the firmware sees a quantised, sticking angle, and the
# half-excitation run can agree with the full one for the wrong reason).
MIN_MOTION_CODES = 1.0


def reliable_end(ok):
    """Index one past the reliable range: the first of two consecutive unreliable points
    (a lone outlier is skipped over), or len(ok)."""
    ok = np.asarray(ok, bool)
    for i in range(1, len(ok)):
        if not ok[i] and (i + 1 == len(ok) or not ok[i + 1]):
            return i
    return len(ok)


def fit_phasor(t, y, f):
    """Least-squares phasor of ``y`` at frequency ``f``: complex ``b + j a`` for
    ``y ~ c + a sin(wt) + b cos(wt)`` (so ``A sin(wt + phi)`` gives ``A e^{j phi}``)."""
    w = 2.0 * math.pi * f
    m = np.column_stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)])
    coef, *_ = np.linalg.lstsq(m, y, rcond=None)
    return complex(coef[1], coef[2])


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
    s = {k: dict(v) for k, v in base.items()}
    for sec, key, val in _overrides_for(response, f, amp):
        s[sec][key] = val
    s["run"]["duration_s"] = settle + window
    s["run"]["decimate"] = 1
    s = scn.loads(scn.dumps(s))  # re-validate the derived scenario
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
        amp = min(amp, lim_rad_s * 30.0 / math.pi)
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


def minus_3db_hz(f, h):
    """First frequency where |h| falls below -3 dB (log-linear interpolation), or None."""
    mag = db(h)
    below = np.flatnonzero(mag < -3.0)
    if below.size == 0 or below[0] == 0:
        return None
    i = below[0] - 1
    u = (mag[i] + 3.0) / (mag[i] - mag[i + 1])
    return float(np.exp(np.log(f[i]) + u * (np.log(f[i + 1]) - np.log(f[i]))))


def db(h):
    return 20.0 * np.log10(np.abs(h))


def phase_deg(h):
    return np.degrees(np.unwrap(np.angle(h)))


def margins(f, h, reliable=None):
    """Crossover frequency [Hz], phase margin [deg] and gain margin [dB] of an open loop
    sampled at ``f`` (log-linear interpolation between samples); None where absent.
    With ``reliable`` (mask) only the points before the first two unreliable ones in a row
    are used (``reliable_end``)."""
    if reliable is not None:
        end = reliable_end(reliable)
        f, h = np.asarray(f)[:end], np.asarray(h)[:end]
    mag = db(h)
    ph = phase_deg(h)
    fc = pm = gm = None
    idx = np.flatnonzero((mag[:-1] >= 0) & (mag[1:] < 0))
    if idx.size:
        i = idx[0]
        u = mag[i] / (mag[i] - mag[i + 1])
        lf = np.log(f[i]) + u * (np.log(f[i + 1]) - np.log(f[i]))
        fc = float(np.exp(lf))
        pm = float(180.0 + ph[i] + u * (ph[i + 1] - ph[i]))
    idx = np.flatnonzero((ph[:-1] > -180) & (ph[1:] <= -180))
    if idx.size:
        i = idx[0]
        u = (ph[i] + 180) / (ph[i] - ph[i + 1])
        gm = float(-(mag[i] + u * (mag[i + 1] - mag[i])))
    return fc, pm, gm


def eq1_response(f, kp, ki, kii=0.0):
    """Equation (1) (``kii = 0``) or the observer's third-order form at ``f`` [Hz],
    built with python-control from the (quantised) gains."""
    import control

    if kii:
        sys = control.tf([kp, ki, kii], [1.0, kp, ki, kii])
    else:
        sys = control.tf([kp, ki], [1.0, kp, ki])
    return np.asarray(sys(2j * np.pi * np.asarray(f, float)))


def discrete_tracking_response(f, kp, ki, kii, isr_hz):
    """The firmware's tracking loop as implemented (forward Euler at the ISR rate):
    ``P_RD / P_RES`` at ``f`` [Hz]; the one model, ``params.tracking_response``."""
    return tracking_response(f, kp, ki, kii, isr_hz)


def tune_velocity_gain(sc, phase_margin_deg, freqs=None, progress=None):
    """Velocity-loop KVP giving the highest crossover at ``phase_margin_deg``.

    The open loop is ``L = KVP * (1 + KVI/s) * G`` where ``G`` (current loop, plant,
    RDC or observer, timing) does not depend on KVP, so one measurement ``L0`` at the
    scenario's KVP0 gives ``L = (KVP/KVP0) L0`` for every KVP with the same KVI.  The
    crossover for a phase margin PM is the lowest frequency where ``180 + angle L0``
    falls to PM (interpolated; scanning from low frequency ignores the noisy
    high-frequency points), and ``KVP = KVP0 / |L0(f_c)|``.  The result is then
    verified by a second measurement with the new gain.

    Returns
    -------
    dict: ``kvp`` [A s/rad], ``crossover_hz`` (predicted), ``measured`` (crossover_hz,
    phase_margin_deg, gain_margin_db measured with the new gain), ``f``, ``L0``, ``L``.
    """
    if freqs is None:
        freqs = np.geomspace(20.0, 1000.0, 40)
    kvp0 = sc["firmware"]["velocity_kvp"]
    r0 = measure(sc, "velocity-open", freqs, progress=progress, check=True)
    ok0 = r0["reliable"]
    end = reliable_end(ok0)
    f, l0 = r0["f"], r0["h"]
    pm = 180.0 + phase_deg(l0)
    below = np.flatnonzero(pm[:end] < phase_margin_deg)
    if below.size == 0 or below[0] == 0:
        raise scn.ScenarioError(
            "--phase-margin",
            phase_margin_deg,
            f"a phase margin reached between {f[0]:g} and {f[end - 1]:g} Hz, where the "
            "open loop is measured reliably",
        )
    i = below[0] - 1
    u = (pm[i] - phase_margin_deg) / (pm[i] - pm[i + 1])
    fc = float(np.exp(np.log(f[i]) + u * (np.log(f[i + 1]) - np.log(f[i]))))
    mag = np.abs(l0[i]) * (np.abs(l0[i + 1]) / np.abs(l0[i])) ** u
    kvp = kvp0 / mag
    sc2 = {k: dict(v) for k, v in sc.items()}
    sc2["firmware"]["velocity_kvp"] = float(kvp)
    r1 = measure(sc2, "velocity-open", freqs, progress=progress, check=True)
    fc1, pm1, gm1 = margins(r1["f"], r1["h"], r1["reliable"])
    ok1 = r1["reliable"]
    f_rel = float(f[reliable_end(ok1) - 1])
    # The analytic loop at the tuned gain, on a fine grid to Nyquist: its gain margin
    # where the measurement cannot reach.
    g2 = dict(build(scn.loads(scn.dumps(sc2))).compiled.gains)
    fa = np.geomspace(f[0], 0.49 * sc["run"]["isr_hz"], 400)
    la, _, _ = velocity_loop_model(sc2, fa, g2)
    fca, pma, gma = margins(fa, la)
    # What the tuned gain costs in operation: speed noise and current limiting at rest.
    quiet = scn.loads(scn.dumps(sc2), ["command.kind=none", "run.duration_s=0.1"])
    run = simulate(build(quiet), record_regs=False)
    late = run.trace["t"] >= 0.05
    noise_rpm = float(np.sqrt(np.mean(run.trace["omega"][late] ** 2)) * 30.0 / math.pi)
    return {
        "kvp": float(kvp),
        "crossover_hz": fc,
        "phase_margin_deg": phase_margin_deg,
        "measured": {
            "crossover_hz": fc1,
            "phase_margin_deg": pm1,
            "gain_margin_db": gm1,
            "reliable_up_to_hz": f_rel,
        },
        "analytic": {"crossover_hz": fca, "phase_margin_deg": pma, "gain_margin_db": gma},
        "at_rest": {
            "speed_noise_rpm_rms": noise_rpm,
            "current_limit_events": int(run.fw_state["sat_cur"]),
        },
        "f": f,
        "L0": l0,
        "L": r1["h"],
        "reliable0": ok0,
        "reliable": ok1,
    }


def eq1_delay_s(kp, ki, isr_hz, f_max=1000.0):
    """The documented timing delay between the implemented loop and equation (1).

    The firmware integrates at the ISR rate with forward Euler and compares each
    sample with the prediction made one ISR earlier; against the continuous
    equation (1) this shows, to first order, as a pure delay.  It is the
    least-squares delay between the two phase curves over 10 Hz..f_max, computed
    from the model (not fitted to measurements).
    """
    f = np.geomspace(10.0, f_max, 200)
    d = np.unwrap(np.angle(discrete_tracking_response(f, kp, ki, 0.0, isr_hz)))
    c = np.unwrap(np.angle(eq1_response(f, kp, ki)))
    w = 2 * np.pi * f
    return float(-np.sum(w * (d - c)) / np.sum(w * w))


def velocity_estimate_model(sc, f, gains, in_operation):
    """``V_O / omega`` of the implemented firmware at ``f`` [Hz].

    ``V_O[k]`` is the increment ``P_RD[k+1] - P_RD[k]``: a forward difference of the
    position estimate, ``(z - 1) / (s T)`` against the true speed (a half-period lead),
    times the tracking loop ``P_RD / P_RES``.  In operation (``in_operation``) the observer's
    feed-forward carries the current, so its tracking lag drops out and only the forward
    difference remains; under prescribed motion (no current) it is the third-order form.
    """
    f = np.asarray(f, float)
    isr = sc["run"]["isr_hz"]
    w = 2j * np.pi * f
    fwd = (np.exp(w / isr) - 1.0) / (w / isr)
    observer = sc["firmware"]["rdc"] == "observer"
    if observer and in_operation:
        return fwd
    kii = gains["kii"] if observer else 0.0
    return discrete_tracking_response(f, gains["kp"], gains["ki"], kii, isr) * fwd


def velocity_loop_model(sc, f, gains):
    """Analytic open velocity loop ``L`` and closed loop ``omega / v_cmd`` at ``f`` [Hz]
    (python-control for the rational part, the timing delay applied exactly).

    ``L = KVP (1 + KVI/s) * w_c/(s + w_c) * K_T/(J s + B) * S(s) * exp(-s tau)`` with the
    quantised KVP, KVI, the rigid plant (two-mass resonances are not modelled), and
    ``tau = latency - t_sample + D T/2``: from the ADC sample the ISR uses to the instant its
    command acts, plus half the velocity-loop period D T for the command held over it
    (D = ``firmware.velocity_divider``).  ``S`` is the
    velocity estimate's response to the true speed: the forward difference that makes
    ``V_O`` from ``P_RD`` times the implemented tracking loop for the traditional RDC, the
    forward difference alone for the observer (its feed-forward makes ``V_O`` follow the
    current without the RDC lag).
    """
    import control

    pl, fw = sc["plant"], sc["firmware"]
    isr = sc["run"]["isr_hz"]
    T = 1.0 / isr
    lat = T if pl["latency_us"] is None else pl["latency_us"] * 1e-6
    t_s = sc["adc"]["sample_time_us"] * 1e-6
    div = fw.get("velocity_divider", 1)
    tau = lat - t_s + div * T / 2  # the command is held over the velocity-loop period
    wc = 2 * math.pi * pl["current_bandwidth_hz"]
    j = pl["inertia_kgm2"] + pl["load_inertia_kgm2"]
    kvp, kvi = gains["velocity_kvp"], gains["velocity_kvi"]
    s_tf = control.tf([1.0, 0.0], [1.0])
    pi = kvp * (1 + kvi / s_tf) if kvi else kvp + 0 * s_tf
    plant = control.tf([wc], [1.0, wc]) * control.tf([pl["kt_nm_per_a"]], [j, pl["viscous_nms"]])
    f = np.asarray(f, float)
    w = 2j * np.pi * f
    cp = np.asarray((pi * plant)(w)) * np.exp(-w * tau)
    loop = cp * velocity_estimate_model(sc, f, gains, in_operation=True)
    return loop, cp / (1.0 + loop), tau
