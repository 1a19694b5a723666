/*
 * isr.h -- one firmware ISR, the stages in order (C twin of isr.py):
 *
 * 1. fw_demodulate:     this ISR's ADC samples -> sin_res, cos_res.
 * 2. fw_measure_angle:  atan2 -> pres (electrical), amp2.
 * 3. fw_tracking_error: err = wrapped pres - prd, or the cross product.
 * 4. fw_rdc_update:     traditional RDC or observer -> v_o, a_o, a_dist,
 *                       next prd, p_mech.
 * 5. fw_velocity_loop:  v_cmd - v_o -> i_cmd.
 * 6. fw_monitor:        latched fault flags.
 *
 * The parameters must have passed fw_check_params() and the state
 * fw_check_state() (runner.h) once; the ISR keeps the state inside the
 * checked ranges, so it needs no checks per call.
 */
#ifndef FW_ISR_H
#define FW_ISR_H

#include <stdint.h>

#include "fw_types.h"

/*
 * Run one ISR on state s.
 * adc_sin, adc_cos: p->n_samples unsigned ADC codes each (int32 storage).
 * i_fb: current feedback, Q15 (saturated to int16 on entry).
 * v_cmd: velocity command, vel Q16 (clamped to +-FW_VEL_LIMIT on entry).
 */
void fw_isr(fw_state_t *s, const fw_params_t *p, const fw_tables_t *t, const int32_t *adc_sin,
            const int32_t *adc_cos, int32_t i_fb, int64_t v_cmd);

#endif /* FW_ISR_H */
