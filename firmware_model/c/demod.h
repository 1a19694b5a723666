/*
 * demod.h -- demodulation: ADC samples of SIN and COS to sin(P_RES) and
 * cos(P_RES) (C twin of demod.py: rectify or correlate, optional DC removal).
 */
#ifndef FW_DEMOD_H
#define FW_DEMOD_H

#include <stdint.h>

#include "fw_types.h"

/*
 * Unsigned ADC code to a Q15 sample, mid-scale removed:
 * sat16((code - 2^(bits-1)) << (16 - bits)).
 * Scaling and overflow: code any int32 (0..2^bits-1 for a real ADC), bits
 * 8..16; |shifted| < 2^40 in int64; exact, saturated to int16.
 */
int64_t fw_adc_to_q15(int32_t code, int32_t bits);

/*
 * Demodulate one ISR's N samples per channel into s->sin_res / s->cos_res.
 * Updates adc_sin, adc_cos, dc_sin, dc_cos, sin_res, cos_res, sat_adc and
 * sat_demod.  ref: the reference row of this ISR's carrier phase,
 * N entries, Q15.  Returns the number of ADC samples at a rail (0..2N).
 *
 * Scaling and overflow: samples Q15; DC-corrected sample in Q31 (int64,
 * saturated); rectify: +-x (only -INT32_MIN saturates, at the output);
 * correlate: Q46 accumulator, |acc| <= 16 * 2^46 = 2^50, scaled by 2/N with
 * a rounding (half up) shift by 14 + log2 N, saturated to Q31.
 */
int32_t fw_demodulate(fw_state_t *s, const fw_params_t *p, const int32_t *adc_sin,
                      const int32_t *adc_cos, const int16_t *ref);

#endif /* FW_DEMOD_H */
