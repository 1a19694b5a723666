/*
 * cordic.c -- CORDIC vectoring (C twin of cordic.py, _atan2_cordic_kernel).
 */
#include "cordic.h"

#include "qmath.h"

void fw_atan2_cordic(int32_t y_in, int32_t x_in, int32_t iterations, const int32_t *atan_table,
                     int32_t *angle, int64_t *mag)
{
    int64_t y = y_in;
    int64_t x = x_in;
    int64_t z;
    int64_t m;
    int32_t s;
    int32_t step;
    int32_t i;

    if (x == 0 && y == 0) {
        *angle = 0;
        *mag = 0;
        return;
    }

    /* Pre-rotation by a multiple of 90 deg into the right half plane (exact;
     * -INT32_MIN is fine in int64). */
    if (x >= 0) {
        z = 0;
    } else if (y >= 0) {
        int64_t t = x; /* rotate by -90 deg */
        z = INT64_C(1073741824); /* +2^30 */
        x = y;
        y = -t;
    } else {
        int64_t t = x; /* rotate by +90 deg */
        z = INT64_C(-1073741824); /* -2^30 */
        x = -y;
        y = t;
    }

    /* Normalise: the largest s in 0..31 with m << s <= 2^31, m = max(x, |y|)
     * in 1..2^31 (a 5-step binary search; __CLZ on a Cortex-M). */
    m = x;
    if (-y > m) {
        m = -y;
    } else if (y > m) {
        m = y;
    }
    s = 0;
    for (step = 16; step >= 1; step /= 2) {
        if (fw_shl64(m, s + step) <= INT64_C(2147483648)) { /* m << 31 <= 2^62 */
            s += step;
        }
    }
    x = fw_shl64(x, s); /* |x|, |y| <= 2^31 after the shift */
    y = fw_shl64(y, s);

    /* Micro-rotations towards y = 0; the shifts floor. */
    for (i = 0; i < iterations; i++) {
        int64_t a = atan_table[i];
        int64_t xn;
        if (y >= 0) {
            xn = x + fw_asr64(y, i);
            y = y - fw_asr64(x, i);
            z += a;
        } else {
            xn = x - fw_asr64(y, i);
            y = y + fw_asr64(x, i);
            z -= a;
        }
        x = xn;
    }

    if (s > 0) {
        x = fw_asr64(x + (INT64_C(1) << (s - 1)), s);
    }
    *angle = (int32_t)fw_wrap32(z); /* in int32 range: the cast is exact */
    *mag = x;
}
