/*
 * qmath.h -- fixed-point primitives of the firmware (C twin of qmath.py).
 *
 * Conventions (as in qmath.py)
 * ----------------------------
 * Arguments and results are int64_t holding a value in the stated range;
 * every multiply is done in int64_t and every intermediate is bounded well
 * inside int64_t by the input ranges (stated per call site), so no signed
 * overflow can occur.  Narrowing to an int32_t register is an explicit cast
 * of a value already known to be in range (always well defined).
 *
 * What C leaves undefined or implementation-defined, and how it is avoided
 * -----------------------------------------------------------------------
 * - Right shift of a negative value is implementation-defined (C99 6.5.7p5).
 *   The firmware needs floor (what an arithmetic shift gives), so every right
 *   shift of a possibly negative value goes through fw_asr64(), which only
 *   ever shifts non-negative values:  x >= 0 ? x >> n : -1 - ((-1 - x) >> n).
 *   For x < 0, -1 - x = |x| - 1 is >= 0 and cannot overflow, and
 *   -1 - floor((|x| - 1) / 2^n) = floor(x / 2^n) exactly.  It is correct on
 *   any conforming compiler (not only two's complement ones), and GCC, Clang
 *   and armcc compile it to a single arithmetic shift instruction.
 * - Left shift of a negative value is undefined (C99 6.5.7p4): fw_shl64()
 *   multiplies by 2^n instead (defined while the product fits, which every
 *   caller guarantees).
 * - Shift counts must be in 0..63: the gains' shifts come from parameter
 *   registers, which fw_check_params() (runner.c) validates before any ISR.
 * - Signed overflow is undefined: additions of two int32 values are done in
 *   int64_t; int64_t sums are bounded by the register limits (2^46) and the
 *   gain products (2^62).  Wrap-around (binary angles) is done by fw_wrap32()
 *   with unsigned arithmetic and a comparison, never by overflowing.
 * - Conversion of an out-of-range value to a signed type is
 *   implementation-defined (C99 6.3.1.3p3): it never happens; fw_wrap32()
 *   builds the wrapped value arithmetically.
 * - -INT32_MIN: all negations of int32 values happen in int64_t, and the
 *   saturating negations (CMSIS __QSUB(0, v)) are explicit.
 * - C's '/' truncates while the model (numba '//') floors: fw_floordiv64().
 */
#ifndef FW_QMATH_H
#define FW_QMATH_H

#include <stdint.h>

#define FW_INT16_MIN INT64_C(-32768)
#define FW_INT16_MAX INT64_C(32767)
#define FW_INT32_MIN (-INT64_C(2147483647) - 1)
#define FW_INT32_MAX INT64_C(2147483647)

/*
 * Floor (arithmetic) right shift: floor(x / 2^n).
 * Scaling and overflow: any int64_t x, n in 0..63; output in x's format with
 * n fewer fractional bits; rounds towards -inf (floor); no saturation, cannot
 * overflow (only non-negative values are shifted).
 */
static inline int64_t fw_asr64(int64_t x, int32_t n)
{
    if (x >= 0) {
        return x >> n;
    }
    return -1 - ((-1 - x) >> n);
}

/*
 * Left shift as a multiply: x * 2^n for any sign of x.
 * Scaling and overflow: x int64_t of either sign, n in 0..62 (2^n is formed
 * as an int64_t constant, so n = 63 would overflow); output x * 2^n, the same
 * value with n more fractional bits (e.g. Q15 -> Q31 for n = 16).  Exact: no
 * rounding, no saturation, no wrap.  Precondition: |x| * 2^n < 2^63, which
 * every caller guarantees (outside it the multiply is signed overflow,
 * undefined).
 */
static inline int64_t fw_shl64(int64_t x, int32_t n)
{
    return x * (INT64_C(1) << n);
}

/*
 * Saturate to int16 / int32 (clamp), as qmath.py sat16 / sat32.
 * Scaling and overflow: any int64_t in; output the same value (same Q format,
 * same scale) clamped to [-32768, 32767] (fw_sat16) or [-2^31, 2^31 - 1]
 * (fw_sat32).  No rounding; saturates, never wraps.
 */
static inline int64_t fw_sat16(int64_t x)
{
    if (x > FW_INT16_MAX) {
        return FW_INT16_MAX;
    }
    if (x < FW_INT16_MIN) {
        return FW_INT16_MIN;
    }
    return x;
}

static inline int64_t fw_sat32(int64_t x)
{
    if (x > FW_INT32_MAX) {
        return FW_INT32_MAX;
    }
    if (x < FW_INT32_MIN) {
        return FW_INT32_MIN;
    }
    return x;
}

/*
 * Two's-complement wrap to int32 (what a (int32_t) cast does on a two's
 * complement target), computed without implementation-defined conversions.
 * Scaling and overflow: any int64_t in; out in [-2^31, 2^31 - 1] congruent
 * modulo 2^32, same scale.  No rounding; wraps, never saturates.
 */
static inline int64_t fw_wrap32(int64_t x)
{
    uint64_t u = (uint64_t)x & UINT64_C(0xFFFFFFFF); /* modulo 2^64, then 2^32 */
    if (u >= UINT64_C(0x80000000)) {
        return (int64_t)u - INT64_C(0x100000000);
    }
    return (int64_t)u;
}

/*
 * Two's-complement wrap to int16 (a (q15_t) cast; cmsis.py wrap16), computed
 * with unsigned arithmetic, without implementation-defined conversions.
 * Scaling and overflow: any int64_t in; out in [-32768, 32767] congruent
 * modulo 2^16, same scale.  No rounding; wraps, never saturates.
 */
static inline int64_t fw_wrap16(int64_t x)
{
    uint64_t u = (uint64_t)x & UINT64_C(0xFFFF);
    if (u >= UINT64_C(0x8000)) {
        return (int64_t)u - INT64_C(0x10000);
    }
    return (int64_t)u;
}

/*
 * Saturating Q31 addition a + b / subtraction a - b, bit-exact with
 * arm_add_q31 / arm_sub_q31 (qmath.py add_q31 / sub_q31).
 * Scaling and overflow: inputs Q31 (int32 range); exact sum / difference in
 * int64 (|.| <= 2^32, cannot overflow); no rounding; output Q31 saturated to
 * [-2^31, 2^31 - 1], never wraps.
 */
static inline int64_t fw_add_q31(int64_t a, int64_t b)
{
    return fw_sat32(a + b);
}

static inline int64_t fw_sub_q31(int64_t a, int64_t b)
{
    return fw_sat32(a - b);
}

/*
 * Q31 x Q31 -> Q31 multiply, bit-exact with arm_mult_q31:
 * sat31((a * b) >> 32) << 1.
 * Scaling and overflow: inputs int32 range, product < 2^62 in int64, floor
 * shift, saturated to [-2^30, 2^30 - 1], doubled (result even).
 */
static inline int64_t fw_mul_q31(int64_t a, int64_t b)
{
    int64_t p = fw_asr64(a * b, 32);
    if (p > INT64_C(1073741823)) {
        p = INT64_C(1073741823);
    } else if (p < INT64_C(-1073741824)) {
        p = INT64_C(-1073741824);
    }
    return p * 2;
}

/*
 * Right shift by n with round half up: floor((x + 2^(n-1)) / 2^n).
 * Scaling and overflow: |x| < 2^62, n in 0..62 (x itself for n == 0); output
 * x's format with n fewer fractional bits; x + 2^(n-1) < 2^63 cannot
 * overflow; rounds to nearest, ties towards +inf; no saturation (the caller
 * saturates to its register).
 */
static inline int64_t fw_shr_round(int64_t x, int32_t n)
{
    if (n == 0) {
        return x;
    }
    return fw_asr64(x + (INT64_C(1) << (n - 1)), n);
}

/*
 * Two's-complement wrapping int64 subtraction a - b (what numba's int64
 * arithmetic does on overflow), computed in uint64_t (modular, defined) and
 * converted back without implementation-defined conversions.
 * Scaling and overflow: any int64_t in, same scale out; exact whenever a - b
 * fits int64_t, else wraps modulo 2^64; no rounding, never saturates.
 */
static inline int64_t fw_sub_wrap64(int64_t a, int64_t b)
{
    uint64_t u = (uint64_t)a - (uint64_t)b;
    if (u > (uint64_t)INT64_MAX) {
        return -(int64_t)(~u) - 1; /* ~u <= INT64_MAX */
    }
    return (int64_t)u;
}

/*
 * Wrapped difference of two binary angles a - b (qmath.py angle_diff).
 * Scaling and overflow: inputs binary angles, 2^32 counts per turn (int32
 * range, 1 LSB = 2 pi / 2^32 rad); exact difference in int64 (|a - b| < 2^32),
 * then fw_wrap32: output in [-2^31, 2^31 - 1], i.e. [-pi, pi).  No rounding;
 * wraps by design (angles are modulo one turn), never saturates.
 */
static inline int64_t fw_angle_diff(int64_t a, int64_t b)
{
    return fw_wrap32(a - b);
}

/*
 * Floor division num / den for den > 0 (Python's and numba's '//').
 * C99 '/' truncates towards zero; when the remainder is non-zero and num is
 * negative the truncated quotient is one above the floor.
 * Scaling and overflow: any int64_t num, den in 1..INT64_MAX; rounds towards
 * -inf (floor); cannot overflow, no saturation.
 */
static inline int64_t fw_floordiv64(int64_t num, int64_t den)
{
    int64_t q = num / den;
    if ((num % den) != 0 && num < 0) {
        q -= 1;
    }
    return q;
}

#endif /* FW_QMATH_H */
