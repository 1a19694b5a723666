/*
 * cmsis_atan2.h -- portable ports of CMSIS-DSP arm_atan2_q31 / arm_atan2_q15
 * and integer converters from their radian outputs to a binary angle
 * (C twin of cmsis.py, which documents the algorithm and the C semantics it
 * reproduces).
 *
 * Reference: CMSIS-DSP 1.16.2, Source/FastMathFunctions/arm_atan2_q31.c,
 * arm_atan2_q15.c, arm_divide_q31.c, arm_divide_q15.c.  On a Cortex-M build
 * that links CMSIS-DSP, arm_atan2_q31 / arm_atan2_q15 may be called instead:
 * these ports are bit-exact with them for every input except (0, 0), where
 * CMSIS returns ARM_MATH_NANINF without writing the result and these return 0.
 */
#ifndef FW_CMSIS_ATAN2_H
#define FW_CMSIS_ATAN2_H

#include <stdint.h>

/* Constants of arm_atan2_q31.c (Q2.29 radians) and arm_atan2_q15.c (Q2.13). */
#define FW_PIHALF_Q29 INT64_C(0x3243F6A9)
#define FW_PI_Q29 INT64_C(0x6487ED51)
#define FW_PIHALF_Q13 INT64_C(0x3244)
#define FW_PI_Q13 INT64_C(0x6488)

/* Binary-angle conversion constants (cmsis.py): K29 = round(2^61 / pi) split
 * as K29_HI * 2^30 + K29_LO; K13 = round(2^49 / pi). */
#define FW_K29_HI INT64_C(683565275)
#define FW_K29_LO INT64_C(618938707)
#define FW_K13 INT64_C(179192535600708)

/*
 * atan2(y, x) in Q2.29 radians, bit-exact with arm_atan2_q31 (0 for (0, 0)).
 * coefs: FW_ATAN2_Q31_NCOEF Q31 polynomial coefficients (atan2_coefs_q31).
 * Scaling and overflow: inputs int32, any common scale (only the ratio
 * matters); output Q2.29 radians (1 LSB = 2^-29 rad) in [-PI_Q29, PI_Q29] =
 * [-0x6487ED51, 0x6487ED51]; atan2(0, x < 0) = +PI_Q29.  int64 (q63_t)
 * division and Horner accumulator, floor shifts (fw_asr64), saturating
 * negation of INT32_MIN (a MIN input is handled as -MAX), int32 saturation
 * of the normalised ratio and of the polynomial output (clip_q63_to_q31),
 * int32 wrap (fw_wrap32) on the +-pi adjustment (never active).
 */
int32_t fw_atan2_q31(int32_t y, int32_t x, const int32_t *coefs);

/*
 * atan2(y, x) in Q2.13 radians, bit-exact with arm_atan2_q15 (0 for (0, 0)).
 * coefs: FW_ATAN2_Q15_NCOEF Q15 coefficients (atan2_coefs_q15).
 * Scaling and overflow: inputs int16, any common scale; output Q2.13 radians
 * (1 LSB = 2^-13 rad) in [-PI_Q13, PI_Q13] = [-0x6488, 0x6488];
 * atan2(0, x < 0) = +PI_Q13.  int32 division and Horner accumulator as in C
 * (computed in int64 and wrapped to 32 bits like the C int multiply; the wrap
 * never fires), floor shifts (fw_asr64), saturating negation of INT16_MIN
 * (__QSUB16(0, v): a MIN input is handled as -MAX), int16 saturation of the
 * normalised ratio and of the polynomial output (__SSAT(., 16)), int16 wrap
 * (fw_wrap16, the q15_t store) on the +-pi adjustment (never active).
 */
int16_t fw_atan2_q15(int16_t y, int16_t x, const int16_t *coefs);

/*
 * Q2.29 radians (fw_atan2_q31 output) to a binary angle, 2^32 counts per
 * turn: round(v * 4/pi) wrapped to int32.
 * Scaling and overflow: input int32, Q2.29 radians (1 LSB = 2^-29 rad);
 * output binary angle in [-2^31, 2^31 - 1].  Constant K29 = round(2^61 / pi)
 * (60 bits) = FW_K29_HI * 2^30 + FW_K29_LO; two int64 products v * K29_HI and
 * v * K29_LO, each below 2^61 in magnitude, the low one shifted right by 30
 * (floor), summed (|t| < 2^62), then (t + 2^28) >> 29 (round half up); wraps
 * by design (pi and -pi both map to -2^31), never saturates.
 * |err| <= 0.5 + 2^-28 LSB of the angle vs the exact conversion.
 */
int32_t fw_rad_q2_29_to_angle(int32_t v);

/*
 * Q2.13 radians (fw_atan2_q15 output) to a binary angle, 2^32 counts per
 * turn: round(v * 2^18/pi) wrapped to int32.
 * Scaling and overflow: input int16, Q2.13 radians (1 LSB = 2^-13 rad);
 * output binary angle in [-2^31, 2^31 - 1].  Constant FW_K13 =
 * round(2^49 / pi) (48 bits, Q31 counts per input LSB); one int64 product
 * v * K13, below 2^63 (2^15 * 1.8e14 = 5.9e18), then (v * K13 + 2^30) >> 31
 * (floor shift: round half up); wraps by design (PI_Q13, slightly above pi,
 * maps to -2^31 + 6090), never saturates.
 * |err| <= 0.5 + 2^-17 LSB of the angle vs the exact conversion (verified
 * exhaustively over all 65536 inputs, tests/test_cmsis.py).
 */
int32_t fw_rad_q2_13_to_angle(int16_t v);

#endif /* FW_CMSIS_ATAN2_H */
