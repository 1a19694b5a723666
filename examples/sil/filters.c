/* filters.c -- the filters and angle helper examples/sil/isr.c uses; compiled and linked
 * with it:  rdc-emu run --firmware-c examples/sil/isr.c examples/sil/filters.c  */
#include <math.h>

#include "filters.h"

#define TWO_PI 6.28318531f

void lowpass_reset(lowpass *f) { f->y = 0.0f; }

float lowpass_step(lowpass *f, float a, float x)
{
    f->y += a * (x - f->y);
    return f->y;
}

float wrap_angle(float a) { return a - TWO_PI * floorf((a + 0.5f * TWO_PI) / TWO_PI); }
