/*
 * demod.c -- demodulation (C twin of demod.py).
 */
#include "demod.h"

#include "qmath.h"

int64_t fw_adc_to_q15(int32_t code, int32_t bits)
{
    int64_t c = (int64_t)code - (INT64_C(1) << (bits - 1));
    return fw_sat16(fw_shl64(c, 16 - bits));
}

/*
 * One step of the DC estimator: dc + (((x << 16) - dc) >> shift).
 * Scaling and overflow: dc Q31, x Q15; difference 33 bits in int64, floor
 * shift, result saturated to Q31 (cannot saturate for a Q15 input).
 */
static int64_t dc_track(int64_t dc, int64_t x_q15, int32_t shift)
{
    return fw_sat32(dc + fw_asr64(fw_shl64(x_q15, 16) - dc, shift));
}

int32_t fw_demodulate(fw_state_t *s, const fw_params_t *p, const int32_t *adc_sin,
                      const int32_t *adc_cos, const int16_t *ref)
{
    const int32_t n = p->n_samples;
    const int32_t bits = p->adc_bits;
    const int64_t top = (INT64_C(1) << bits) - 1;
    int32_t clipped = 0;
    int64_t acc_s = 0;
    int64_t acc_c = 0;
    int64_t out_s;
    int64_t out_c;
    int64_t vs;
    int64_t vc;
    int32_t j;

    for (j = 0; j < n; j++) {
        const int64_t cs = adc_sin[j];
        const int64_t cc = adc_cos[j];
        int64_t xs;
        int64_t xc;
        int64_t qs;
        int64_t qc;
        int64_t r;
        if (cs <= 0 || cs >= top) {
            clipped++;
        }
        if (cc <= 0 || cc >= top) {
            clipped++;
        }
        xs = fw_adc_to_q15(adc_sin[j], bits);
        xc = fw_adc_to_q15(adc_cos[j], bits);
        s->adc_sin = (int32_t)xs; /* int16 range */
        s->adc_cos = (int32_t)xc;
        if (p->dc_removal != 0) {
            s->dc_sin = (int32_t)dc_track(s->dc_sin, xs, p->dc_shift);
            s->dc_cos = (int32_t)dc_track(s->dc_cos, xc, p->dc_shift);
            qs = fw_sat32(fw_shl64(xs, 16) - s->dc_sin);
            qc = fw_sat32(fw_shl64(xc, 16) - s->dc_cos);
        } else {
            qs = fw_shl64(xs, 16);
            qc = fw_shl64(xc, 16);
        }
        r = ref[j];
        if (p->demod_mode == FW_DEMOD_RECTIFY) {
            if (r < 0) {
                qs = -qs; /* in int64: -INT32_MIN is exact, saturated below */
                qc = -qc;
            }
            acc_s = qs;
            acc_c = qc;
        } else {
            acc_s += qs * r; /* |qs * r| <= 2^46 */
            acc_c += qc * r;
        }
    }
    if (p->demod_mode == FW_DEMOD_RECTIFY) {
        out_s = acc_s;
        out_c = acc_c;
    } else {
        const int32_t sh = 14 + p->log2_n;
        const int64_t rnd = INT64_C(1) << (sh - 1);
        out_s = fw_asr64(acc_s + rnd, sh);
        out_c = fw_asr64(acc_c + rnd, sh);
    }
    vs = fw_sat32(out_s);
    vc = fw_sat32(out_c);
    if (vs != out_s || vc != out_c) {
        s->sat_demod = (int32_t)fw_sat32((int64_t)s->sat_demod + 1);
    }
    s->sin_res = (int32_t)vs;
    s->cos_res = (int32_t)vc;
    if (clipped > 0) {
        s->sat_adc = (int32_t)fw_sat32((int64_t)s->sat_adc + clipped);
    }
    return clipped;
}
