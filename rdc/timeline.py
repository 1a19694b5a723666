"""The events of one ISR period and the jitted closed loop (plant, resolver, ADC, ISR).

Timeline of ISR period k (T = 1/isr_hz, offsets from t_k = k T)::

    t_k                     t_k + t_s0 ...  t_k + t_s(N-1)          t_k + T
     |------ plant ------------|--- plant ---|------- plant -----------|
     |                         ^ ADC sample  ^ last ADC sample:        |
     |                         | (SIN, COS,  | the ISR runs (compute   |
     |                         |  i_fb at    | time folded into the    |
     |                         |  the first) | latency)                |
     ^ i_cmd of ISR k-d takes effect at offset (latency - d T)         ^
       (default latency = T, d = 1: the command of ISR k acts from the
        start of the next PWM period, t_k + T)

* Sample instants: ``t_s(j) = (sample_time_us + j T/N) mod T`` (within the
  period); the resolver signals are evaluated at exactly those instants from
  the plant state integrated up to them.
* Between events the plant is integrated exactly for its linear part
  (zero-order-hold matrix exponential per interval length, computed once)
  with the current reference and the disturbance torque held over the
  interval (disturbance sampled at the interval start); Coulomb friction (the
  nonlinear part) is re-decided on sub-steps of at most T/8 (see
  ``rdc.plant.advance``).
* Trace rows carry the instant of the first sample of the period (in time
  order).  With one sample per ISR that is the instant the estimate refers to;
  with N > 1 samples the demodulated angle refers to the carrier-weighted
  centre of the samples, so ``p_est - theta`` then shows the speed times that
  offset (not a firmware error).
* Prescribed motion ("dynamometer"): the rotor angle is the given profile at
  the sample instants; the plant is not integrated, the firmware sees zero
  current feedback and its command is discarded.

The whole loop for a chunk of ISRs is one jitted function; the Python driver
only splits a run into chunks (progress display, bounded memory).
"""

import math

import numpy as np
from numba import njit

from firmware_model.isr import isr
from firmware_model.qmath import angle_diff
from firmware_model.reference import _wrap_angle, reference_isr
from rdc.adc import adc_code
from rdc.motion import motion_state
from rdc.plant import IQ, OMEGA_M, THETA_M, advance, motor_accel
from rdc.resolver import resolver_signals

# Event kinds in a period's schedule.
EV_SAMPLE = 0
EV_APPLY = 1

# Wiring faults (resolver.fault).
FAULT_NONE = 0
FAULT_SIN_OPEN = 1
FAULT_COS_OPEN = 2
FAULT_BOTH_OPEN = 3
FAULT_EXCITATION_LOST = 4

# Waveform kinds shared by the command and the disturbance.
WAVE_NONE = 0
WAVE_STEP = 1
WAVE_SINE = 2
WAVE_CHIRP = 3
WAVE_RAMP = 4

# Indices of the per-ISR SI trace columns (float64 matrix, one row per recorded ISR).
TRACE_COLUMNS = (
    "t",
    "theta",
    "omega",
    "alpha",
    "td",
    "iq",
    "iq_cmd",
    "v_cmd",
    "p_est",
    "v_est",
    "a_est",
    "td_est",
    "err",
)
(
    C_T,
    C_THETA,
    C_OMEGA,
    C_ALPHA,
    C_TD,
    C_IQ,
    C_IQ_CMD,
    C_V_CMD,
    C_P_EST,
    C_V_EST,
    C_A_EST,
    C_TD_EST,
    C_ERR,
) = range(len(TRACE_COLUMNS))

# Indices of the loop's own carried state (float64 vector ``aux``).
A_IQ_APPLIED = 0  # current reference the plant sees now [A]
A_PEND0 = 1  # command of the most recent ISR [A]
A_PEND1 = 2  # command of the ISR before [A]
A_PEND2 = 3  # and the one before that [A]
A_PMECH_UNWRAP = 4  # unwrapped mechanical position estimate [angle LSB, mech]
A_THETA_SAMPLE = 5  # motor angle at the first sample of this period [rad]
A_OMEGA_SAMPLE = 6
A_ALPHA_SAMPLE = 7
A_TD_SAMPLE = 8
A_IQ_SAMPLE = 9
N_AUX = 10


@njit(cache=True)
def wave(kind, t, amplitude, frequency_hz, start_s, stop_s, rate=0.0):
    """A command or disturbance waveform at time ``t`` [s].

    step: ``amplitude`` from ``start_s``; sine: ``amplitude sin(2 pi f (t - start))``
    from ``start_s``; chirp: ``amplitude sin(phi(t))``, a linear sweep from 0 Hz at
    ``start_s`` to ``frequency_hz`` at ``stop_s``; ramp: ``rate (t - start)`` until it
    reaches ``amplitude``, then ``amplitude``.  Zero before ``start_s``.
    """
    if kind == WAVE_NONE or t < start_s:
        return 0.0
    tau = t - start_s
    if kind == WAVE_STEP:
        return amplitude
    if kind == WAVE_RAMP:
        v = rate * tau
        if amplitude >= 0.0:
            return min(v, amplitude)
        return max(-v, amplitude)
    if kind == WAVE_SINE:
        return amplitude * math.sin(2.0 * math.pi * frequency_hz * tau)
    span = max(stop_s - start_s, 1e-12)
    return amplitude * math.sin(math.pi * frequency_hz * tau * tau / span)


@njit(cache=True)
def _wiring_fault(kind, vs, vc, n_sin, n_cos):
    """The ADC input voltages with a wiring fault: an open winding leaves only the noise
    (the input is pulled to 0 V); a lost excitation removes the carrier from both."""
    if kind == FAULT_SIN_OPEN or kind == FAULT_BOTH_OPEN or kind == FAULT_EXCITATION_LOST:
        vs = n_sin
    if kind == FAULT_COS_OPEN or kind == FAULT_BOTH_OPEN or kind == FAULT_EXCITATION_LOST:
        vc = n_cos
    return vs, vc


@njit(cache=True)
def _record(tr, row, aux, fw_p_before, s_v, s_a, s_td, s_err, iq_cmd, v_cmd, t):
    tr[row, C_T] = t
    tr[row, C_THETA] = aux[A_THETA_SAMPLE]
    tr[row, C_OMEGA] = aux[A_OMEGA_SAMPLE]
    tr[row, C_ALPHA] = aux[A_ALPHA_SAMPLE]
    tr[row, C_TD] = aux[A_TD_SAMPLE]
    tr[row, C_IQ] = aux[A_IQ_SAMPLE]
    tr[row, C_IQ_CMD] = iq_cmd
    tr[row, C_V_CMD] = v_cmd
    tr[row, C_P_EST] = fw_p_before
    tr[row, C_V_EST] = s_v
    tr[row, C_A_EST] = s_a
    tr[row, C_TD_EST] = s_td
    tr[row, C_ERR] = s_err


@njit(cache=True)
def closed_loop_kernel(
    k0,
    n,
    fw,
    fwp,
    tables,
    use_float,
    ref_s,
    ref_q,
    x,
    aux,
    plant_p,
    phis,
    gammas,
    substeps,
    ev_kind,
    ev_arg,
    ev_off,
    int_idx,
    e_first,
    e_last,
    res_p,
    adc_bits,
    adc_fs,
    noise,
    motion,
    cmd,
    dist,
    sc,
    isr_hz,
    duration_s,
    trace,
    regs,
    ref_regs,
    decimate,
    record_regs,
    inputs,
    inputs_adc,
    wiring,
):
    """Advance the closed loop by ``n`` ISRs starting at ISR index ``k0``.

    ``ev_*`` is the sorted event schedule of one period (``e_first`` /
    ``e_last``: the first and last sample events); ``int_idx[e]`` the index
    into ``phis``/``gammas``/``substeps`` of the interval that ends at event
    ``e`` (the last entry: the interval to the period end), or -1 for an empty
    interval.  ``motion = (enabled, kind, speed, amplitude, freq)``; ``cmd`` /
    ``dist`` = (kind, amplitude, freq, start); ``sc`` = register scales
    (angle_mech, vel, acc, cur, td, angle_elec, delay periods d).  Writes a
    row of ``trace`` (and of ``regs`` / ``ref_regs``) every ``decimate`` ISRs.
    ``inputs`` (int64, (n_isr, 2): i_fb, v_cmd) and ``inputs_adc`` (int32, (n_isr, 2, N):
    SIN and COS codes) record the firmware's inputs of every ISR when they are not
    empty (golden vectors).  ``wiring = (fault kind, start time)`` injects a wiring fault.
    """
    T = 1.0 / isr_hz
    n_s = fwp.n_samples
    n_ev = ev_kind.shape[0]
    adc_s = np.zeros(n_s, np.int32)
    adc_c = np.zeros(n_s, np.int32)
    d = int(sc[6])
    dyno = motion[0] != 0.0
    for kk in range(n):
        k = k0 + kk
        tk = k * T
        t_prev = 0.0
        i_fb = 0
        for e in range(n_ev + 1):
            ii = int_idx[e]
            if not dyno and ii >= 0:
                # the plant over the interval that ends at this event
                td = wave(int(dist[0]), tk + t_prev, dist[1], dist[2], dist[3], duration_s)
                advance(
                    x,
                    phis[ii],
                    gammas[ii],
                    substeps[ii],
                    aux[A_IQ_APPLIED],
                    td,
                    plant_p.coulomb_nm,
                    plant_p.current_limit_a,
                )
            if e == n_ev:
                break
            t_ev = tk + ev_off[e]
            t_prev = ev_off[e]
            if ev_kind[e] == EV_SAMPLE:
                j = ev_arg[e]
                if dyno:
                    th, om, al = motion_state(
                        int(motion[1]), t_ev, motion[2], motion[3], motion[4], duration_s
                    )
                    td = 0.0
                    iq = 0.0
                else:
                    th = x[THETA_M]
                    om = x[OMEGA_M]
                    td = wave(int(dist[0]), t_ev, dist[1], dist[2], dist[3], duration_s)
                    al = motor_accel(x, plant_p, td, plant_p.coulomb_nm)
                    iq = x[IQ]
                vs, vc = resolver_signals(t_ev, th, res_p, noise[kk, j, 0], noise[kk, j, 1])
                if wiring[0] != FAULT_NONE and t_ev >= wiring[1]:
                    vs, vc = _wiring_fault(int(wiring[0]), vs, vc, noise[kk, j, 0], noise[kk, j, 1])
                adc_s[j] = adc_code(vs, adc_bits, adc_fs)
                adc_c[j] = adc_code(vc, adc_bits, adc_fs)
                if e == e_first:
                    # the current is sampled with the first resolver sample
                    aux[A_THETA_SAMPLE] = th
                    aux[A_OMEGA_SAMPLE] = om
                    aux[A_ALPHA_SAMPLE] = al
                    aux[A_TD_SAMPLE] = td
                    aux[A_IQ_SAMPLE] = iq
                    i_fb = max(-32768, min(32767, round(iq / sc[3])))
                if e == e_last:
                    _run_isr(
                        k,
                        tk + ev_off[e_first],
                        t_ev,
                        fw,
                        fwp,
                        tables,
                        use_float,
                        ref_s,
                        ref_q,
                        adc_s,
                        adc_c,
                        i_fb,
                        aux,
                        cmd,
                        sc,
                        duration_s,
                        dyno,
                        trace,
                        regs,
                        ref_regs,
                        decimate,
                        record_regs,
                        inputs,
                        inputs_adc,
                    )
            elif not dyno:
                # the command of ISR k - d takes effect
                idx = d if e > e_last else d - 1
                aux[A_IQ_APPLIED] = aux[A_PEND0 + idx]


@njit(cache=True)
def _run_isr(
    k,
    t_rec,
    t_ev,
    fw,
    fwp,
    tables,
    use_float,
    ref_s,
    ref_q,
    adc_s,
    adc_c,
    i_fb,
    aux,
    cmd,
    sc,
    duration_s,
    dyno,
    trace,
    regs,
    ref_regs,
    decimate,
    record_regs,
    inputs,
    inputs_adc,
):
    """One ISR (fixed point or float twin) and its trace row."""
    v_cmd_si = wave(int(cmd[0]), t_ev, cmd[1], cmd[2], cmd[3], duration_s, cmd[4])
    v_cmd_si *= math.pi / 30.0
    vq = round(v_cmd_si / sc[1])
    vq = max(-(2**46), min(2**46, vq))
    if dyno:
        vq = 0
        v_cmd_si = 0.0
    rec = (k % decimate) == 0
    row = k // decimate
    if inputs.shape[0] > 0:
        inputs[k, 0] = i_fb
        inputs[k, 1] = vq
        for j in range(adc_s.shape[0]):
            inputs_adc[k, 0, j] = adc_s[j]
            inputs_adc[k, 1, j] = adc_c[j]
    p_before = aux[A_PMECH_UNWRAP]
    if use_float:
        pm_old = ref_s.p_mech
        reference_isr(ref_s, fwp, ref_q, adc_s, adc_c, float(i_fb), float(vq))
        aux[A_PMECH_UNWRAP] += _wrap_angle(ref_s.p_mech - pm_old)
        i_cmd = ref_s.i_cmd * sc[3]
        v_o, a_o, a_d, er = ref_s.v_o, ref_s.a_o, ref_s.a_dist, ref_s.err
        if rec and record_regs:
            ref_regs[row] = ref_s
    else:
        pm_old = fw.p_mech
        isr(fw, fwp, adc_s, adc_c, i_fb, vq, tables)
        aux[A_PMECH_UNWRAP] += angle_diff(fw.p_mech, pm_old)
        i_cmd = fw.i_cmd * sc[3]
        v_o, a_o, a_d, er = float(fw.v_o), float(fw.a_o), float(fw.a_dist), float(fw.err)
        if rec and record_regs:
            regs[row] = fw
    aux[A_PEND2] = aux[A_PEND1]
    aux[A_PEND1] = aux[A_PEND0]
    aux[A_PEND0] = i_cmd
    if rec:
        _record(
            trace,
            row,
            aux,
            p_before * sc[0],
            v_o * sc[1],
            a_o * sc[2],
            a_d * sc[4],
            er * sc[5],
            i_cmd,
            v_cmd_si,
            t_rec,
        )
