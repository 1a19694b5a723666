/* filters.h -- helpers of examples/sil/isr.c (a firmware split over two files). */
#ifndef EXAMPLE_FILTERS_H
#define EXAMPLE_FILTERS_H

/* First-order low-pass y += a (x - y), a = 1 - exp(-2 pi f T) (computed by the caller). */
typedef struct {
    float y;
} lowpass;

void lowpass_reset(lowpass *f);
float lowpass_step(lowpass *f, float a, float x);
float wrap_angle(float a);

#endif
