"""``rdc-emu cordic-table``: the measured accuracy of the firmware's CORDIC atan2.

``cordic_table()`` sweeps ``firmware_model.cordic`` against ``math.atan2`` for
every iteration count and formats the worst-case errors as a plain-text table.
"""

import math

import numpy as np
from numba import njit

from firmware_model.cordic import ATAN_TABLE, MAX_ITERATIONS, _atan2_cordic_kernel

# Binary-angle LSB per radian (2^32 counts per turn).
_LSB_PER_RAD = 2.0**31 / math.pi


@njit(cache=True)
def _angle_error_lsb(angle, y, x):
    """|angle - atan2(y, x)| in binary-angle LSB, wrapped to half a turn [LSB]."""
    e = np.float64(angle) - math.atan2(np.float64(y), np.float64(x)) * _LSB_PER_RAD
    if e >= 2.0**31:
        e -= 2.0**32
    elif e < -(2.0**31):
        e += 2.0**32
    return abs(e)


@njit(cache=True)
def _sweep_kernel(iterations, n_angles, radius, rand_y, rand_x, atan_table):
    """Worst |error| [LSB] of the CORDIC angle over a sweep (see atan2_error_sweep)."""
    worst = 0.0
    # The int32 corners and axis ends (INT32_MIN included).
    ends = (-(2**31), -(2**31) + 1, 0, 2**31 - 1)
    for yi in ends:
        for xi in ends:
            if xi == 0 and yi == 0:
                continue
            a, _m = _atan2_cordic_kernel(yi, xi, iterations, atan_table)
            worst = max(worst, _angle_error_lsb(a, yi, xi))
    for k in range(n_angles):
        th = 2.0 * math.pi * (k + 0.5) / n_angles
        x = min(max(math.floor(radius * math.cos(th) + 0.5), -(2.0**31)), 2.0**31 - 1)
        y = min(max(math.floor(radius * math.sin(th) + 0.5), -(2.0**31)), 2.0**31 - 1)
        xi = np.int64(x)
        yi = np.int64(y)
        if xi == 0 and yi == 0:
            continue
        a, _m = _atan2_cordic_kernel(yi, xi, iterations, atan_table)
        worst = max(worst, _angle_error_lsb(a, yi, xi))
    for j in range(rand_y.size):
        yi = np.int64(rand_y[j])
        xi = np.int64(rand_x[j])
        if xi == 0 and yi == 0:
            continue
        a, _m = _atan2_cordic_kernel(yi, xi, iterations, atan_table)
        worst = max(worst, _angle_error_lsb(a, yi, xi))
    return worst


def atan2_error_sweep(iterations, n_angles=4096, radius=2.0**31 - 1, n_random=0, seed=1):
    """Worst-case CORDIC angle error against ``math.atan2`` over a sweep.

    Parameters
    ----------
    iterations : int
        CORDIC iterations, 1..30.
    n_angles : int >= 0
        Number of equally spaced angles (sector centres ``2*pi*(k + 1/2)/n``)
        on a circle of ``radius``; the inputs are the rounded integer points.
    radius : float > 0
        Circle radius [input counts], at most 2^31 - 1 for int32 inputs
        (full scale); e.g. 2^14 for Q15-range amplitude.
    n_random : int >= 0
        Number of additional uniformly random int32 ``(y, x)`` pairs.  The 15
        combinations of INT32_MIN, INT32_MIN + 1, 0 and INT32_MAX (not both 0)
        are always included.
    seed : int
        Seed of the random pairs (``numpy.random.default_rng``).

    Returns
    -------
    float
        Worst ``|angle - atan2(y, x) * 2^31 / pi|`` [binary-angle LSB], the
        reference being the exact angle of the integer inputs.
    """
    rng = np.random.default_rng(int(seed))
    ry = rng.integers(-(2**31), 2**31, int(n_random), dtype=np.int64)
    rx = rng.integers(-(2**31), 2**31, int(n_random), dtype=np.int64)
    return _sweep_kernel(int(iterations), int(n_angles), float(radius), ry, rx, ATAN_TABLE)


def cordic_table(n_angles=4096, n_random=4096):
    """The measured worst-case CORDIC angle error per iteration count, as a text table.

    Parameters
    ----------
    n_angles : int > 0
        Angles per sweep circle (full scale and radius 2^14).
    n_random : int >= 0
        Random full-range int32 pairs per iteration count.

    Returns
    -------
    str
        Aligned plain-text table: iterations, worst error at full scale (sweep
        plus random pairs) in LSB, degrees and arc-seconds, effective bits
        (31 - log2(worst LSB)), and the worst error at radius 2^14 in LSB.
    """
    deg_per_lsb = 360.0 / 2.0**32
    head = (
        f"{'iter':>4}  {'worst [LSB]':>14}  {'worst [deg]':>12}  {'worst [arcsec]':>14}"
        f"  {'eff bits':>8}  {'|v|=2^14 [LSB]':>14}"
    )
    lines = [
        "CORDIC atan2 (firmware_model.cordic): worst-case angle error vs math.atan2",
        f"binary angle: 2^32 counts per turn, 1 LSB = {deg_per_lsb * 3600.0:.6f} arcsec",
        f"inputs: {n_angles} angles at |v| = 2^31 - 1, {n_random} random int32 pairs and the",
        f"int32 corners; last column: {n_angles} angles at |v| = 2^14 (Q15-range amplitude)",
        "",
        head,
        "-" * len(head),
    ]
    for n in range(1, MAX_ITERATIONS + 1):
        full = atan2_error_sweep(n, n_angles, 2.0**31 - 1, n_random, seed=n)
        small = atan2_error_sweep(n, n_angles, 2.0**14, 0)
        bits = 31.0 - math.log2(full) if full > 0 else float("inf")
        lines.append(
            f"{n:>4}  {full:>14.2f}  {full * deg_per_lsb:>12.3e}  "
            f"{full * deg_per_lsb * 3600.0:>14.3e}  {bits:>8.2f}  {small:>14.2f}"
        )
    lines += [
        "",
        "About one bit per iteration up to ~25 iterations; it stops improving at 29-30",
        "(a few LSB, ~28 effective bits) where the rounding of the 32-bit angle table and",
        "the floor in each >> i dominate. Effective bits = 31 - log2(worst LSB).",
    ]
    return "\n".join(lines)
