"""Range collection: every state register's extremes, clamps, wraps and bit histogram.

With ``run.ranges = true`` the driver runs ``ranges_kernel`` instead of
``rdc.sim.timeline.closed_loop_kernel``: the same event loop (``event_loop``, inlined)
with an ISR step that, after the firmware's ISR, adds the register state to a
``Collector`` -- at full ISR rate, whatever is recorded (``run.decimate``,
``run.record``).  The default kernel is not touched, so with ``run.ranges = false`` the
loop is the same machine code as without this module.

Per register (``firmware_model.registers.STATE_FIELDS``, in that order):

* ``min``, ``max`` [register LSB] and the ISR index where each was first reached;
* ``saturations``: ISRs where it sat at a clamp limit of its own (``SPECS``: the
  register's declared range where the firmware clamps it there; none otherwise);
* ``wraps``: for the wrapping angles, ISRs whose step crossed the int32 boundary
  (the int64 difference to the previous ISR outside int32); for ``isr_count``, steps down;
* ``hist``: ISR counts by bit length of the magnitude, ``hist[0]``: zero, ``hist[b]``:
  ``2^(b-1) <= |v| < 2^b`` (one bin per bit of the container, 33 for int32, 65 for int64).
"""

from collections import namedtuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from firmware_model.registers import ACC_LIMIT, STATE_DTYPE, STATE_FIELDS, VEL_LIMIT
from rdc.scenario import ScenarioError
from rdc.sim.timeline import _run_isr, event_loop

I32_MIN, I32_MAX = -(2**31), 2**31 - 1
I16_MIN, I16_MAX = -(2**15), 2**15 - 1

# Register kinds: VALUE ranges are data dependent (a proposal applies); the others are set
# by the algorithm (wrapping angles, counters and indices, fractions, flags).
VALUE, WRAP, COUNTER, FRACTION, FLAGS = range(5)
KIND_NAMES = ("value", "wrapping angle", "counter", "fraction", "flags")
# Wrap detection modes.
WRAP_NONE, WRAP_INT32, WRAP_COUNTER = range(3)

# name -> (kind, clamp) where clamp is None (no clamp of its own), a (lo, hi) pair, or
# "i_lim" / "i_int" (+-i_lim, +-i_lim << 16: from the parameters).
SPECS = {
    "isr_count": (COUNTER, None),
    "phase": (COUNTER, None),
    "adc_sin": (VALUE, (I16_MIN, I16_MAX)),
    "adc_cos": (VALUE, (I16_MIN, I16_MAX)),
    "dc_sin": (VALUE, (I32_MIN, I32_MAX)),
    "dc_cos": (VALUE, (I32_MIN, I32_MAX)),
    "sin_res": (VALUE, (I32_MIN, I32_MAX)),
    "cos_res": (VALUE, (I32_MIN, I32_MAX)),
    "amp2": (VALUE, (0, I32_MAX)),
    "pres": (WRAP, None),
    "cordic_mag": (VALUE, None),
    "err": (VALUE, (I32_MIN, I32_MAX)),
    "prd": (WRAP, None),
    "prd_frac": (FRACTION, None),
    "p_mech": (WRAP, None),
    "p_mech_rem": (FRACTION, None),
    "v_int": (VALUE, (-VEL_LIMIT, VEL_LIMIT)),
    "v_o": (VALUE, (-VEL_LIMIT, VEL_LIMIT)),
    "a_int": (VALUE, (-ACC_LIMIT, ACC_LIMIT)),
    "kpe_prev": (VALUE, None),
    "a_dist": (VALUE, (-ACC_LIMIT, ACC_LIMIT)),
    "a_dist_f": (VALUE, None),
    "a_ff": (VALUE, (-ACC_LIMIT, ACC_LIMIT)),
    "a_o": (VALUE, (-ACC_LIMIT, ACC_LIMIT)),
    "i_fb": (VALUE, (I16_MIN, I16_MAX)),
    "v_cmd": (VALUE, (-VEL_LIMIT, VEL_LIMIT)),
    "v_err": (VALUE, (I32_MIN, I32_MAX)),
    "i_p": (VALUE, (I32_MIN, I32_MAX)),
    "i_int": (VALUE, "i_int"),
    "i_dec": (VALUE, (I32_MIN, I32_MAX)),
    "i_cmd": (VALUE, "i_lim"),
    "vel_phase": (COUNTER, None),
    "faults": (FLAGS, None),
    "sat_adc": (COUNTER, None),
    "sat_demod": (COUNTER, None),
    "sat_vel": (COUNTER, None),
    "sat_acc": (COUNTER, None),
    "sat_cur": (COUNTER, None),
    "sin_demod": (VALUE, (I32_MIN, I32_MAX)),
    "cos_demod": (VALUE, (I32_MIN, I32_MAX)),
}
REG_NAMES = tuple(f[0] for f in STATE_FIELDS)
assert set(SPECS) == set(REG_NAMES), "every state register needs a range spec"
HIST_BINS = 65  # bit lengths 0..64 (int32 registers use 0..32)

# Columns of ``Collector.spec`` (settings) and ``Collector.acc`` (running state).
S_WORD, S_HALF, S_WRAP, S_CLAMP, S_LO, S_HI = range(6)
A_MIN, A_MAX, A_MIN_ISR, A_MAX_ISR, A_SAT, A_WRAPS, A_PREV, A_N = range(8)
# ``S_HALF``: the register is the whole int64 word (-1), its low (0) or high (1) int32.
# ``Collector.fill``: [rows in ``buf``, ISR index of its first row].
# ``buf`` (n_words, BLOCK): the state words of up to BLOCK ISRs, one column an ISR (the
# ISR only copies its words, ~30 stores; ``flush`` then reduces each register's row in
# tight loops: a per-ISR pass over 41 registers with their branches cost ~1 us an ISR).
BLOCK = 128
Collector = namedtuple("Collector", "spec acc hist buf fill vals")


def container_bits(name):
    """The register's container width [bit] (32 or 64).

    Parameters
    ----------
    name : str
        A state register's name.
    """
    return STATE_DTYPE.fields[name][0].itemsize * 8


def clamp_limits(name, params):
    """The register's own clamp ``(lo, hi)`` [LSB], or None; ``params``: PARAM_DTYPE.

    Parameters
    ----------
    name : str
        A state register's name.
    params : PARAM_DTYPE record
        The compiled firmware's parameters.
    """
    clamp = SPECS[name][1]
    if clamp == "i_lim":
        lim = int(params["i_lim"])
        return (-lim, lim)
    if clamp == "i_int":
        lim = int(params["i_lim"]) << 16
        return (-lim, lim)
    return clamp


def new_collector(fw):
    """A reset collector for the firmware records ``fw`` (``rdc.sim.timeline.Firmware``).

    Parameters
    ----------
    fw : Firmware
        The firmware records.
    """
    n = len(REG_NAMES)
    spec = np.zeros((n, 6), np.int64)
    acc = np.zeros((n, 8), np.int64)
    for r, name in enumerate(REG_NAMES):
        size = STATE_DTYPE.fields[name][0].itemsize
        offset = STATE_DTYPE.fields[name][1]
        spec[r, S_WORD] = offset // 8
        spec[r, S_HALF] = -1 if size == 8 else (offset % 8) // 4
        kind = SPECS[name][0]
        if kind == WRAP:
            spec[r, S_WRAP] = WRAP_INT32
        elif name == "isr_count":
            spec[r, S_WRAP] = WRAP_COUNTER
        lim = clamp_limits(name, fw.params)
        if lim is not None:
            spec[r, S_CLAMP] = 1
            spec[r, S_LO], spec[r, S_HI] = lim
        v = int(fw.state[name])
        acc[r, A_MIN] = np.iinfo(np.int64).max
        acc[r, A_MAX] = np.iinfo(np.int64).min
        acc[r, A_PREV] = v
    n_words = fw.state_words.shape[0]
    buf = np.zeros((n_words, BLOCK), np.int64)
    return Collector(
        spec,
        acc,
        np.zeros((n, HIST_BINS), np.int64),
        buf,
        np.zeros(2, np.int64),
        np.zeros(BLOCK, np.int64),
    )


@intrinsic
def _abs_bit_length(typingctx, x):
    """Bit length of ``|x|`` for an int64 (``|INT64_MIN|`` = 2^63: 64), one ``ctlz``."""
    if x != types.int64:
        return None

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        v = args[0]
        neg = builder.icmp_signed("<", v, ir.Constant(i64, 0))
        a = builder.select(neg, builder.sub(ir.Constant(i64, 0), v), v)
        lz = builder.ctlz(a, ir.Constant(ir.IntType(1), 0))
        return builder.sub(ir.Constant(i64, 64), lz)

    return types.int64(types.int64), codegen


@njit(cache=True)
def abs_bit_length(x):
    """``_abs_bit_length`` callable from Python (tests).

    Parameters
    ----------
    x : int
        The value.
    """
    return _abs_bit_length(np.int64(x))


@njit(cache=True, inline="always")
def _reduce(r, vals, m, k_first, spec, acc, h):
    """Add the ``m`` values ``vals`` of register ``r`` (from ISR ``k_first``)."""
    lo = spec[r, S_LO]
    hi = spec[r, S_HI]
    mn = acc[r, A_MIN]
    mx = acc[r, A_MAX]
    bmn = vals[0]
    bmx = vals[0]
    sat = 0
    for i in range(m):  # vectorizable: extremes and clamp count
        v = vals[i]
        bmn = min(bmn, v)
        bmx = max(bmx, v)
        sat += (v == lo) | (v == hi)
    if spec[r, S_CLAMP] != 0:
        acc[r, A_SAT] += sat
    if bmn < mn:
        for i in range(m):
            if vals[i] == bmn:
                acc[r, A_MIN] = bmn
                acc[r, A_MIN_ISR] = k_first + i
                break
    if bmx > mx:
        for i in range(m):
            if vals[i] == bmx:
                acc[r, A_MAX] = bmx
                acc[r, A_MAX_ISR] = k_first + i
                break
    if bmn == bmx:
        h[_abs_bit_length(bmn)] += m  # a constant block: one bin
    else:
        # runs of one bin counted in a register (h[b] += 1 an ISR chains through memory)
        b0 = _abs_bit_length(vals[0])
        run = 0
        for i in range(m):
            b = _abs_bit_length(vals[i])
            if b == b0:
                run += 1
            else:
                h[b0] += run
                b0 = b
                run = 1
        h[b0] += run
    wm = spec[r, S_WRAP]
    prev = acc[r, A_PREV]
    if wm == WRAP_INT32:
        wraps = 0
        for i in range(m):
            d = vals[i] - prev
            wraps += (d > I32_MAX) | (d < I32_MIN)
            prev = vals[i]
        acc[r, A_WRAPS] += wraps
    elif wm == WRAP_COUNTER:
        wraps = 0
        for i in range(m):
            wraps += vals[i] < prev
            prev = vals[i]
        acc[r, A_WRAPS] += wraps
    acc[r, A_PREV] = vals[m - 1]
    acc[r, A_N] += m


@njit(cache=True)
def flush(col):
    """Reduce the buffered ISRs into the running ranges; empties the buffer.

    Parameters
    ----------
    col : Collector
        The range collector.
    """
    m = col.fill[0]
    if m == 0:
        return
    k_first = col.fill[1]
    spec = col.spec
    acc = col.acc
    hist = col.hist
    buf = col.buf
    vals = col.vals
    for r in range(spec.shape[0]):
        row = buf[spec[r, S_WORD]]
        half = spec[r, S_HALF]
        if half < 0:
            for i in range(m):
                vals[i] = row[i]
        elif half == 0:
            for i in range(m):
                vals[i] = (row[i] << 32) >> 32
        else:
            for i in range(m):
                vals[i] = row[i] >> 32
        _reduce(r, vals, m, k_first, spec, acc, hist[r])
    col.fill[0] = 0


@njit(cache=True, inline="always")
def collect(col, w64, k):
    """Buffer the state words after ISR ``k`` (the caller flushes a full buffer).

    Parameters
    ----------
    col : Collector
        The range collector.
    w64 : ndarray of int64
        The state words after the ISR.
    k : int >= 0
        The ISR's index.
    """
    i = col.fill[0]
    if i == 0:
        col.fill[1] = k
    buf = col.buf
    for j in range(w64.shape[0]):
        buf[j, i] = w64[j]
    col.fill[0] = i + 1


@njit(cache=True, inline="always")
def _run_isr_ranges(k, keep, row, t_rec, t_ev, fw, adc_s, adc_c, cfg, loop, scales, cmd, rc):
    """``rdc.sim.timeline._run_isr`` then the collector (``rc``: ``(Recording, Collector)``)."""
    _run_isr(k, keep, row, t_rec, t_ev, fw, adc_s, adc_c, cfg, loop, scales, cmd, rc[0])
    collect(rc[1], fw.state_words, k)


# Compiled as closed_loop_kernel is (no reference counting: nothing here allocates).
@njit(cache=True, _nrt=False)
def ranges_kernel(k0, n, noise, col, fw, plant, sched, cfg, loop, scales, motion, cmd, dist, rec):
    """``closed_loop_kernel`` with the range collector ``col`` after every ISR.

    Parameters
    ----------
    k0 : int >= 0
        Index of the chunk's first ISR.
    n : int >= 0
        Number of ISRs.
    noise : ndarray of float64, shape (n, N, 2)
        The SIN/COS input noise of each sample of the chunk [V].
    col : Collector
        The range collector (:func:`new_collector`).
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
    # Blocks of BLOCK ISRs, each reduced after it (a call inside the event loop would cost
    # more than the reduction: LLVM must then reload the loop's records after each ISR).
    b = 0
    while b < n:
        m = min(BLOCK, n - b)
        event_loop(
            k0 + b,
            m,
            noise[b : b + m],
            fw.adc,
            fw,
            plant,
            sched,
            cfg,
            loop,
            scales,
            motion,
            cmd,
            dist,
            (rec, col),
            _run_isr_ranges,
        )
        flush(col)
        b += m


def finish(col):
    """The collected ranges as plain data: ``{"isr_count": n, "registers": {name: {min,
    max, min_isr, max_isr, saturations, wraps, hist}}}`` (integers, min/max in LSB; a
    register of a run of no ISR has min = max = None).

    Parameters
    ----------
    col : Collector
        The range collector (flushed here).
    """
    regs = {}
    n = int(col.acc[0, A_N]) if len(REG_NAMES) else 0
    for r, name in enumerate(REG_NAMES):
        a = col.acc[r]
        bins = 1 + container_bits(name)
        regs[name] = {
            "min": int(a[A_MIN]) if n else None,
            "max": int(a[A_MAX]) if n else None,
            "min_isr": int(a[A_MIN_ISR]) if n else None,
            "max_isr": int(a[A_MAX_ISR]) if n else None,
            "saturations": int(a[A_SAT]),
            "wraps": int(a[A_WRAPS]),
            "hist": [int(c) for c in col.hist[r, :bins]],
        }
    return {"isr_count": n, "registers": regs}


def collector_for(model, fw, firmware=None):
    """The collector of a run with ``run.ranges = true`` (else None); refused (exit 2) for
    the float twin and a C ISR (``firmware``), which have no fixed-point registers here.

    Parameters
    ----------
    model : rdc.sim.model.Model
        The built model.
    fw : Firmware
        Its firmware records.
    firmware : rdc.sil.build.FirmwareC, optional
        A C ISR in place of the model.
    """
    if not model.scenario["run"].get("ranges"):
        return None
    if firmware is not None:
        raise ScenarioError(
            "run.ranges",
            True,
            "false with --firmware-c",
            "is refused with --firmware-c: the C firmware's state is opaque to the "
            "emulator (no registers to collect); run the model without --firmware-c",
        )
    if model.reference:
        raise ScenarioError(
            "run.ranges",
            True,
            "false with --reference float",
            "is refused with --reference float: ranges are of the fixed-point registers",
        )
    return new_collector(fw)
