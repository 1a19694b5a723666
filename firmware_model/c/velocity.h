/*
 * velocity.h -- the velocity loop: PI on V_cmd - V_O, current limit with
 * anti-windup (conditional integration), disturbance decoupling
 * through a first-order low-pass (C twin of velocity.py).
 */
#ifndef FW_VELOCITY_H
#define FW_VELOCITY_H

#include "fw_types.h"

/*
 * One step of the velocity PI; writes v_err, i_p, i_int, i_dec, i_cmd and
 * counts sat_cur.
 * Scaling and overflow: v_cmd, v_o vel Q16 (+-2^46): difference exact in
 * int64, floor shift by 16, saturated to int32 (v_err, angle LSB/ISR).
 * i_p = gain(v_err, kvp) (round half up) saturated to int32 (Q15).  i_int
 * Q31 current in int64: i_int += gain(v_err, kvi) (round half up), clamped to
 * +-i_lim << 16, and kept at its old value (conditional integration) when
 * the output is beyond +-i_lim and v_err drives it further.  Decoupling
 * filter: a_dist_f += gain(sat32((a_dist - a_dist_f) >> 8), kdf) (Q8
 * difference, floor shift, gain alpha * 2^8 rounds half up, back in Q16;
 * int64, bounded by the a_dist range); i_dec = gain(sat32(a_dist_f >> 8),
 * kdec) (floor shift, then round half up), saturated to int32 (Q15).  i_cmd
 * Q15 clamped to +-i_lim; the integrator contributes i_int >> 16 (floor).
 * sat_cur counts the ISRs at the limit, saturating at 2^31 - 1.
 */
void fw_velocity_loop(fw_state_t *s, const fw_params_t *p);

/* One execution of the velocity PI (what fw_velocity_loop runs every vel_div-th ISR). */
void fw_velocity_loop_run(fw_state_t *s, const fw_params_t *p);

#endif /* FW_VELOCITY_H */
