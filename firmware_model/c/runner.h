/*
 * runner.h -- the firmware-only runner: n ISRs over input arrays, every
 * register after every ISR (C twin of runner.py, _run_kernel), and the
 * range checks of parameters and state done once before the first ISR.
 */
#ifndef FW_RUNNER_H
#define FW_RUNNER_H

#include <stdint.h>

#include "fw_types.h"

#define FW_OK 0
#define FW_ERR_PARAMS (-1) /* a parameter register is outside its range */
#define FW_ERR_STATE (-2)  /* a state register is outside its range */
#define FW_ERR_ARG (-3)    /* a null pointer or n < 0 */

/*
 * 0 if every parameter register is inside the range the ISR relies on
 * (docs/registers.md), else 1 + offsetof(fw_params_t, <register>) of the
 * first one that is not (layout.h maps offsets to names).  The ranges that
 * matter for defined behaviour: gain shifts 0..62; mantissas not INT32_MIN;
 * decoupling filter gain kdf_m / 2^kdf_s in 0..2^8 (alpha in 0..1, a stable
 * filter); n_samples = 2^log2_n in 1..16; n_phases 1..64; adc_bits 8..16;
 * dc_shift 1..20; pole_pairs 1..32 (> 0 for the division); cordic_iter 1..30
 * (the table length); i_lim 1..32767; valid mode codes.  Every parameter
 * record made by params.compile_params passes.
 */
int32_t fw_check_params(const fw_params_t *p);

/*
 * 0 if the state can be run with parameters p, else
 * 1 + offsetof(fw_state_t, <register>) of the first register that cannot: phase must be in
 * 0..n_phases-1 (it indexes the reference table), v_int, a_int, a_dist_f
 * and i_int within +-2^62 (so no int64 sum can overflow).  Every other register is
 * overwritten before it is read or is used in int64 arithmetic that cannot
 * overflow for any int32 value.  The ISR keeps these registers inside the
 * ranges, so a state produced by the ISR always passes.
 *
 * (firmware_model/checks.py performs the same checks, in the same order, for
 * the numba model's runner.)
 */
int32_t fw_check_state(const fw_state_t *s, const fw_params_t *p);

/*
 * Run n ISRs.  adc_sin, adc_cos: n * p->n_samples codes, row-major
 * [n][n_samples]; i_fb: n values (Q15, int32 storage); v_cmd: n values
 * (vel Q16).  out_states: n records (a copy of *state after each ISR), or
 * NULL to keep only the final state.  Returns FW_OK, or FW_ERR_* without
 * running any ISR.
 */
int32_t fw_run(fw_state_t *state, const fw_params_t *params, const fw_tables_t *tables,
               int64_t n, const int32_t *adc_sin, const int32_t *adc_cos, const int32_t *i_fb,
               const int64_t *v_cmd, fw_state_t *out_states);

#endif /* FW_RUNNER_H */
