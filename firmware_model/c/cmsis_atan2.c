/*
 * cmsis_atan2.c -- ports of arm_atan2_q31 / arm_atan2_q15 (C twin of
 * cmsis.py).  The CMSIS originals rely on arithmetic right shifts of negative
 * values and on __QSUB / __SSAT; here every shift of a possibly negative
 * value is fw_asr64 (floor), and the saturations are explicit.
 */
#include "cmsis_atan2.h"

#include "fw_types.h"
#include "qmath.h"

/*
 * __CLZ((uint32_t)v): leading zeros, 32 for 0 (as ARM hardware and CMSIS
 * none.h; cmsis.py clz32).  On a Cortex-M use the CLZ instruction (__CLZ).
 * Scaling and overflow: input any uint32_t (the caller's value cast to
 * uint32_t, i.e. taken modulo 2^32); output an integer count in 0..32.  The
 * shifts are unsigned and the value stays below 2^32: no rounding, nothing
 * saturates, wraps or overflows.
 */
static int64_t clz32(uint32_t u)
{
    int64_t n = 0;
    if (u == 0U) {
        return 32;
    }
    while (u < UINT32_C(0x80000000)) {
        u <<= 1; /* unsigned: well defined */
        n++;
    }
    return n;
}

/*
 * Saturating negation (__QSUB(0, v) / __QSUB16(0, v); cmsis.py _neg_sat32 /
 * _neg_sat16).
 * Scaling and overflow: input int32 (neg_sat32) / int16 (neg_sat16) range held
 * in int64_t; output the same range and scale.  -INT32_MIN saturates to
 * INT32_MAX, -INT16_MIN to INT16_MAX; every other value is negated exactly
 * (in int64_t, no overflow).  No rounding, never wraps.
 */
static int64_t neg_sat32(int64_t v)
{
    return (v == FW_INT32_MIN) ? FW_INT32_MAX : -v;
}

static int64_t neg_sat16(int64_t v)
{
    return (v == FW_INT16_MIN) ? FW_INT16_MAX : -v;
}

/*
 * arm_divide_q31 (cmsis.py divide_q31): num/den ~= quot * 2^shift / 2^31.
 * Scaling and overflow: inputs int32 range (any Q format, the same for both),
 * held in int64_t.  Saturating abs (neg_sat32: INT32_MIN -> INT32_MAX), then
 * temp = (|num| << 31) / |den| in int64_t (fw_shl64 of a value >= 0, at most
 * 2^62 - 2^31); both operands are >= 0, so C's truncating '/' equals floor.
 * shift = 32 - clz32(temp >> 31) when positive, else 0, and temp >> shift
 * (non-negative, floor); the sign is re-applied and the quotient wrapped to
 * int32 (fw_wrap32 for the (q31_t) cast; never active: temp < 2^31 after the
 * normalisation).  Output quot int32 range (Q31 mantissa), shift 0..31.
 * den == 0 gives INT32_MIN/INT32_MAX with shift 0, like CMSIS (which also
 * returns ARM_MATH_NANINF).
 */
static void divide_q31(int64_t num, int64_t den, int64_t *quot, int64_t *shift)
{
    int negative = (num < 0) != (den < 0);
    int64_t temp;
    int64_t sh;
    if (den == 0) {
        *quot = negative ? FW_INT32_MIN : FW_INT32_MAX;
        *shift = 0;
        return;
    }
    if (num < 0) {
        num = neg_sat32(num);
    }
    if (den < 0) {
        den = neg_sat32(den);
    }
    temp = fw_shl64(num, 31) / den; /* non-negative operands */
    sh = 32 - clz32((uint32_t)(temp >> 31)); /* temp >> 31 <= 2^31 - 1 */
    if (sh > 0) {
        temp = temp >> sh; /* temp >= 0 */
    } else {
        sh = 0;
    }
    if (negative) {
        temp = -temp;
    }
    *quot = fw_wrap32(temp);
    *shift = sh;
}

/*
 * arm_divide_q15 (cmsis.py divide_q15): num/den ~= quot * 2^shift / 2^15.
 * Scaling and overflow: inputs int16 range, held in int64_t.  Saturating abs
 * (neg_sat16: INT16_MIN -> INT16_MAX), then temp = (|num| << 15) / |den|, an
 * int32 in the CMSIS C (at most 2^30 - 2^15, no overflow; computed here in
 * int64_t), truncating '/' on non-negative operands, i.e. floor.
 * shift = 17 - clz32(temp) when positive, else 0, and temp >> shift
 * (non-negative, floor); the sign is re-applied and the quotient wrapped to
 * int16 (fw_wrap16 for the (q15_t) cast; never active: temp < 2^15 after the
 * normalisation).  Output quot int16 range (Q15 mantissa), shift 0..15.
 * den == 0 gives INT16_MIN/INT16_MAX (-32768/32767) with shift 0, like CMSIS.
 */
static void divide_q15(int64_t num, int64_t den, int64_t *quot, int64_t *shift)
{
    int negative = (num < 0) != (den < 0);
    int64_t temp;
    int64_t sh;
    if (den == 0) {
        *quot = negative ? FW_INT16_MIN : FW_INT16_MAX;
        *shift = 0;
        return;
    }
    if (num < 0) {
        num = neg_sat16(num);
    }
    if (den < 0) {
        den = neg_sat16(den);
    }
    temp = fw_shl64(num, 15) / den; /* non-negative operands */
    sh = 17 - clz32((uint32_t)temp); /* 0 <= temp < 2^30 */
    if (sh > 0) {
        temp = temp >> sh;
    } else {
        sh = 0;
    }
    if (negative) {
        temp = -temp;
    }
    *quot = fw_wrap16(temp);
    *shift = sh;
}

/*
 * arm_atan_limited_q31 (cmsis.py _atan_limited_q31): Horner polynomial
 * atan(r) for r in [0, 1].
 * Scaling and overflow: input r Q31 in [0, 2^31 - 1]; coefs the
 * FW_ATAN2_Q31_NCOEF Q31 coefficients (atan2_coefs_q31).  Accumulator int64_t
 * (q63_t): each step acc = fw_asr64(r * acc, 31) (floor) + coef.  For r in
 * [0, 1] the accumulator stays below 2^32 in magnitude, so the product stays
 * below 2^63 (the big-int oracle tests/ref_cmsis.py asserts that no int64
 * operation overflows).  Output fw_asr64(acc, 2) (floor) as Q2.29 radians,
 * saturated to int32 (clip_q63_to_q31, never active).
 */
static int64_t atan_limited_q31(int64_t r, const int32_t *coefs)
{
    int64_t acc = coefs[FW_ATAN2_Q31_NCOEF - 1];
    int32_t i;
    for (i = 1; i < FW_ATAN2_Q31_NCOEF; i++) {
        acc = fw_asr64(r * acc, 31);
        acc = acc + coefs[FW_ATAN2_Q31_NCOEF - 1 - i];
    }
    return fw_sat32(fw_asr64(acc, 2)); /* clip_q63_to_q31 */
}

/*
 * arm_atan_limited_q15 (cmsis.py _atan_limited_q15): Horner polynomial
 * atan(r) for r in [0, 1].
 * Scaling and overflow: input r Q15 in [0, 32767]; coefs the
 * FW_ATAN2_Q15_NCOEF Q15 coefficients (atan2_coefs_q15).  Accumulator int32
 * as in the CMSIS C (held in int64_t): each step acc = fw_asr64(r * acc, 15)
 * (floor) + coef, the product and the sum wrapped to 32 bits with fw_wrap32
 * like the C int32 arithmetic (the product stays below 2^31, so the wraps
 * never fire; the oracle asserts it).  Output fw_asr64(acc, 2) (floor) as
 * Q2.13 radians, saturated to int16 (__SSAT(., 16)).
 */
static int64_t atan_limited_q15(int64_t r, const int16_t *coefs)
{
    int64_t acc = coefs[FW_ATAN2_Q15_NCOEF - 1];
    int32_t i;
    for (i = 1; i < FW_ATAN2_Q15_NCOEF; i++) {
        acc = fw_asr64(fw_wrap32(r * acc), 15);
        acc = fw_wrap32(acc + coefs[FW_ATAN2_Q15_NCOEF - 1 - i]);
    }
    return fw_sat16(fw_asr64(acc, 2)); /* __SSAT(., 16) */
}

/*
 * arm_atan_q31 (cmsis.py _atan_q31): atan of y/x in [-pi/2, pi/2] (Q2.29),
 * quadrant by signs only.
 * Scaling and overflow: inputs int32 range (same scale), held in int64_t.
 * Saturating absolute values (neg_sat32: INT32_MIN -> INT32_MAX); the ratio
 * of the smaller to the larger magnitude from divide_q31 (shift 0..1 here),
 * shifted back left (fw_shl64, exact in int64_t) with int32 saturation
 * (clip_q63_to_q31: the 1.0 ratio 2^31 becomes 2^31 - 1; the right-shift
 * branch for a negative shift is kept from CMSIS and is unreachable);
 * polynomial atan_limited_q31; PIHALF_Q29 - p (int32, cannot overflow; the
 * fw_wrap32 never fires) when |y| > |x|; saturating negation when the signs
 * differ.  Floor shifts throughout.  Output Q2.29 radians in
 * [-PIHALF_Q29, PIHALF_Q29].
 */
static int64_t atan_q31(int64_t y, int64_t x, const int32_t *coefs)
{
    int sign = 0;
    int mirror;
    int64_t num;
    int64_t den;
    int64_t ratio;
    int64_t shift;
    int64_t p;
    int64_t res;
    if (y < 0) {
        y = neg_sat32(y);
        sign = !sign;
    }
    if (x < 0) {
        sign = !sign;
        x = neg_sat32(x);
    }
    if (y > x) {
        num = x;
        den = y;
        mirror = 1;
    } else {
        num = y;
        den = x;
        mirror = 0;
    }
    divide_q31(num, den, &ratio, &shift);
    if (shift >= 0) {
        ratio = fw_sat32(fw_shl64(ratio, (int32_t)shift)); /* shift 0..1 here */
    } else {
        ratio = fw_asr64(ratio, (int32_t)-shift);
    }
    p = atan_limited_q31(ratio, coefs);
    res = mirror ? fw_wrap32(FW_PIHALF_Q29 - p) : p;
    if (sign) {
        res = neg_sat32(res);
    }
    return res;
}

/*
 * arm_atan_q15 (cmsis.py _atan_q15): atan of y/x in [-pi/2, pi/2] (Q2.13),
 * quadrant by signs only; as atan_q31 in Q15 / Q2.13.
 * Scaling and overflow: inputs int16 range, held in int64_t.  Saturating
 * absolute values (neg_sat16: INT16_MIN -> INT16_MAX); ratio from divide_q15
 * (shift 0..1 here) shifted back left with int16 saturation (__SSAT(., 16):
 * the 1.0 ratio 2^15 becomes 32767; the right-shift branch is unreachable);
 * polynomial atan_limited_q15; PIHALF_Q13 - p stored to q15_t (fw_wrap16,
 * never active) when |y| > |x|; saturating negation when the signs differ.
 * Floor shifts throughout.  Output Q2.13 radians in
 * [-PIHALF_Q13, PIHALF_Q13].
 */
static int64_t atan_q15(int64_t y, int64_t x, const int16_t *coefs)
{
    int sign = 0;
    int mirror;
    int64_t num;
    int64_t den;
    int64_t ratio;
    int64_t shift;
    int64_t p;
    int64_t res;
    if (y < 0) {
        y = neg_sat16(y);
        sign = !sign;
    }
    if (x < 0) {
        sign = !sign;
        x = neg_sat16(x);
    }
    if (y > x) {
        num = x;
        den = y;
        mirror = 1;
    } else {
        num = y;
        den = x;
        mirror = 0;
    }
    divide_q15(num, den, &ratio, &shift);
    if (shift >= 0) {
        ratio = fw_sat16(fw_shl64(ratio, (int32_t)shift));
    } else {
        ratio = fw_asr64(ratio, (int32_t)-shift);
    }
    p = atan_limited_q15(ratio, coefs);
    res = mirror ? fw_wrap16(FW_PIHALF_Q13 - p) : p;
    if (sign) {
        res = neg_sat16(res);
    }
    return res;
}

int32_t fw_atan2_q31(int32_t y_in, int32_t x_in, const int32_t *coefs)
{
    int64_t y = y_in;
    int64_t x = x_in;
    int64_t r;
    if (x > 0) {
        r = atan_q31(y, x, coefs);
    } else if (x < 0) {
        if (y > 0) {
            r = fw_wrap32(atan_q31(y, x, coefs) + FW_PI_Q29);
        } else if (y < 0) {
            r = fw_wrap32(atan_q31(y, x, coefs) - FW_PI_Q29);
        } else {
            r = FW_PI_Q29;
        }
    } else if (y > 0) {
        r = FW_PIHALF_Q29;
    } else if (y < 0) {
        r = -FW_PIHALF_Q29;
    } else {
        r = 0; /* (0, 0): undefined in CMSIS (ARM_MATH_NANINF); defined here */
    }
    return (int32_t)r; /* in [-PI_Q29, PI_Q29] */
}

int16_t fw_atan2_q15(int16_t y_in, int16_t x_in, const int16_t *coefs)
{
    int64_t y = y_in;
    int64_t x = x_in;
    int64_t r;
    if (x > 0) {
        r = atan_q15(y, x, coefs);
    } else if (x < 0) {
        if (y > 0) {
            r = fw_wrap16(atan_q15(y, x, coefs) + FW_PI_Q13);
        } else if (y < 0) {
            r = fw_wrap16(atan_q15(y, x, coefs) - FW_PI_Q13);
        } else {
            r = FW_PI_Q13;
        }
    } else if (y > 0) {
        r = FW_PIHALF_Q13;
    } else if (y < 0) {
        r = -FW_PIHALF_Q13;
    } else {
        r = 0;
    }
    return (int16_t)r; /* in [-PI_Q13, PI_Q13] */
}

int32_t fw_rad_q2_29_to_angle(int32_t v_in)
{
    int64_t v = v_in;
    int64_t t = v * FW_K29_HI + fw_asr64(v * FW_K29_LO, 30); /* |t| < 2^62 */
    return (int32_t)fw_wrap32(fw_asr64(t + INT64_C(268435456), 29)); /* + 2^28 */
}

int32_t fw_rad_q2_13_to_angle(int16_t v_in)
{
    int64_t v = v_in;
    return (int32_t)fw_wrap32(fw_asr64(v * FW_K13 + INT64_C(1073741824), 31)); /* + 2^30 */
}
