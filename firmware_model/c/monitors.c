/*
 * monitors.c -- fault monitors (C twin of monitors.py).
 */
#include "monitors.h"

void fw_monitor(fw_state_t *s, const fw_params_t *p, int32_t clipped)
{
    int32_t f = s->faults;
    const int64_t a2 = s->amp2;
    int64_t e = s->err;
    if (a2 < (int64_t)p->amp2_low) {
        f |= FW_FAULT_AMP_LOW;
    }
    if (a2 > (int64_t)p->amp2_high || clipped > 0) {
        f |= FW_FAULT_AMP_HIGH;
    }
    if (e < 0) {
        e = -e;
    }
    if (e > (int64_t)p->track_lim) {
        f |= FW_FAULT_TRACKING;
    }
    s->faults = f;
}
