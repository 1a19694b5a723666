/*
 * fw_types.h -- the firmware's registers: state, parameters, tables.
 *
 * C twin of firmware_model/registers.py.  fw_state_t and fw_params_t have
 * exactly the layout of the numpy dtypes STATE_DTYPE and PARAM_DTYPE
 * (align=True): the same fields in the same order, the same fixed-width
 * types, natural alignment.  tests/test_ctwin.py checks every offset and the
 * size against the dtypes through fw_layout (layout.c); docs/registers.md
 * describes every register (format, unit, range).
 *
 * Portability: only <stdint.h> exact-width types are used for data, never
 * plain int/long, so the code means the same on a 32-bit Cortex-M, a 64-bit
 * host and a 16-bit-int DSP such as the TI C2000 (where int is 16 bits and
 * CHAR_BIT is 16 -- there the byte offsets differ from the host, but the
 * arithmetic does not).  int64_t arithmetic is needed for the gain products
 * and the velocity/acceleration registers.
 */
#ifndef FW_TYPES_H
#define FW_TYPES_H

#include <stdint.h>

/* Limits of the int64 velocity / acceleration registers (Q16), registers.py. */
#define FW_VEL_LIMIT INT64_C(70368744177664) /* 2^46 */
#define FW_ACC_LIMIT INT64_C(70368744177664) /* 2^46 */

/* Fault flag bits of fw_state_t.faults (latched). */
#define FW_FAULT_AMP_LOW ((int32_t)1)
#define FW_FAULT_AMP_HIGH ((int32_t)2)
#define FW_FAULT_TRACKING ((int32_t)4)

/* Mode codes (fw_params_t.rdc_mode, angle_mode, error_mode, demod_mode). */
#define FW_RDC_TRADITIONAL 0
#define FW_RDC_OBSERVER 1
#define FW_ANGLE_CORDIC 0
#define FW_ANGLE_CMSIS_Q31 1
#define FW_ANGLE_CMSIS_Q15 2
#define FW_ERROR_ATAN2 0
#define FW_ERROR_CROSS 1
#define FW_DEMOD_RECTIFY 0
#define FW_DEMOD_CORRELATE 1

/* Table sizes. */
#define FW_MAX_PHASES 64        /* demodulation reference: carrier phases M */
#define FW_MAX_SAMPLES 16       /* ... samples per ISR N */
#define FW_CORDIC_MAX_ITER 30   /* CORDIC angle table entries */
#define FW_SIN_TABLE_SIZE 1024  /* sine table entries (sector centres) */
#define FW_ATAN2_Q31_NCOEF 13   /* arm_atan2_q31 polynomial, degree 12 */
#define FW_ATAN2_Q15_NCOEF 10   /* arm_atan2_q15 polynomial, degree 9 */

/* The registers the ISR updates (STATE_DTYPE). */
typedef struct {
    int64_t isr_count;  /* ISRs executed since reset */
    int32_t phase;      /* carrier phase index 0..M-1 */
    int32_t adc_sin;    /* last SIN sample, Q15 */
    int32_t adc_cos;    /* last COS sample, Q15 */
    int32_t dc_sin;     /* DC estimate of SIN, Q31 */
    int32_t dc_cos;     /* DC estimate of COS, Q31 */
    int32_t sin_res;    /* demodulated sin(P_RES), Q31 */
    int32_t cos_res;    /* demodulated cos(P_RES), Q31 */
    int32_t amp2;       /* sin_res^2 + cos_res^2, Q31, saturated */
    int32_t pres;       /* measured angle P_RES, binary angle */
    int64_t cordic_mag; /* CORDIC magnitude (gain included), 0 unless CORDIC */
    int32_t err;        /* tracking error, angle LSB */
    int32_t prd;        /* position estimate P_RD, binary angle */
    int32_t prd_frac;   /* fraction of P_RD, Q16, 0..65535 */
    int32_t p_mech;     /* mechanical angle, binary angle */
    int32_t p_mech_rem; /* remainder of the pole-pair division, 0..pp-1 */
    int64_t v_int;      /* first integrator, vel Q16 */
    int64_t v_o;        /* velocity estimate V_RD / V_O, vel Q16 */
    int64_t a_int;      /* K_IIRD integrator, acc Q16 */
    int64_t a_dist;     /* compensator output T_DO / J_est, acc Q16 */
    int64_t a_ff;       /* feed-forward (K_T/J)_est * I_F, acc Q16 */
    int64_t a_o;        /* observed acceleration A_O, acc Q16 */
    int32_t i_fb;       /* current feedback I_F, Q15 (ISR input) */
    int64_t v_cmd;      /* velocity command, vel Q16 (ISR input) */
    int32_t v_err;      /* velocity error, angle LSB per ISR */
    int32_t i_p;        /* PI proportional part, Q15 */
    int64_t i_int;      /* PI integrator, Q31 current */
    int32_t i_dec;      /* decoupling current, Q15 */
    int32_t i_cmd;      /* current command, Q15 (ISR output) */
    int32_t faults;     /* latched FW_FAULT_* bits */
    int32_t sat_adc;    /* ADC samples at a rail */
    int32_t sat_demod;  /* demodulator output saturations */
    int32_t sat_vel;    /* velocity register clamps */
    int32_t sat_acc;    /* acceleration register clamps */
    int32_t sat_cur;    /* ISRs with the current command at its limit */
} fw_state_t;

/* The parameter registers (PARAM_DTYPE), written by the parameter compiler. */
typedef struct {
    int32_t rdc_mode;    /* FW_RDC_* */
    int32_t angle_mode;  /* FW_ANGLE_* */
    int32_t cordic_iter; /* 1..30 */
    int32_t error_mode;  /* FW_ERROR_* */
    int32_t demod_mode;  /* FW_DEMOD_* */
    int32_t n_samples;   /* N, 1..16 */
    int32_t log2_n;      /* log2(N) */
    int32_t n_phases;    /* M, 1..64 */
    int32_t adc_bits;    /* 8..16 */
    int32_t dc_removal;  /* 0/1 */
    int32_t dc_shift;    /* 1..20 */
    int32_t pole_pairs;  /* 1..32 */
    int32_t kx_m;        /* gains: mantissa m and right shift s (gains.h) */
    int32_t kx_s;
    int32_t kp_m;
    int32_t kp_s;
    int32_t ki_m;
    int32_t ki_s;
    int32_t kii_m;
    int32_t kii_s;
    int32_t kff_m;
    int32_t kff_s;
    int32_t kvp_m;
    int32_t kvp_s;
    int32_t kvi_m;
    int32_t kvi_s;
    int32_t kdec_m;
    int32_t kdec_s;
    int32_t decoupling; /* 0/1 */
    int32_t i_lim;      /* current limit, Q15, 1..32767 */
    int32_t amp2_low;   /* Q31 FS^2 */
    int32_t amp2_high;  /* Q31 FS^2 */
    int32_t track_lim;  /* angle LSB, 1..2^31-1 */
} fw_params_t;

/*
 * The constant tables the ISR reads (params.Compiled.tables).  On a target
 * these are const arrays in flash; the twin passes pointers so the exact
 * tables the Python model uses are the ones the C runs.
 */
typedef struct {
    const int16_t *demod_ref;       /* [n_phases][n_samples], row-major, Q15 carrier */
    const int32_t *atan_table;      /* [FW_CORDIC_MAX_ITER], binary angle */
    const int32_t *sin_table;       /* [FW_SIN_TABLE_SIZE], Q31 */
    const int32_t *atan2_coefs_q31; /* [FW_ATAN2_Q31_NCOEF], Q31 */
    const int16_t *atan2_coefs_q15; /* [FW_ATAN2_Q15_NCOEF], Q15 */
} fw_tables_t;

#endif /* FW_TYPES_H */
