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
from numba import njit

from firmware_model.registers import ACC_LIMIT, STATE_DTYPE, STATE_FIELDS, VEL_LIMIT
from rdc.scenario import ScenarioError
from rdc.sim.range_reduce import (
    A_MAX,
    A_MAX_ISR,
    A_MIN,
    A_MIN_ISR,
    A_N,
    A_PREV,
    A_SAT,
    A_WRAPS,
    I32_MAX,
    I32_MIN,
    S_CLAMP,
    S_HI,
    S_LO,
    S_SHIFT,
    S_WORD,
    S_WRAP,
    WRAP_COUNTER,
    WRAP_INT32,
    _abs_bit_length,
    _extract32,
    _reduce,
    _scan32,
    _scan64,
)
from rdc.sim.timeline import _run_isr, event_loop

I16_MIN, I16_MAX = -(2**15), 2**15 - 1

# Register kinds: VALUE ranges are data dependent (a proposal applies); the others are set
# by the algorithm (wrapping angles, counters and indices, fractions, flags).
VALUE, WRAP, COUNTER, FRACTION, FLAGS = range(5)
KIND_NAMES = ("value", "wrapping angle", "counter", "fraction", "flags")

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

# ``Collector.spec`` and ``Collector.acc``: the columns ``S_*`` and ``A_*`` of
# ``rdc.sim.range_reduce``.  ``S_WORD``: the register's state word; ``S_SHIFT``: -1 for
# an int64 register (the whole word), else the int32's shift in it (0: the low half, 32:
# the high).
# ``Collector.fill``: [ISRs of the block so far, ISR index of its first].  ``buf``
# (N_WORDS * BLOCK): the state words of up to BLOCK ISRs, word j of ISR i at ``j * BLOCK +
# i`` (the ISR only copies its 28 words); ``flush`` then reduces each register's row in
# tight loops that vectorise (``rdc.sim.range_reduce``): a per-ISR pass over the
# registers with their branches cost ~1 us an ISR.  ``vals32``, ``mags``: int32 and int64 scratch.
BLOCK = 128
N_WORDS = STATE_DTYPE.itemsize // 8
Collector = namedtuple("Collector", "spec acc hist buf fill vals32 mags")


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


def _layout():
    """The parameter-free part of every collector's ``spec`` (the clamps that depend on
    the parameters apart) and the histogram's bins of each register."""
    spec = np.zeros((len(REG_NAMES), 6), np.int64)
    for r, name in enumerate(REG_NAMES):
        offset = STATE_DTYPE.fields[name][1]
        spec[r, S_WORD] = offset // 8
        # little endian: the int32 at byte 4 of a word is its high half
        spec[r, S_SHIFT] = -1 if container_bits(name) == 64 else 32 * ((offset % 8) // 4)
        if SPECS[name][0] == WRAP:
            spec[r, S_WRAP] = WRAP_INT32
        elif name == "isr_count":
            spec[r, S_WRAP] = WRAP_COUNTER
        lim = SPECS[name][1]
        if isinstance(lim, tuple):
            spec[r, S_CLAMP] = 1
            spec[r, S_LO], spec[r, S_HI] = lim
    return spec


_SPEC = _layout()
_BINS = tuple(1 + container_bits(name) for name in REG_NAMES)
_PARAM_CLAMPS = tuple((r, n) for r, n in enumerate(REG_NAMES) if isinstance(SPECS[n][1], str))


def new_collector(fw):
    """A reset collector for the firmware records ``fw`` (``rdc.sim.timeline.Firmware``).

    Parameters
    ----------
    fw : Firmware
        The firmware records.
    """
    spec = _SPEC.copy()
    for r, name in _PARAM_CLAMPS:
        spec[r, S_CLAMP] = 1
        spec[r, S_LO], spec[r, S_HI] = clamp_limits(name, fw.params)
    n = len(REG_NAMES)
    acc = np.zeros((n, 8), np.int64)
    acc[:, A_MIN] = np.iinfo(np.int64).max
    acc[:, A_MAX] = np.iinfo(np.int64).min
    w = fw.state_words[spec[:, S_WORD]]
    sh = spec[:, S_SHIFT]
    acc[:, A_PREV] = np.where(sh < 0, w, (w << (32 - np.maximum(sh, 0))) >> 32)
    return Collector(
        spec,
        acc,
        np.zeros((n, HIST_BINS), np.int64),
        np.zeros(N_WORDS * BLOCK, np.int64),
        np.zeros(2, np.int64),
        np.zeros(BLOCK, np.int32),
        np.zeros(BLOCK, np.int64),
    )


@njit(cache=True)
def abs_bit_length(x):
    """``_abs_bit_length`` callable from Python (tests).

    Parameters
    ----------
    x : int
        The value.
    """
    return _abs_bit_length(np.int64(x))


@njit(cache=True)
def flush(col, w64):
    """Reduce the block's ISRs into the running ranges; empties the buffer.

    Parameters
    ----------
    col : Collector
        The range collector.
    w64 : ndarray of int64
        The state words after the block's last ISR (not yet in the buffer).
    """
    m = col.fill[0]
    if m == 0:
        return
    _copy(col, w64, m - 1)  # the state after the block's last ISR
    k_first = col.fill[1]
    spec = col.spec
    acc = col.acc
    hist = col.hist
    mags = col.mags
    vals = col.vals32
    for r in range(spec.shape[0]):
        lo = spec[r, S_LO]
        hi = spec[r, S_HI]
        w = spec[r, S_WORD] * BLOCK
        row = col.buf[w : w + BLOCK]
        shift = spec[r, S_SHIFT]
        if shift < 0:
            scan = _scan64(row, m, mags, lo, hi, spec[r, S_CLAMP] != 0)
            _reduce(r, row, mags, m, k_first, spec, acc, hist[r], scan, 64)
        else:
            _extract32(row, shift, m, vals)
            scan = _scan32(vals, m, lo, hi, spec[r, S_CLAMP] != 0)
            _reduce(r, vals, mags, m, k_first, spec, acc, hist[r], scan, 32)
    col.fill[0] = 0


@njit(cache=True, inline="always")
def _copy(col, w64, i):
    """The state words ``w64`` into column ``i`` of the buffer."""
    buf = col.buf
    # Constant count and stride: unrolled, a load and a store a word (an unsigned index:
    # no test for a negative one, which costs numba's wraparound 5 instructions a word).
    base = np.uint64(i)
    for j in range(N_WORDS):
        buf[base + np.uint64(j * BLOCK)] = w64[j]


@njit(cache=True, inline="always")
def collect(col, w64, k):
    """Before ISR ``k``: buffer the registers of the state words ``w64`` after the
    previous ISR of the block (none before its first); ``flush`` adds the state after its
    last.

    The words are copied one ISR late: right after the ISR, its int32 registers are
    still in the store buffer as 4-byte stores, and an 8-byte load spanning two of them
    cannot be forwarded (it waits for both to reach the cache); by the next ISR the plant
    and the ADC have run and the stores are long written.

    Parameters
    ----------
    col : Collector
        The range collector.
    w64 : ndarray of int64
        The state words before ISR ``k``.
    k : int >= 0
        The ISR's index.
    """
    i = col.fill[0]
    if i == 0:
        col.fill[1] = k
    else:
        _copy(col, w64, i - 1)
    col.fill[0] = i + 1


@njit(cache=True, inline="always")
def _run_isr_ranges(k, keep, row, t_rec, t_ev, fw, adc_s, adc_c, cfg, loop, scales, cmd, rc):
    """The collector, then ``rdc.sim.timeline._run_isr`` (``rc``: ``(Recording,
    Collector)``)."""
    collect(rc[1], fw.state_words, k)
    _run_isr(k, keep, row, t_rec, t_ev, fw, adc_s, adc_c, cfg, loop, scales, cmd, rc[0])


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
        flush(col, fw.state_words)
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
    acc = col.acc.tolist()  # plain ints, one conversion
    hist = col.hist.tolist()
    n = acc[0][A_N] if len(REG_NAMES) else 0
    for r, name in enumerate(REG_NAMES):
        a = acc[r]
        regs[name] = {
            "min": a[A_MIN] if n else None,
            "max": a[A_MAX] if n else None,
            "min_isr": a[A_MIN_ISR] if n else None,
            "max_isr": a[A_MAX_ISR] if n else None,
            "saturations": a[A_SAT],
            "wraps": a[A_WRAPS],
            "hist": hist[r][: _BINS[r]],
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
