"""Analytic models of the loops the sine dwell measures: equation (1) and the observer's
third-order form, the implemented (discrete) tracking loop, its timing delay against
equation (1), the velocity estimate and the open and closed velocity loop."""

import math

import numpy as np

from firmware_model.params import tracking_response


def eq1_response(f, kp, ki, kii=0.0):
    """Equation (1) (``kii = 0``) or the observer's third-order form at ``f`` [Hz],
    built with python-control from the (quantised) gains.

    Parameters
    ----------
    f : array of float >= 0
        [Hz]
    kp : float > 0
        K_P [1/s].
    ki : float > 0
        K_I [1/s^2].
    kii : float >= 0
        K_IIRD [1/s^3] (0: equation (1)).

    Returns
    -------
    array of complex
        ``P_RD / theta`` at ``f``.
    """
    import control  # python-control (heavy: scipy.signal, slycot): only the models need it

    if kii:
        sys = control.tf([kp, ki, kii], [1.0, kp, ki, kii])
    else:
        sys = control.tf([kp, ki], [1.0, kp, ki])
    return np.asarray(sys(2j * np.pi * np.asarray(f, float)))


def discrete_tracking_response(f, kp, ki, kii, isr_hz):
    """The firmware's tracking loop as implemented (forward Euler at the ISR rate):
    ``P_RD / P_RES`` at ``f`` [Hz]; the one model, ``params.tracking_response``.

    Parameters
    ----------
    f : array of float >= 0
        [Hz]
    kp, ki, kii : float
        Quantised gains K_P [1/s], K_I [1/s^2], K_IIRD [1/s^3] (0 for the traditional RDC).
    isr_hz : float > 0
        ISR rate [Hz].

    Returns
    -------
    array of complex
    """
    return tracking_response(f, kp, ki, kii, isr_hz)


def eq1_delay_s(kp, ki, isr_hz, f_max=1000.0):
    """The documented timing delay between the implemented loop and equation (1).

    The firmware integrates at the ISR rate with forward Euler and compares each
    sample with the prediction made one ISR earlier; against the continuous
    equation (1) this shows, to first order, as a pure delay.  It is the
    least-squares delay between the two phase curves over 10 Hz..f_max, computed
    from the model (not fitted to measurements).

    Parameters
    ----------
    kp : float > 0
        K_P [1/s].
    ki : float > 0
        K_I [1/s^2].
    isr_hz : float > 0
        ISR rate [Hz].
    f_max : float > 10
        Top of the fitted range [Hz].

    Returns
    -------
    float
        The delay [s].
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

    Parameters
    ----------
    sc : dict
        Resolved scenario.
    f : array of float > 0
        [Hz]
    gains : dict
        Quantised gains (``build(sc).compiled.gains``).
    in_operation : bool
        Closed loop with current (True) or prescribed motion (False).

    Returns
    -------
    array of complex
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

    Parameters
    ----------
    sc : dict
        Resolved scenario.
    f : array of float > 0
        [Hz]
    gains : dict
        Quantised gains (``build(sc).compiled.gains``).

    Returns
    -------
    (loop, closed, tau) : (array of complex, array of complex, float)
        ``L``, ``omega / v_cmd`` and the delay ``tau`` [s].
    """
    import control  # python-control (heavy: scipy.signal, slycot): only the models need it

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
