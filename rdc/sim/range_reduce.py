"""The reduction of a block of buffered register values (``rdc.sim.ranges.flush``): each
register's extremes, clamp count, wraps and bit-length histogram, in tight loops that
vectorise (an int32 register in int32 lanes, 8 an AVX2 vector).

The histogram is counted without a per-value branch or a per-value store: for a block
whose nonzero magnitudes lie in the bins ``lo .. hi``, one branch-free pass per bin
boundary counts ``|v| < 2^b`` (``_histogram``).  Bit lengths come from one ``ctlz``
(``_abs_bit_length``).
"""

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

I32_MIN, I32_MAX = -(2**31), 2**31 - 1
# Wrap detection modes.
WRAP_NONE, WRAP_INT32, WRAP_COUNTER = range(3)
# Columns of ``Collector.spec`` (settings) and ``Collector.acc`` (running state).
S_WORD, S_SHIFT, S_WRAP, S_CLAMP, S_LO, S_HI = range(6)
A_MIN, A_MAX, A_MIN_ISR, A_MAX_ISR, A_SAT, A_WRAPS, A_PREV, A_N = range(8)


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


# A block whose nonzero magnitudes span more bins than this is counted one value at a
# time (~9 instructions a value); a narrower one by thresholds (one vectorised pass over
# the block per bin boundary: ~0.45 instructions a value for int32, ~0.7 for int64).
MAX_PASSES = 16


@njit(cache=True, inline="always")
def _extract32(row, shift, m, vals):
    """The ``m`` values of an int32 register from its words ``row`` (``shift``: 0 for
    the low half, 32 for the high) into ``vals`` (int32).

    Scaling and overflow: its own 32 bits, exact (``(w << 32) >> 32`` or ``w >> 32``,
    then int32).  A loop of its own, which vectorises (with the scan it does not).
    """
    if shift == 0:
        for i in range(m):
            vals[i] = np.int32((row[i] << 32) >> 32)
    else:
        for i in range(m):
            vals[i] = np.int32(row[i] >> 32)


@njit(cache=True, inline="always")
def _scan32(vals, m, lo, hi, clamped):
    """The extremes of the ``m`` values ``vals`` of an int32 register: ``(min, max,
    smallest nonzero |v| - 1, zeros, clamp count)``; ``lo``/``hi``: its clamp, counted if
    ``clamped``.

    Scaling and overflow: the register's own LSB in int32 lanes (8 an AVX2 vector: the
    loops vectorise; int32 counts, no ``|`` of booleans, which would not); every clamp of
    an int32 register is an int32.  ``(|v| - 1) & INT32_MAX`` maps 0 to ``INT32_MAX``,
    above every nonzero magnitude less one (all zero leaves ``INT32_MAX``);
    ``|INT32_MIN|`` wraps to ``INT32_MIN``, the caller sees it as the minimum.
    """
    lo = np.int32(lo)
    hi = np.int32(hi)
    one = np.int32(1)
    bmn = np.int32(I32_MAX)
    bmx = np.int32(I32_MIN)
    anz = np.int32(I32_MAX)
    zeros = np.int32(0)
    sat = np.int32(0)
    if clamped:
        for i in range(m):
            v = vals[i]
            bmn = min(bmn, v)
            bmx = max(bmx, v)
            anz = min(anz, np.int32(np.int32(np.int32(abs(v)) - one) & np.int32(I32_MAX)))
            zeros = np.int32(zeros + np.int32(v == np.int32(0)))
            sat = np.int32(sat + np.int32(v == lo) + np.int32(v == hi))
    else:
        for i in range(m):
            v = vals[i]
            bmn = min(bmn, v)
            bmx = max(bmx, v)
            anz = min(anz, np.int32(np.int32(np.int32(abs(v)) - one) & np.int32(I32_MAX)))
            zeros = np.int32(zeros + np.int32(v == np.int32(0)))
    return np.int64(bmn), np.int64(bmx), np.int64(anz), np.int64(zeros), np.int64(sat)


@njit(cache=True, inline="always")
def _scan64(row, m, mags, lo, hi, clamped):
    """:func:`_scan32` for an int64 register; its magnitudes into ``mags``.

    Scaling and overflow: exact in int64; ``|INT64_MIN|`` wraps to ``INT64_MIN`` (seen as
    the minimum by the caller); ``(|v| - 1) & INT64_MAX`` as in :func:`_scan32`.
    """
    imax = np.iinfo(np.int64).max
    bmn = imax
    bmx = np.iinfo(np.int64).min
    anz = imax
    zeros = 0
    sat = 0
    if clamped:
        for i in range(m):
            v = row[i]
            bmn = min(bmn, v)
            bmx = max(bmx, v)
            s = v >> 63
            a = (v ^ s) - s
            mags[i] = a
            anz = min(anz, (a - 1) & imax)
            zeros += v == 0
            sat += (v == lo) + (v == hi)
    else:
        for i in range(m):
            v = row[i]
            bmn = min(bmn, v)
            bmx = max(bmx, v)
            s = v >> 63
            a = (v ^ s) - s
            mags[i] = a
            anz = min(anz, (a - 1) & imax)
            zeros += v == 0
    return bmn, bmx, anz, zeros, sat


@njit(cache=True, inline="always")
def _below32(row, m, b):
    """The count of the ``m`` int32 values ``row`` of magnitude below ``2^b`` (``b <=
    30``).

    Scaling and overflow: int32 magnitude, threshold and count (``m`` <= BLOCK), so the
    loop runs in int32 lanes; no ``INT32_MIN`` here (the caller counts a block holding it
    value by value).
    """
    t = np.int32(np.int32(1) << b)
    c = np.int32(0)
    for i in range(m):
        c = np.int32(c + (abs(row[i]) < t))
    return np.int64(c)


@njit(cache=True, inline="always")
def _below64(mags, m, b):
    """The count of the ``m`` int64 magnitudes ``mags`` below ``2^b`` (``b <= 62``).

    Scaling and overflow: int64 threshold and count; exact.
    """
    t = np.int64(1) << b
    c = 0
    for i in range(m):
        c += mags[i] < t
    return c


@njit(cache=True, inline="always")
def _histogram(row, mags, m, scan, width, h):
    """Add the bit lengths of the ``m`` values ``row`` (of a ``width``-bit container;
    ``mags``: their magnitudes for int64; ``scan``: their extremes) to ``h``.

    The zeros go to ``h[0]``; every other value lies in the bins ``lo`` (the bit length
    of the smallest nonzero magnitude) .. ``hi`` (of the largest).  One bin: ``h[lo] +=
    m - zeros``.  A few: ``C(b)``, the count of ``|v| < 2^b`` (zeros included: bit
    length <= b), is one branch-free pass that vectorises, and ``h[b] += C(b) - C(b -
    1)`` for ``b = lo .. hi`` (``C(lo - 1)`` = zeros, ``C(hi) = m``).  Many, or the
    container's most negative value in the block (magnitude ``2^(width-1)``, no
    threshold above it): one value at a time (``ctlz``).

    Scaling and overflow: thresholds ``2^b`` for ``b < hi <= width - 1`` fit; counts <=
    ``m``.
    """
    bmn, bmx, anz, zeros = scan[0], scan[1], scan[2], scan[3]
    if bmn == -(np.int64(1) << (width - 1)):
        hi = width  # its magnitude wrapped (and no threshold above it)
    else:
        hi = _abs_bit_length(max(abs(bmn), abs(bmx)))
    lo = _abs_bit_length(anz + 1)  # all zero: anz + 1 = 2^(width-1) (hi = 0 then)
    if hi == width or hi - lo > MAX_PASSES:
        for i in range(m):
            h[_abs_bit_length(np.int64(row[i]))] += 1
        return
    h[0] += zeros
    if zeros == m:
        return
    if lo == hi:
        h[lo] += m - zeros
        return
    below = zeros
    for b in range(lo, hi):
        if width == 32:
            c = _below32(row, m, b)
        else:
            c = _below64(mags, m, b)
        h[b] += c - below
        below = c
    h[hi] += m - below


@njit(cache=True, inline="always")
def _first(row, m, x):
    """The first index of ``x`` in the ``m`` values ``row`` (``m`` if none).

    Branch-free (it vectorises): a new extreme of a rising register is at the end of
    the block, where an early-exit search would walk the whole block value by value.
    """
    idx = m
    for i in range(m):
        idx = min(idx, i if row[i] == x else m)
    return idx


@njit(cache=True, inline="always")
def _reduce(r, row, mags, m, k_first, spec, acc, h, scan, width):
    """Add the ``m`` values ``row`` of register ``r`` (from ISR ``k_first``; ``scan``:
    their extremes, ``_scan32``/``_scan64``) to its running ranges; ``width``: the
    container's [bit].

    Scaling and overflow: values in the register's LSB, widened to int64 for the
    extremes and the steps between ISRs (an int32 step cannot overflow int64); counts <=
    ``m``.
    """
    bmn = scan[0]
    bmx = scan[1]
    if spec[r, S_CLAMP] != 0:
        acc[r, A_SAT] += scan[4]
    if bmn < acc[r, A_MIN]:
        acc[r, A_MIN] = bmn
        acc[r, A_MIN_ISR] = k_first + _first(row, m, bmn)
    if bmx > acc[r, A_MAX]:
        acc[r, A_MAX] = bmx
        acc[r, A_MAX_ISR] = k_first + _first(row, m, bmx)
    _histogram(row, mags, m, scan, width, h)
    wm = spec[r, S_WRAP]
    prev = acc[r, A_PREV]
    if wm == WRAP_INT32:
        wraps = 0
        for i in range(m):
            v = np.int64(row[i])
            d = v - prev
            wraps += (d > I32_MAX) | (d < I32_MIN)
            prev = v
        acc[r, A_WRAPS] += wraps
    elif wm == WRAP_COUNTER:
        wraps = 0
        for i in range(m):
            v = np.int64(row[i])
            wraps += v < prev
            prev = v
        acc[r, A_WRAPS] += wraps
    acc[r, A_PREV] = row[m - 1]
    acc[r, A_N] += m
