/*
 * isr.c -- a firmware in two files (with filters.c): the float PLL of atan2f_isr.c with
 * a first-order low-pass on the speed estimate that feeds the velocity PI (corner
 * SPEED_FILTER_HZ, overridable with --cflags="-DSPEED_FILTER_HZ=...").  Constants of the
 * default scenario (16 kHz ISR, 8 kHz excitation at its peak, 1 sample per ISR, 12-bit
 * ADC, 20 A current scale).
 *
 *     rdc-emu run --firmware-c examples/sil/isr.c examples/sil/filters.c --cflags="-O3"
 */
#include <math.h>

#include "filters.h"
#include "rdc_sil.h"

#ifndef SPEED_FILTER_HZ
#define SPEED_FILTER_HZ 2000.0f
#endif
#define T_ISR (1.0f / 16000.0f)
#define I_SCALE_A 20.0f
#define I_LIMIT_A 10.0f
#define PLL_HZ 300.0f
#define KVP 0.25f
#define KVI 100.0f
#define TWO_PI 6.28318531f

typedef struct {
    float theta;
    float omega;
    float i_int;
    lowpass speed;
} state_t;

size_t rdc_sil_state_size(void) { return sizeof(state_t); }

void rdc_sil_reset(void *state)
{
    state_t *s = state;
    s->theta = 0.0f;
    s->omega = 0.0f;
    s->i_int = 0.0f;
    lowpass_reset(&s->speed);
}

void rdc_sil_isr(void *state, const rdc_sil_in *in, rdc_sil_out *out)
{
    state_t *s = state;
    const float mid = (float)(1 << (in->adc_bits - 1));
    const float sign = (in->isr_count & 1) ? -1.0f : 1.0f;
    const float wn = TWO_PI * PLL_HZ;
    const float a = 1.0f - expf(-TWO_PI * SPEED_FILTER_HZ * T_ISR);
    float e, w_cmd, w_fb, i_cmd;

    e = wrap_angle(atan2f(sign * (in->adc_sin[0] - mid), sign * (in->adc_cos[0] - mid))
                   - s->theta);
    s->omega += wn * wn * T_ISR * e;
    s->theta = wrap_angle(s->theta + T_ISR * (s->omega + 2.0f * 0.7f * wn * e));
    w_fb = lowpass_step(&s->speed, a, s->omega);

    w_cmd = (float)in->v_cmd_rpm * (TWO_PI / 60.0f);
    i_cmd = KVP * (w_cmd - w_fb) + s->i_int;
    if (i_cmd > I_LIMIT_A) {
        i_cmd = I_LIMIT_A;
    } else if (i_cmd < -I_LIMIT_A) {
        i_cmd = -I_LIMIT_A;
    } else {
        s->i_int += KVP * KVI * T_ISR * (w_cmd - w_fb);
    }

    out->i_cmd = (int32_t)lrintf(i_cmd / I_SCALE_A * 32768.0f);
    out->p_mech = (int32_t)(uint32_t)(int64_t)llrint(s->theta / TWO_PI * 4294967296.0);
    out->v_est = (int64_t)llrint(s->omega * T_ISR / TWO_PI * 4294967296.0 * 65536.0);
    out->faults = in->n_samples == 1 ? 0 : 1;
    out->has_estimates = 1;
}
