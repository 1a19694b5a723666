/*
 * monitors.h -- fault monitors with latched flags (C twin of monitors.py).
 */
#ifndef FW_MONITORS_H
#define FW_MONITORS_H

#include <stdint.h>

#include "fw_types.h"

/*
 * Update s->faults from amp2, err and this ISR's clipped-sample count:
 * FW_FAULT_AMP_LOW (amp2 < amp2_low), FW_FAULT_AMP_HIGH (amp2 > amp2_high or
 * a sample at a rail), FW_FAULT_TRACKING (|err| > track_lim).  Flags latch.
 * Scaling and overflow: |err| formed in int64 (|INT32_MIN| exact); nothing
 * can overflow.
 */
void fw_monitor(fw_state_t *s, const fw_params_t *p, int32_t clipped);

#endif /* FW_MONITORS_H */
