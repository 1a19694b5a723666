/*
 * trig.c -- sine and cosine of a binary angle (C twin of trig.py,
 * _sin_cos_q31_kernel).
 */
#include "trig.h"

#include "qmath.h"

void fw_sin_cos_q31(int32_t angle, const int32_t *sin_table, int32_t *s, int32_t *c)
{
    /* The angle as uint32: k = top 10 bits (sector), r = offset from the
     * sector centre in [-2^21, 2^21). */
    uint32_t u = (uint32_t)angle; /* modulo 2^32: well defined for negatives */
    uint32_t k = u >> 22;
    int64_t r = (int64_t)(u & UINT32_C(0x3FFFFF)) - INT64_C(2097152);
    int64_t s_k = sin_table[k];
    int64_t c_k = sin_table[(k + 256U) & 1023U];

    int64_t sd0 = fw_asr64(r * FW_TRIG_PI_Q29, 21);                  /* d, Q39 */
    int64_t d2 = fw_asr64(sd0 * sd0, 39);                            /* d^2, Q39 */
    int64_t d3 = fw_asr64(d2 * sd0, 39);                             /* d^3, Q39 */
    int64_t sd = sd0 - fw_asr64(d3 * FW_TRIG_ONE_SIXTH_Q32, 32);     /* sin(d), Q39 */
    int64_t cm = fw_asr64(sd0 * sd0, 31);                            /* 1 - cos(d), Q48 */

    int64_t corr_s = c_k * sd - fw_asr64(s_k * cm, 9);     /* Q70, |.| < 2^62 */
    int64_t corr_c = -(s_k * sd) - fw_asr64(c_k * cm, 9);  /* Q70 */
    *s = (int32_t)fw_sat32(s_k + fw_shr_round(corr_s, 39));
    *c = (int32_t)fw_sat32(c_k + fw_shr_round(corr_c, 39));
}
