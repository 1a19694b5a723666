/*
 * cordic.h -- CORDIC vectoring: atan2 as a binary angle, and the magnitude
 * (C twin of cordic.py; the algorithm is described there, step by step).
 */
#ifndef FW_CORDIC_H
#define FW_CORDIC_H

#include <stdint.h>

/*
 * Binary-angle atan2(y, x) and CORDIC magnitude.
 *
 * y, x: int32, any common scale.  iterations: 1..30 (the caller checks).
 * atan_table: at least `iterations` entries, round(atan(2^-i) * 2^32 / 2pi).
 * *angle: binary angle (2^32 per turn) in [-2^31, 2^31 - 1]; (0, 0) -> 0.
 * *mag: magnitude including the CORDIC gain K_n, input units,
 *       in [0, 5 001 211 795] (33 bits unsigned).
 *
 * Scaling and overflow: int64 internals; normalised coordinates below
 * 2.33 * 2^31 < 2^33; micro-rotation shifts floor (fw_asr64); the angle is
 * summed in int64 and wrapped once; the magnitude de-normalisation rounds
 * half up.  Nothing saturates; the angle wraps.
 */
void fw_atan2_cordic(int32_t y, int32_t x, int32_t iterations, const int32_t *atan_table,
                     int32_t *angle, int64_t *mag);

#endif /* FW_CORDIC_H */
