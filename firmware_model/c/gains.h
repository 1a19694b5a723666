/*
 * gains.h -- the one multiply every firmware gain goes through (gains.py).
 *
 * A gain g is stored as an int32 mantissa m and a right shift s (0..62):
 * y = round(x * m / 2^s).
 */
#ifndef FW_GAINS_H
#define FW_GAINS_H

#include <stdint.h>

#include "qmath.h"

/*
 * Apply a mantissa/shift gain: floor((x * m + 2^(s-1)) / 2^s), x * m when
 * s == 0.
 * Scaling and overflow: x int32 range (any Q format), m int32 range, s in
 * 0..62 (checked by fw_check_params).  |x * m| <= 2^62 and the rounding
 * constant is <= 2^61, so the sum is below 2^63.  Round half up; no
 * saturation (the caller saturates to its register); |result| <= 2^62.
 */
static inline int64_t fw_gain(int64_t x, int32_t m, int32_t s)
{
    int64_t p = x * (int64_t)m;
    if (s == 0) {
        return p;
    }
    return fw_asr64(p + (INT64_C(1) << (s - 1)), s);
}

#endif /* FW_GAINS_H */
