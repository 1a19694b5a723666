/*
 * velocity.c -- velocity PI, current limit, anti-windup, decoupling
 * (C twin of velocity.py).
 */
#include "velocity.h"

#include "gains.h"
#include "qmath.h"

void fw_velocity_loop(fw_state_t *s, const fw_params_t *p)
{
    /* The loop runs every vel_div-th ISR (vel_phase 0); in between everything holds. */
    const int32_t ph = s->vel_phase;
    s->vel_phase = (ph + 1 >= p->vel_div) ? 0 : ph + 1;
    if (ph != 0) {
        return;
    }
    fw_velocity_loop_run(s, p);
}

void fw_velocity_loop_run(fw_state_t *s, const fw_params_t *p)
{
    const int64_t e = fw_sat32(fw_asr64(s->v_cmd - s->v_o, 16));
    const int64_t lim = p->i_lim;
    const int64_t ilim31 = lim * 65536; /* lim << 16 */
    const int64_t i_int_old = s->i_int;
    int64_t i_p;
    int64_t i_dec;
    int64_t i_int;
    int64_t u;

    s->v_err = (int32_t)e;
    i_p = fw_sat32(fw_gain(e, p->kvp_m, p->kvp_s));
    s->i_p = (int32_t)i_p;
    if (p->decoupling != 0) {
        /* First-order low-pass on T_DO (its K_P s part carries the angle noise):
         * a_dist_f += alpha * (a_dist - a_dist_f), the difference in Q8. */
        const int64_t d = fw_sat32(fw_asr64(s->a_dist - s->a_dist_f, 8));
        s->a_dist_f = s->a_dist_f + fw_gain(d, p->kdf_m, p->kdf_s);
        i_dec = fw_sat32(fw_gain(fw_sat32(fw_asr64(s->a_dist_f, 8)), p->kdec_m, p->kdec_s));
    } else {
        i_dec = 0;
    }
    s->i_dec = (int32_t)i_dec;

    i_int = i_int_old + fw_gain(e, p->kvi_m, p->kvi_s);
    if (i_int > ilim31) {
        i_int = ilim31;
    } else if (i_int < -ilim31) {
        i_int = -ilim31;
    }
    u = i_p + fw_asr64(i_int, 16) - i_dec;
    if ((u > lim && e > 0) || (u < -lim && e < 0)) {
        i_int = i_int_old; /* conditional integration: do not wind up */
        u = i_p + fw_asr64(i_int, 16) - i_dec;
    }
    s->i_int = i_int;
    if (u > lim) {
        u = lim;
        s->sat_cur = (int32_t)fw_sat32((int64_t)s->sat_cur + 1);
    } else if (u < -lim) {
        u = -lim;
        s->sat_cur = (int32_t)fw_sat32((int64_t)s->sat_cur + 1);
    }
    s->i_cmd = (int32_t)u;
}
