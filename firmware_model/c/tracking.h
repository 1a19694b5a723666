/*
 * tracking.h -- angle, error detector, and the two tracking loops
 * (C twin of tracking.py; the loop equations are in its module docstring).
 */
#ifndef FW_TRACKING_H
#define FW_TRACKING_H

#include "fw_types.h"

/*
 * s->pres (electrical angle) and s->amp2 (and s->cordic_mag) from
 * s->sin_res, s->cos_res.
 * Scaling and overflow: inputs Q31.  amp2 = sin^2 + cos^2 with fw_mul_q31
 * (floor) and saturating add, Q31 of FS^2.  CORDIC: angle wraps, magnitude
 * int64 with gain K_n.  CMSIS Q31: Q2.29 radians -> binary angle (rounded).
 * CMSIS Q15: inputs rounded to Q15 (round half up, saturated), Q2.13 ->
 * binary angle.
 */
void fw_measure_angle(fw_state_t *s, const fw_params_t *p, const fw_tables_t *t);

/*
 * Error detector output s->err (angle LSB, electrical): the wrapped
 * pres - prd, or the cross product sin_res cos(prd) - cos_res sin(prd)
 * scaled by kx.
 * Scaling and overflow: output int32; cross: Q31 products (floor), saturated
 * difference, gain rounds half up, saturated to int32.
 */
void fw_tracking_error(fw_state_t *s, const fw_params_t *p, const fw_tables_t *t);

/*
 * One step of the traditional RDC or the observer.
 * Scaling and overflow: err int32 angle LSB; gains (fw_gain) round half up in
 * int64; acc registers (a_int, a_ff, a_o, a_dist, acc Q16) clamped to
 * +-FW_ACC_LIMIT, vel registers (v_int, v_o, vel Q16) to +-FW_VEL_LIMIT
 * (2^46), the clamps counted in sat_acc / sat_vel.  a_dist = a_pi + kpe -
 * kpe_prev, kpe = K_P e of this ISR and kpe_prev that of the previous one
 * (vel Q16), i.e. the whole compensator output as an acceleration
 * (T_DO / J_est); exact in int64 because fw_run's checks keep K_P T below 2
 * (|kpe| < 2^48) and |kpe_prev| <= 2^48 (the subtraction is fw_sub_wrap64, a
 * guard that wraps modulo 2^64 only for callers that skip the checks), then
 * clamped to +-FW_ACC_LIMIT; kpe_prev = kpe is stored.  Position: integer
 * part (floor) of prd_frac + v_o (int64, below 2^47) added to prd with a
 * 32-bit wrap, fraction 0..65535 kept in prd_frac; mechanical angle: floor
 * division (fw_floordiv64) of the wrapped increment plus remainder by the
 * pole pairs, the remainder (0..pp-1) carried, p_mech wrapped to 32 bits.
 */
void fw_rdc_update(fw_state_t *s, const fw_params_t *p);

#endif /* FW_TRACKING_H */
