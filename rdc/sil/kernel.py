"""The closed loop with a C ISR (``rdc_sil.h``) in place of the numba firmware model.

``closed_loop_kernel_c`` is ``rdc.sim.timeline.closed_loop_kernel`` event for event (the same
plant, resolver, ADC, latency and trace arithmetic, so the C twin behind the ABI gives the
model's trace bit for bit; ``tests/test_sil.py`` checks), with the ISR step replaced by a
call through a C function pointer.  The pointer and the buffers it gets are passed as
integer addresses (``call_isr``, an LLVM ``inttoptr`` + call), so nothing about the loaded
library is baked into the compiled code: the kernel is cached on disk like the others and
the same machine code serves every firmware.  A call costs the C function plus about 2 ns.

Records (besides those of ``rdc.sim.timeline``):

* ``SIL_IN_DTYPE`` / ``SIL_OUT_DTYPE``: ``rdc_sil_in`` / ``rdc_sil_out``, field for field
  (natural alignment, 64-bit pointers; ``rdc.sil.build`` checks the host).
* ``SIL_LOOP_DTYPE``: what the SIL loop carries besides ``LOOP_DTYPE``.
* ``Sil``: the function, its state and in/out buffers, the shared ISR counter.
* ``Bench``: the inputs of the first ISRs, replayed afterwards to time the ISR alone.
"""

from collections import namedtuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from firmware_model.convert import velocity_reg
from firmware_model.qmath import angle_diff
from rdc.sim.metrics import accumulate
from rdc.sim.timeline import (
    C_V_EST,
    TRACE_COLUMNS,
    event_loop,
    record_columns,
    wave,
    wave_si,
)

SIL_IN_DTYPE = np.dtype(
    [
        ("adc_sin", np.int64),  # const int32_t *
        ("adc_cos", np.int64),
        ("n_samples", np.int32),
        ("adc_bits", np.int32),
        ("i_fb", np.int32),
        ("v_cmd", np.int64),
        ("v_cmd_rpm", np.float64),
        ("isr_count", np.int64),
    ],
    align=True,
)
SIL_OUT_DTYPE = np.dtype(
    [
        ("i_cmd", np.int32),
        ("p_mech", np.int32),
        ("v_est", np.int64),
        ("faults", np.int32),
        ("has_estimates", np.int32),
    ],
    align=True,
)
SIL_LOOP_DTYPE = np.dtype(
    [
        ("p_mech_prev", np.int64),  # p_mech of the previous ISR (0 after reset)
        ("n_estimates", np.int64),  # ISRs that reported has_estimates = 1
        ("faults", np.int64),  # faults of the latest ISR
        ("faults_or", np.int64),  # OR of every ISR's faults
        ("i_cmd_out_of_range", np.int64),  # ISRs whose i_cmd is outside Q15 (I_CMD_MIN..MAX)
        ("first_out_of_range", np.int64),  # the first of them (valid when any)
    ]
)
# The Q15 range of ``rdc_sil_out.i_cmd`` (32767 = +plant.current_limit_a).  A value outside
# it is an output fault of the firmware: it is still applied (the current loop clips the
# reference to plant.current_limit_a, as before), counted and reported in summary.json's
# ``firmware_c.i_cmd_out_of_range`` and the run's table, so that a run whose command was
# clipped is not mistaken for a good one (its overshoot, settling, ... are the clip's).
I_CMD_MIN, I_CMD_MAX = -32768, 32767
# The SIL trace: the model's columns up to v_est (the plant's, the command, the
# estimates); a_est, td_est and err are firmware registers the ABI does not carry.
SIL_COLUMNS = TRACE_COLUMNS[: C_V_EST + 1]
# counter[PHASE] says what the child runs; counter[INDEX] the ISR it is in.
INDEX, PHASE = 0, 1
PHASE_SETUP, PHASE_RESET, PHASE_LOOP, PHASE_BENCH, PHASE_DONE = 0, 1, 2, 3, 4

# ``fn``: address of rdc_sil_isr; ``state``: address of the state; ``inp``/``out``: one
# SIL_IN/SIL_OUT record each (arrays of length 1, so their addresses can be taken);
# ``counter``: int64[2] in memory shared with the parent; ``lstate``: SIL_LOOP_DTYPE[1].
# ``adc``: int32 (2, N) scratch for this ISR's SIN and COS codes (the kernel allocates
# nothing: it runs without numba's reference counting, as rdc.sim.timeline's does).
Sil = namedtuple("Sil", "fn state inp out counter lstate adc")
# The first ISRs' inputs: adc int32 (n, 2, N), i_fb int32 (n,), v_cmd int64, v_rpm float64.
Bench = namedtuple("Bench", "adc i_fb v_cmd v_rpm")
# ``trace``: float64 (len(SIL_COLUMNS), n_rec); ``metrics``: rdc.sim.metrics.METRICS_DTYPE.
SilRecording = namedtuple("SilRecording", "trace metrics")


@intrinsic
def call_isr(typingctx, fn, state, inp, out):
    """``((void (*)(void *, const void *, void *)) fn)(state, inp, out)``: all four are
    int64 addresses."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [vp, vp, vp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(a, vp) for a in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, _nrt=False)
def closed_loop_kernel_c(
    k0, n, noise, sil, plant, sched, cfg, loop, scales, motion, cmd, dist, rec, bench
):
    """Advance the closed loop by ``n`` ISRs from ISR ``k0``, the ISR a C function.

    As ``rdc.sim.timeline.closed_loop_kernel`` (``noise``, ``plant`` ... ``dist``), with ``sil``
    (``Sil``) instead of the firmware record, ``rec`` a ``SilRecording`` and ``bench``
    receiving the inputs of ISRs 0 .. len(bench.i_fb) - 1.

    Parameters
    ----------
    k0 : int >= 0
        Index of the chunk's first ISR.
    n : int >= 0
        Number of ISRs.
    noise : ndarray of float64, shape (n, N, 2)
        The SIN/COS input noise of each sample of the chunk [V].
    sil : Sil
        The C ISR's function and state.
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
    rec : SilRecording
        The outputs (SI trace, the C ISR's state, metrics).
    bench : Bench
        Receives the inputs of ISRs 0 .. len(bench.i_fb) - 1.
    """
    n_s = sched.carrier.shape[1]
    adc_s = sil.adc[0]
    adc_c = sil.adc[1]
    si = sil.inp[0]
    si.adc_sin = adc_s.ctypes.data
    si.adc_cos = adc_c.ctypes.data
    si.n_samples = n_s
    si.adc_bits = cfg.adc_bits
    event_loop(
        k0,
        n,
        noise,
        sil.adc,
        (sil, bench),
        plant,
        sched,
        cfg,
        loop,
        scales,
        motion,
        cmd,
        dist,
        rec,
        _run_c_isr,
    )


@njit(cache=True, inline="always")
def _run_c_isr(k, keep, row, t_rec, t_ev, fw, adc_s, adc_c, cfg, loop, scales, cmd, rec):
    """One call of the C ISR (``fw = (sil, bench)``), its trace column (``keep``: at
    ``row``) and the metrics: the arithmetic of ``rdc.sim.timeline._run_isr`` on the ABI's
    outputs; ``rdc.sim.timeline.event_loop`` calls it at each period's last sample."""
    sil, bench = fw
    if cfg.prescribed != 0:
        vq = 0
        v_cmd_si = 0.0
        v_rpm = 0.0
    else:
        v_cmd_si = wave_si(cmd, t_ev)
        vq = velocity_reg(v_cmd_si, scales.vel_rad_s)
        v_rpm = wave(
            cmd.kind, t_ev, cmd.amplitude, cmd.frequency_hz, cmd.start_s, cmd.stop_s, cmd.rate
        )
    si = sil.inp[0]
    si.i_fb = loop.i_fb
    si.v_cmd = vq
    si.v_cmd_rpm = v_rpm
    si.isr_count = k
    if k < bench.i_fb.shape[0]:
        for j in range(adc_s.shape[0]):
            bench.adc[k, 0, j] = adc_s[j]
            bench.adc[k, 1, j] = adc_c[j]
        bench.i_fb[k] = loop.i_fb
        bench.v_cmd[k] = vq
        bench.v_rpm[k] = v_rpm
    so = sil.out[0]
    so.i_cmd = 0
    so.p_mech = 0
    so.v_est = 0
    so.faults = 0
    so.has_estimates = 0
    sil.counter[INDEX] = k  # read by the parent if the ISR never returns
    call_isr(sil.fn, sil.state, sil.inp.ctypes.data, sil.out.ctypes.data)
    ls = sil.lstate[0]
    if so.i_cmd < I_CMD_MIN or so.i_cmd > I_CMD_MAX:
        if ls.i_cmd_out_of_range == 0:
            ls.first_out_of_range = k
        ls.i_cmd_out_of_range += 1
    i_cmd = so.i_cmd * scales.cur_a
    ls.faults = so.faults
    ls.faults_or |= so.faults
    p_before = loop.p_mech_unwrap
    if so.has_estimates == 1:
        ls.n_estimates += 1
        loop.p_mech_unwrap += angle_diff(np.int64(so.p_mech), ls.p_mech_prev)
        ls.p_mech_prev = so.p_mech
        v_est = float(so.v_est) * scales.vel_rad_s
        p_est = p_before * scales.angle_rad_mech
    else:
        v_est = np.nan
        p_est = np.nan
    loop.pend2 = loop.pend1
    loop.pend1 = loop.pend0
    loop.pend0 = i_cmd
    # no err register: the tracking-error rms is not reported for C firmware
    accumulate(rec.metrics, t_rec, loop.omega, v_est if so.has_estimates == 1 else loop.omega, 0.0)
    if keep:
        record_columns(rec.trace, row, t_rec, loop, i_cmd, v_cmd_si, p_est, v_est)


@njit(cache=True, _nrt=False)
def replay_isrs(sil, bench, n):
    """Call the ISR on the first ``n`` recorded inputs (the timing of the ISR alone).

    Parameters
    ----------
    sil : Sil
        The C ISR's function and state.
    bench : Bench
        The recorded inputs.
    n : int >= 0
        Number of ISRs replayed.
    """
    si = sil.inp[0]
    so = sil.out[0]
    n_s = bench.adc.shape[2]
    row = n_s * 4
    base = bench.adc.ctypes.data
    si.n_samples = n_s
    for k in range(n):
        si.adc_sin = base + (2 * k) * row
        si.adc_cos = base + (2 * k + 1) * row
        si.i_fb = bench.i_fb[k]
        si.v_cmd = bench.v_cmd[k]
        si.v_cmd_rpm = bench.v_rpm[k]
        si.isr_count = k
        so.has_estimates = 0
        sil.counter[INDEX] = k
        call_isr(sil.fn, sil.state, sil.inp.ctypes.data, sil.out.ctypes.data)
