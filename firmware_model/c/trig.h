/*
 * trig.h -- sine and cosine of a binary angle in Q31 (C twin of trig.py:
 * 1024-entry table at sector centres plus a second-order angle-addition
 * correction; method and error budget in trig.py).
 */
#ifndef FW_TRIG_H
#define FW_TRIG_H

#include <stdint.h>

/* pi in Q29: round(pi * 2^29) (trig.py PI_Q29). */
#define FW_TRIG_PI_Q29 INT64_C(1686629713)
/* 1/6 in Q32: round(2^32 / 6) (trig.py ONE_SIXTH_Q32). */
#define FW_TRIG_ONE_SIXTH_Q32 INT64_C(715827883)

/*
 * *s = sin(angle), *c = cos(angle), Q31.
 *
 * angle: binary angle, 2^32 counts per turn.  sin_table: FW_SIN_TABLE_SIZE
 * entries round(sin((k + 1/2) 2pi / 1024) * 2^31).
 *
 * Scaling and overflow: outputs Q31 in [-2^31, 2^31 - 1]; +1.0 saturates to
 * 2^31 - 1.  int64 accumulators: corrections in Q70 below 2^62, rounded once
 * to Q31 (round half up); the other shifts floor.  Error <= 1.03 LSB.
 */
void fw_sin_cos_q31(int32_t angle, const int32_t *sin_table, int32_t *s, int32_t *c);

#endif /* FW_TRIG_H */
