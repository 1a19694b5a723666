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
  nonlinear part), when there is any, is re-decided on sub-steps of at most T/8
  (see ``rdc.sim.plant.advance``); without it each interval is one exact step.
* Trace rows carry the instant of the first sample of the period (in time
  order).  With one sample per ISR that is the instant the estimate refers to;
  with N > 1 samples the demodulated angle refers to the carrier-weighted
  centre of the samples, so ``p_est - theta`` then shows the speed times that
  offset (not a firmware error).
* Prescribed motion ("dynamometer"): the rotor angle is the given profile at
  the sample instants; the plant is not integrated, the firmware sees zero
  current feedback and its command is discarded.

The whole loop for a chunk of ISRs is one jitted function; the Python driver
(``rdc.sim.driver``; its inputs built by ``rdc.sim.model.kernel_inputs``) passes named
records of fixed dtypes, built in one place, and only splits a run into chunks (progress
display, bounded memory):

* ``Firmware``: the register state and parameters (or the float twin's).
* ``Plant``: the plant state vector, its ``PLANT_DTYPE`` parameters, the resolver's.
* ``Schedule``: one period's events and the ZOH matrices of the intervals between them.
* ``CONFIG_DTYPE``: rates, ADC, wiring fault, recording switches.
* ``LOOP_DTYPE``: the loop's own carried state (pending commands, the sampled truth).
* ``SCALES_DTYPE``: register LSB -> SI factors for the trace.
* ``MOTION_DTYPE``, ``WAVE_DTYPE`` (command, disturbance): the stimuli.
* ``Recording``: the outputs (SI trace, registers, golden-vector inputs, metrics).
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit

from firmware_model.convert import current_reg, velocity_reg
from firmware_model.isr import isr
from firmware_model.qmath import angle_diff
from firmware_model.reference import _wrap_angle, reference_isr
from rdc.sim.adc import adc_code
from rdc.sim.metrics import accumulate
from rdc.sim.motion import motion_state
from rdc.sim.plant import IQ, OMEGA_M, THETA_M, advance_interval, motor_accel
from rdc.sim.resolver import signals_at_carrier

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

# Rows of the per-ISR SI trace (float64 matrix, one column per recorded ISR, so that
# each named column is a contiguous view and nothing is copied to hand it out).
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
# The columns the plant (and the command it is given) fill: a run whose kept rows of them
# are not all finite diverged (a sweep keeps such a row, marked non_finite).
PLANT_COLUMNS = TRACE_COLUMNS[: C_IQ_CMD + 1]

# The loop's own carried state, from one chunk to the next.
LOOP_DTYPE = np.dtype(
    [
        ("iq_applied", np.float64),  # current reference the plant sees now [A]
        ("pend0", np.float64),  # command of the most recent ISR [A]
        ("pend1", np.float64),  # command of the ISR before [A]
        ("pend2", np.float64),  # and the one before that [A]
        ("p_mech_unwrap", np.float64),  # unwrapped p_mech [angle LSB, mechanical]
        ("theta", np.float64),  # motor angle at the first sample of this period [rad]
        ("omega", np.float64),  # ... speed [rad/s]
        ("alpha", np.float64),  # ... acceleration [rad/s^2]
        ("td", np.float64),  # ... disturbance torque [Nm]
        ("iq", np.float64),  # ... current [A]
        ("i_fb", np.int64),  # ... current feedback of this ISR [Q15]
    ]
)

# Register LSB -> SI factors (``firmware_model.params.register_scales``).
SCALES_DTYPE = np.dtype(
    [
        ("angle_rad_mech", np.float64),  # per LSB of p_mech (2^32 per mechanical turn)
        ("angle_rad_elec", np.float64),  # per LSB of an electrical angle (err, prd)
        ("vel_rad_s", np.float64),  # per vel Q16 LSB, mechanical
        ("acc_rad_s2", np.float64),  # per acc Q16 LSB, mechanical
        ("cur_a", np.float64),  # per Q15 current LSB
        ("td_nm", np.float64),  # per acc Q16 LSB of a_dist (J_est times acceleration)
    ]
)

# Rates, sensor and recording switches of a run.
CONFIG_DTYPE = np.dtype(
    [
        ("isr_hz", np.float64),
        ("duration_s", np.float64),
        ("use_float", np.int64),  # 1: the float twin instead of the fixed-point ISR
        ("prescribed", np.int64),  # 1: prescribed motion, no plant (MOTION_DTYPE)
        ("adc_bits", np.int64),
        ("adc_full_scale_v", np.float64),
        ("fault_kind", np.int64),  # FAULT_*
        ("fault_start_s", np.float64),
        ("decimate", np.int64),  # record every decimate-th ISR
        ("record_regs", np.int64),  # 1: keep the register record of recorded ISRs
        # A streamed recording (rdc.sim.driver) holds a block of rows: the trace row and the
        # ISR at index 0 of its buffers (0: the whole run in memory).
        ("row_base", np.int64),
        ("input_base", np.int64),
    ]
)

# A command or disturbance waveform (``wave``); value in SI = wave(...) * unit.
WAVE_DTYPE = np.dtype(
    [
        ("kind", np.int64),  # WAVE_*
        ("amplitude", np.float64),  # in the scenario's unit (rpm, Nm)
        ("frequency_hz", np.float64),
        ("start_s", np.float64),
        ("stop_s", np.float64),  # end of a chirp's sweep (the run's end)
        ("rate", np.float64),  # ramp slope, amplitude unit per s
        ("unit", np.float64),  # factor to SI (pi/30 for rpm -> rad/s)
    ]
)

# Prescribed ("dynamometer") rotor motion (``rdc.sim.motion.motion_state``).
MOTION_DTYPE = np.dtype(
    [
        ("kind", np.int64),  # MOTION_*
        ("speed_rad_s", np.float64),
        ("amplitude_rad", np.float64),
        ("frequency_hz", np.float64),
        ("duration_s", np.float64),
        ("acceleration_rad_s2", np.float64),  # ramp
        ("max_speed_rad_s", np.float64),  # ramp (inf: no limit)
        ("start_s", np.float64),  # ramp, step
    ]
)

# ``state_words``: ``state``'s memory as int64 words (STATE_DTYPE is 8-byte aligned), and
# ``Recording.regs_words`` the register rows as words: numba copies a record byte by byte
# (~240 instructions an ISR), the words take ~30.  ``adc``: int32 (2, N) scratch for the
# SIN and COS codes of one ISR (allocated outside: the kernel runs without numba's
# reference counting and allocates nothing).
Firmware = namedtuple("Firmware", "state state_words params tables ref_state ref_params adc")
Plant = namedtuple("Plant", "x params resolver")
# ``kind``/``arg``/``offset``: the period's events in time order (EV_SAMPLE with its
# sample index, EV_APPLY); ``interval[e]``: index into phis/gammas/substeps of the
# interval that ends at event e (last entry: the interval to the period end), -1 if
# empty; ``first``/``last``: the first and last sample events; ``delay_periods``: d;
# ``carrier[k % M, j]``: the carrier (rdc.sim.resolver.carrier) at sample j of ISR k, which
# repeats every M = isr_hz / excitation_hz ISRs (tabulated: one sine less per sample).
Schedule = namedtuple(
    "Schedule", "kind arg offset interval phis gammas substeps first last delay_periods carrier"
)
# ``inputs`` (int64 (n_isr, 2): i_fb, v_cmd) and ``inputs_adc`` (int32 (n_isr, 2, N)) are
# empty unless golden vectors are recorded; ``metrics``: rdc.sim.metrics.METRICS_DTYPE.
Recording = namedtuple("Recording", "trace regs regs_words ref_regs inputs inputs_adc metrics")


def new_record(dtype):
    """A zeroed 0-d record of ``dtype`` (numba passes it by reference).

    Parameters
    ----------
    dtype : numpy.dtype
        A structured dtype.
    """
    return np.zeros(1, dtype)[0]


@njit(cache=True)
def wave(kind, t, amplitude, frequency_hz, start_s, stop_s, rate=0.0):
    """A command or disturbance waveform at time ``t`` [s].

    step: ``amplitude`` from ``start_s``; sine: ``amplitude sin(2 pi f (t - start))``
    from ``start_s``; chirp: ``amplitude sin(phi(t))``, a linear sweep from 0 Hz at
    ``start_s`` to ``frequency_hz`` at ``stop_s``; ramp: ``rate (t - start)`` until it
    reaches ``amplitude``, then ``amplitude``.  Zero before ``start_s``.

    Parameters
    ----------
    kind : int
        The waveform (``WAVE_*``).
    t : float
        Time [s].
    amplitude : float
        Height or amplitude (the waveform's unit).
    frequency_hz : float >= 0
        Sine frequency; chirp: final frequency [Hz].
    start_s : float >= 0
        Start [s].
    stop_s : float
        End of the chirp's sweep [s].
    rate : float
        Ramp slope (the waveform's unit per s).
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
def wave_si(w, t):
    """The waveform record ``w`` (WAVE_DTYPE) at time ``t``, in SI units.

    Parameters
    ----------
    w : WAVE_DTYPE record
        The waveform.
    t : float
        Time [s].
    """
    v = wave(w.kind, t, w.amplitude, w.frequency_hz, w.start_s, w.stop_s, w.rate)
    return v * w.unit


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
def _pending(loop, idx):
    """The command of ISR k - 1 - idx (idx 0..2)."""
    if idx == 0:
        return loop.pend0
    if idx == 1:
        return loop.pend1
    return loop.pend2


# Compiled without numba's reference counting (``_nrt=False``, inherited by everything it
# calls and inlines), as the firmware runner is (firmware_model/runner.py): with it every
# array and record handed to a stage costs an atomic increment/decrement pair per call
# that LLVM cannot remove; the default closed loop took ~510 ns an ISR, without it ~150 ns
# (bench machine, shared).  So nothing here may allocate (the ADC scratch comes in
# ``fw.adc``) or raise an exception carrying a runtime value.
@njit(cache=True, _nrt=False)
def closed_loop_kernel(k0, n, noise, fw, plant, sched, cfg, loop, scales, motion, cmd, dist, rec):
    """Advance the closed loop by ``n`` ISRs starting at ISR index ``k0``.

    ``noise`` (float64 (n, N, 2)): the SIN/COS input noise of each sample of the chunk.
    The other arguments are the records of the module docstring.  Writes a column of
    ``rec.trace`` (and a row of ``rec.regs`` / ``rec.ref_regs``) every ``cfg.decimate``
    ISRs, the firmware's inputs of every ISR when ``rec.inputs`` is not empty, and adds
    every ISR to ``rec.metrics`` (full rate, whatever is recorded).

    Parameters
    ----------
    k0 : int >= 0
        Index of the chunk's first ISR.
    n : int >= 0
        Number of ISRs.
    noise : ndarray of float64, shape (n, N, 2)
        The SIN/COS input noise of each sample of the chunk [V].
    fw : Firmware
        The register state and parameters (or the float twin's).
    plant : Plant
        The plant state, its parameters and the resolver's.
    sched : Schedule
        One period's events and the ZOH matrices between them.
    cfg : CONFIG_DTYPE record
        Rates, ADC, wiring fault, recording switches.
    loop : LOOP_DTYPE record
        The loop's carried state (pending commands, sampled truth).
    scales : SCALES_DTYPE record
        Register LSB -> SI factors for the trace.
    motion : MOTION_DTYPE record
        The prescribed motion (kind 0: closed loop).
    cmd, dist : WAVE_DTYPE record
        The velocity command and the disturbance torque.
    rec : Recording
        The outputs (SI trace, registers, inputs, metrics).
    """
    event_loop(
        k0, n, noise, fw.adc, fw, plant, sched, cfg, loop, scales, motion, cmd, dist, rec, _run_isr
    )


@njit(cache=True, inline="always")
def event_loop(
    k0, n, noise, adc, fw, plant, sched, cfg, loop, scales, motion, cmd, dist, rec, isr_step
):
    """The events of ``n`` ISR periods from ISR ``k0``: the plant between events, the
    resolver and ADC at each sample into ``adc`` (int32 (2, N)), the current sampled with
    the first, and at the last sample ``isr_step(k, keep, row, t_rec, t_ev, fw, adc_sin,
    adc_cos, cfg, loop, scales, cmd, rec)``: the firmware model's ISR (``_run_isr``) or a
    C ISR behind the SIL ABI (``rdc.sil.kernel``), whose ``fw`` and ``rec`` are its own.
    Inlined into each kernel, so the ISR call is direct.

    Parameters
    ----------
    k0 : int >= 0
        Index of the chunk's first ISR.
    n : int >= 0
        Number of ISRs.
    noise : ndarray of float64, shape (n, N, 2)
        The SIN/COS input noise of each sample of the chunk [V].
    adc : ndarray of int32, shape (2, N)
        The ADC codes of the period's samples (written).
    fw : Firmware or Sil
        The firmware record of ``isr_step``.
    plant : Plant
        The plant state, its parameters and the resolver's.
    sched : Schedule
        One period's events and the ZOH matrices between them.
    cfg : CONFIG_DTYPE record
        Rates, ADC, wiring fault, recording switches.
    loop : LOOP_DTYPE record
        The loop's carried state (pending commands, sampled truth).
    scales : SCALES_DTYPE record
        Register LSB -> SI factors for the trace.
    motion : MOTION_DTYPE record
        The prescribed motion (kind 0: closed loop).
    cmd, dist : WAVE_DTYPE record
        The velocity command and the disturbance torque.
    rec : Recording
        The outputs (SI trace, registers, inputs, metrics).
    isr_step : callable
        The ISR step (jitted), as above.
    """
    T = 1.0 / cfg.isr_hz
    n_ev = sched.kind.shape[0]
    adc_s = adc[0]
    adc_c = adc[1]
    d = sched.delay_periods
    dyno = cfg.prescribed != 0
    x = plant.x
    # Counters instead of a division per ISR for the carrier index k % M, the recording
    # phase k % decimate and row k // decimate (three int64 divisions cost ~40 ns an ISR).
    n_carrier = sched.carrier.shape[0]
    ci = k0 % n_carrier
    ph = k0 % cfg.decimate
    row = k0 // cfg.decimate - cfg.row_base
    for kk in range(n):
        k = k0 + kk
        tk = k * T
        t_prev = 0.0
        for e in range(n_ev + 1):
            ii = sched.interval[e]
            if not dyno and ii >= 0:
                # the plant over the interval that ends at this event
                td = wave_si(dist, tk + t_prev)
                advance_interval(
                    x,
                    sched.phis,
                    sched.gammas,
                    ii,
                    sched.substeps[ii],
                    loop.iq_applied,
                    td,
                    plant.params.coulomb_nm,
                    plant.params.current_limit_a,
                )
            if e == n_ev:
                break
            t_ev = tk + sched.offset[e]
            t_prev = sched.offset[e]
            if sched.kind[e] == EV_SAMPLE:
                j = sched.arg[e]
                if dyno:
                    th, om, al = motion_state(
                        motion.kind,
                        t_ev,
                        motion.speed_rad_s,
                        motion.amplitude_rad,
                        motion.frequency_hz,
                        motion.duration_s,
                        motion.acceleration_rad_s2,
                        motion.max_speed_rad_s,
                        motion.start_s,
                    )
                    td = 0.0
                    iq = 0.0
                else:
                    th = x[THETA_M]
                    om = x[OMEGA_M]
                    td = wave_si(dist, t_ev)
                    al = motor_accel(x, plant.params, td, plant.params.coulomb_nm)
                    iq = x[IQ]
                ns, nc = noise[kk, j, 0], noise[kk, j, 1]
                c = sched.carrier[ci, j]
                vs, vc = signals_at_carrier(c, th, plant.resolver, ns, nc)
                if cfg.fault_kind != FAULT_NONE and t_ev >= cfg.fault_start_s:
                    vs, vc = _wiring_fault(cfg.fault_kind, vs, vc, ns, nc)
                adc_s[j] = adc_code(vs, cfg.adc_bits, cfg.adc_full_scale_v)
                adc_c[j] = adc_code(vc, cfg.adc_bits, cfg.adc_full_scale_v)
                if e == sched.first:
                    # the current is sampled with the first resolver sample
                    loop.theta = th
                    loop.omega = om
                    loop.alpha = al
                    loop.td = td
                    loop.iq = iq
                    loop.i_fb = current_reg(iq, scales.cur_a)
                if e == sched.last:
                    isr_step(
                        k,
                        ph == 0,
                        row,
                        tk + sched.offset[sched.first],
                        t_ev,
                        fw,
                        adc_s,
                        adc_c,
                        cfg,
                        loop,
                        scales,
                        cmd,
                        rec,
                    )
            elif not dyno:
                # the command of ISR k - d takes effect
                loop.iq_applied = _pending(loop, d if e > sched.last else d - 1)
        ci += 1
        if ci == n_carrier:
            ci = 0
        ph += 1
        if ph == cfg.decimate:
            ph = 0
            row += 1


@njit(cache=True, inline="always")
def record_columns(tr, row, t_rec, loop, i_cmd, v_cmd_si, p_est, v_est):
    """The trace columns every firmware has (plant, command, position and velocity
    estimates) at ``row``; the model adds its own registers' columns.

    Parameters
    ----------
    tr : ndarray
        The trace being written.
    row : int
        The row.
    t_rec : float
        The row's instant [s].
    loop : LOOP_DTYPE record
        The loop's carried state (the sampled truth).
    i_cmd : float
        The current command [A].
    v_cmd_si : float
        The velocity command [rad/s].
    p_est : float
        The position estimate [rad].
    v_est : float
        The velocity estimate [rad/s].
    """
    tr[C_T, row] = t_rec
    tr[C_THETA, row] = loop.theta
    tr[C_OMEGA, row] = loop.omega
    tr[C_ALPHA, row] = loop.alpha
    tr[C_TD, row] = loop.td
    tr[C_IQ, row] = loop.iq
    tr[C_IQ_CMD, row] = i_cmd
    tr[C_V_CMD, row] = v_cmd_si
    tr[C_P_EST, row] = p_est
    tr[C_V_EST, row] = v_est


@njit(cache=True, inline="always")
def _run_isr(k, keep, row, t_rec, t_ev, fw, adc_s, adc_c, cfg, loop, scales, cmd, rec):
    """One ISR (fixed point or float twin), its trace column (``keep``: at ``row``) and
    the metrics."""
    dyno = cfg.prescribed != 0
    if dyno:
        vq = 0
        v_cmd_si = 0.0
    else:
        v_cmd_si = wave_si(cmd, t_ev)
        vq = velocity_reg(v_cmd_si, scales.vel_rad_s)
    i_fb = loop.i_fb
    if rec.inputs.shape[0] > 0:
        ki = k - cfg.input_base
        rec.inputs[ki, 0] = i_fb
        rec.inputs[ki, 1] = vq
        for j in range(adc_s.shape[0]):
            rec.inputs_adc[ki, 0, j] = adc_s[j]
            rec.inputs_adc[ki, 1, j] = adc_c[j]
    p_before = loop.p_mech_unwrap
    if cfg.use_float != 0:
        rs = fw.ref_state
        pm_old = rs.p_mech
        reference_isr(rs, fw.params, fw.ref_params, adc_s, adc_c, float(i_fb), float(vq))
        loop.p_mech_unwrap += _wrap_angle(rs.p_mech - pm_old)
        i_cmd = rs.i_cmd * scales.cur_a
        v_o, a_o, a_d, er = rs.v_o, rs.a_o, rs.a_dist, rs.err
        if keep and cfg.record_regs != 0:
            rec.ref_regs[row] = rs
    else:
        s = fw.state
        pm_old = s.p_mech
        isr(s, fw.params, adc_s, adc_c, i_fb, vq, fw.tables)
        loop.p_mech_unwrap += angle_diff(s.p_mech, pm_old)
        i_cmd = s.i_cmd * scales.cur_a
        v_o, a_o, a_d, er = float(s.v_o), float(s.a_o), float(s.a_dist), float(s.err)
        if keep and cfg.record_regs != 0:
            w = fw.state_words
            rw = rec.regs_words
            for j in range(w.shape[0]):
                rw[row, j] = w[j]
    loop.pend2 = loop.pend1
    loop.pend1 = loop.pend0
    loop.pend0 = i_cmd
    v_est = v_o * scales.vel_rad_s
    err = er * scales.angle_rad_elec
    accumulate(rec.metrics, t_rec, loop.omega, v_est, err)
    if keep:
        tr = rec.trace
        p_est = p_before * scales.angle_rad_mech
        record_columns(tr, row, t_rec, loop, i_cmd, v_cmd_si, p_est, v_est)
        tr[C_A_EST, row] = a_o * scales.acc_rad_s2
        tr[C_TD_EST, row] = a_d * scales.td_nm
        tr[C_ERR, row] = err
