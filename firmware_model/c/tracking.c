/*
 * tracking.c -- angle, error detector, tracking loops (C twin of tracking.py).
 */
#include "tracking.h"

#include "cmsis_atan2.h"
#include "cordic.h"
#include "gains.h"
#include "qmath.h"
#include "trig.h"

/* Clamp x to [-limit, limit]; count a clamp in *counter.
 * Scaling and overflow: |x| < 2^63, limit 2^46; saturates. */
static int64_t clamp_count(int64_t x, int64_t limit, int32_t *counter)
{
    if (x > limit) {
        x = limit;
    } else if (x < -limit) {
        x = -limit;
    } else {
        return x;
    }
    *counter = (int32_t)fw_sat32((int64_t)*counter + 1);
    return x;
}

void fw_measure_angle(fw_state_t *s, const fw_params_t *p, const fw_tables_t *t)
{
    const int64_t ys = s->sin_res;
    const int64_t xc = s->cos_res;
    s->amp2 = (int32_t)fw_add_q31(fw_mul_q31(ys, ys), fw_mul_q31(xc, xc));
    if (p->angle_mode == FW_ANGLE_CORDIC) {
        int32_t ang;
        int64_t mag;
        fw_atan2_cordic(s->sin_res, s->cos_res, p->cordic_iter, t->atan_table, &ang, &mag);
        s->pres = ang;
        s->cordic_mag = mag;
    } else if (p->angle_mode == FW_ANGLE_CMSIS_Q31) {
        s->pres = fw_rad_q2_29_to_angle(fw_atan2_q31(s->sin_res, s->cos_res, t->atan2_coefs_q31));
        s->cordic_mag = 0;
    } else {
        const int16_t y15 = (int16_t)fw_sat16(fw_shr_round(ys, 16));
        const int16_t x15 = (int16_t)fw_sat16(fw_shr_round(xc, 16));
        s->pres = fw_rad_q2_13_to_angle(fw_atan2_q15(y15, x15, t->atan2_coefs_q15));
        s->cordic_mag = 0;
    }
}

void fw_tracking_error(fw_state_t *s, const fw_params_t *p, const fw_tables_t *t)
{
    if (p->error_mode == FW_ERROR_ATAN2) {
        s->err = (int32_t)fw_angle_diff(s->pres, s->prd);
    } else {
        int32_t sp;
        int32_t cp;
        int64_t x;
        fw_sin_cos_q31(s->prd, t->sin_table, &sp, &cp);
        x = fw_sub_q31(fw_mul_q31(s->sin_res, cp), fw_mul_q31(s->cos_res, sp));
        s->err = (int32_t)fw_sat32(fw_gain(x, p->kx_m, p->kx_s));
    }
}

void fw_rdc_update(fw_state_t *s, const fw_params_t *p)
{
    const int64_t e = s->err;
    int64_t a_pi;
    int64_t kpe;
    int64_t a_ff;
    int64_t a_o;
    int64_t v_int;
    int64_t v_o;
    int64_t tpos;
    int64_t whole;
    int64_t prd_old;
    int64_t num;
    int64_t pp;
    int64_t q;

    if (p->rdc_mode == FW_RDC_OBSERVER) {
        s->a_int = clamp_count(s->a_int + fw_gain(e, p->kii_m, p->kii_s), FW_ACC_LIMIT,
                               &s->sat_acc);
        a_pi = clamp_count(fw_gain(e, p->ki_m, p->ki_s) + s->a_int, FW_ACC_LIMIT, &s->sat_acc);
        a_ff = clamp_count(fw_gain(s->i_fb, p->kff_m, p->kff_s), FW_ACC_LIMIT, &s->sat_acc);
    } else {
        a_pi = clamp_count(fw_gain(e, p->ki_m, p->ki_s), FW_ACC_LIMIT, &s->sat_acc);
        a_ff = 0;
    }
    s->a_ff = a_ff;
    a_o = clamp_count(a_ff + a_pi, FW_ACC_LIMIT, &s->sat_acc);
    s->a_o = a_o;
    v_int = clamp_count(s->v_int + a_o, FW_VEL_LIMIT, &s->sat_vel);
    s->v_int = v_int;
    kpe = fw_gain(e, p->kp_m, p->kp_s); /* |kpe| <= 2^62 - 2^31 */
    v_o = clamp_count(v_int + kpe, FW_VEL_LIMIT, &s->sat_vel);
    s->v_o = v_o;
    /* Observed disturbance (acceleration): the whole compensator output
     * (K_P s + K_I + K_II/s) e; its K_P s part is the per-ISR increment of K_P e.
     * a_pi + kpe cannot overflow, and neither can subtracting kpe_prev: fw_run's
     * checks keep K_P T below 2 (|kpe| < 2^48) and |kpe_prev| <= 2^48.
     * fw_sub_wrap64 stays as a guard for callers of fw_isr that skip the checks
     * (it wraps as two's complement would, defined behaviour). */
    s->a_dist = clamp_count(fw_sub_wrap64(a_pi + kpe, s->kpe_prev), FW_ACC_LIMIT, &s->sat_acc);
    s->kpe_prev = kpe;

    /* Position: integer part (floor) and fraction of prd_frac + v_o (Q16). */
    tpos = (int64_t)s->prd_frac + v_o; /* |tpos| < 2^47 */
    whole = fw_asr64(tpos, 16);
    prd_old = s->prd;
    s->prd = (int32_t)fw_wrap32(prd_old + whole);
    s->prd_frac = (int32_t)(tpos - whole * 65536); /* tpos & 0xFFFF, 0..65535 */

    /* Mechanical angle: floor division of the electrical increment by the pole
     * pairs (C's '/' truncates: fw_floordiv64), the remainder carried. */
    num = fw_angle_diff(s->prd, prd_old) + (int64_t)s->p_mech_rem;
    pp = p->pole_pairs;
    q = fw_floordiv64(num, pp);
    s->p_mech_rem = (int32_t)(num - q * pp); /* 0..pp-1 */
    s->p_mech = (int32_t)fw_wrap32((int64_t)s->p_mech + q);
}
