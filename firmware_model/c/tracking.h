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
 * Scaling and overflow: gains round half up in int64; acc registers clamped
 * to +-FW_ACC_LIMIT, vel registers to +-FW_VEL_LIMIT (counted in sat_acc /
 * sat_vel); a_dist = a_pi + K_P e - K_P e of the previous ISR (kpe_prev),
 * the whole compensator output as an acceleration (T_DO / J_est); position: integer part (floor) of prd_frac + v_o added to prd
 * with a 32-bit wrap, fraction 0..65535 kept; mechanical angle: floor
 * division of the wrapped increment plus remainder by the pole pairs, the
 * remainder (0..pp-1) carried.
 */
void fw_rdc_update(fw_state_t *s, const fw_params_t *p);

#endif /* FW_TRACKING_H */
