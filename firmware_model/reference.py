"""The float twin of ``isr.py``: the same ISR structure in float64, no quantisation.

Every stage of ``firmware_model.isr`` is mirrored here with the same register
names and the same units (angle LSB, vel/acc Q16 LSB, Q15/Q31 fractions) but
float64 values: no rounding, no mantissa/shift gains (the ideal gains),
exact ``atan2``/``sin``/``cos``, an exact (unquantised) demodulation reference.
Saturations that are part of the algorithm (current limit, anti-windup,
wrap of angles to one turn) are kept; register-width saturations are not.
It is fed the same inputs (ADC codes, current feedback, velocity command),
so the difference between the two is exactly what fixed point costs.
Registers with no float meaning stay 0 here: ``cordic_mag``, the counters
``sat_demod``, ``sat_vel`` and ``sat_acc`` (there are no register widths to
saturate), and ``prd_frac`` / ``p_mech_rem`` (positions are not split into an
integer and a fraction).
"""

import math

import numpy as np
from numba import njit

from firmware_model.registers import (
    COMP_ON,
    FAULT_AMP_HIGH,
    FAULT_AMP_LOW,
    FAULT_TRACKING,
    STATE_FIELDS,
)
from firmware_model.runner import firmware_inputs
from firmware_model.sampling import sample_offset

# The one computation of a sample's instant within the ISR period, compiled for the ISR.
_sample_offset = njit(cache=True)(sample_offset)

REF_STATE_DTYPE = np.dtype([(f[0], np.float64) for f in STATE_FIELDS])

REF_PARAM_FIELDS = [
    "kp",
    "ki",
    "kii",
    "kff",
    "kdf",
    "kvp",
    "kvi",
    "kdec",
    "kx",
    "i_lim",
    "amp2_low",
    "amp2_high",
    "track_lim",
    "ex_w",
    "t0",
    "T",
    "phi",
    "comp_off_sin",
    "comp_off_cos",
    "comp_kc",
    "comp_kq",
]
REF_PARAM_DTYPE = np.dtype([(f, np.float64) for f in REF_PARAM_FIELDS])

TURN = 4294967296.0
HALF = 2147483648.0


LOOP_GAINS = ("kp", "ki", "kii", "kff", "kvp", "kvi", "kdec", "kdf", "kx")
COMP_GAINS = ("comp_kc", "comp_kq")


def _quantised(compiled, k):
    """The firmware's gain ``k`` in integer units: its mantissa times 2^-shift."""
    p = compiled.params
    return math.ldexp(float(int(p[k + "_m"])), -int(p[k + "_s"]))


def reference_params(compiled, gains="ideal"):
    """The float twin's parameter record from a ``Compiled``.

    ``gains="ideal"`` (the default): the unquantised gains (``compiled.ideal``).
    ``gains="quantised"``: the fixed-point firmware's gains instead, ``m * 2^-s`` from its
    mantissa/shift registers (``compiled.gains`` in integer units): the loop gains and,
    with compensation on, ``comp_kc``/``comp_kq`` (the offsets stay unrounded: they are
    no gains).  Everything else is the same in both.
    """
    if gains not in ("ideal", "quantised"):
        raise ValueError(f"gains must be 'ideal' or 'quantised', not {gains!r}")
    quant = gains == "quantised"
    cfg = compiled.config
    q = np.zeros(1, REF_PARAM_DTYPE)[0]
    for k in LOOP_GAINS:
        q[k] = _quantised(compiled, k) if quant else compiled.ideal[k]
    q["i_lim"] = cfg.current_limit_a / cfg.current_scale_a * 32768.0
    q["amp2_low"] = cfg.amp_low_fraction**2 * HALF
    q["amp2_high"] = cfg.amp_high_fraction**2 * HALF
    q["track_lim"] = cfg.tracking_fault_deg / 360.0 * TURN
    q["ex_w"] = 2.0 * math.pi * cfg.excitation_hz
    q["t0"] = cfg.sample_time_us * 1e-6
    q["T"] = 1.0 / cfg.isr_hz
    q["phi"] = math.radians(cfg.carrier_phase_deg)
    for k in ("comp_off_sin", "comp_off_cos", *COMP_GAINS):
        q[k] = compiled.ideal[k]
    if quant and int(compiled.params["comp_mode"]) == COMP_ON:
        for k in COMP_GAINS:
            q[k] = _quantised(compiled, k)
    return q


def new_reference_state():
    return np.zeros(1, REF_STATE_DTYPE)[0]


@njit(cache=True)
def _wrap_angle(x):
    """Wrap a float angle in LSB to [-2^31, 2^31)."""
    return x - TURN * math.floor((x + HALF) / TURN)


@njit(cache=True)
def reference_compensate(sin_res, cos_res, q):
    """The compensation stage in float64 (``compensation.compensate`` without rounding or
    saturation): ``sin' = sin_res - off_sin``, ``cos' = (cos_res - off_cos) kc + sin' kq``
    with the ideal ``kc = gain / cos(q)``, ``kq = tan(q)``."""
    xs = sin_res - q.comp_off_sin
    return xs, (cos_res - q.comp_off_cos) * q.comp_kc + xs * q.comp_kq


@njit(cache=True)
def reference_isr(s, p, q, adc_sin, adc_cos, i_fb, v_cmd):
    """One ISR of the float twin; ``p`` the integer params (modes), ``q`` the float gains."""
    n = p.n_samples
    bits = p.adc_bits
    mid = 2.0 ** (bits - 1)
    scale = 2.0 ** (16 - bits)
    s.i_fb = i_fb
    s.v_cmd = v_cmd
    # 1. demodulation
    acc_s = 0.0
    acc_c = 0.0
    m = s.phase
    top = 2.0**bits - 1.0
    clipped = 0
    for j in range(n):
        cs = float(adc_sin[j])
        cc = float(adc_cos[j])
        if cs <= 0 or cs >= top:
            clipped += 1
        if cc <= 0 or cc >= top:
            clipped += 1
        xs = (cs - mid) * scale
        xc = (cc - mid) * scale
        s.adc_sin = xs
        s.adc_cos = xc
        qs = xs * 65536.0
        qc = xc * 65536.0
        if p.dc_removal != 0:
            k = 2.0 ** (-p.dc_shift)
            s.dc_sin += (qs - s.dc_sin) * k
            s.dc_cos += (qc - s.dc_cos) * k
            qs -= s.dc_sin
            qc -= s.dc_cos
        t = m * q.T + _sample_offset(q.t0, j, n, q.T)
        r = math.sin(q.ex_w * t + q.phi)
        if p.demod_mode == 0:
            sg = 1.0 if r >= 0.0 else -1.0
            acc_s = sg * qs
            acc_c = sg * qc
        else:
            acc_s += qs * r * 2.0 / n
            acc_c += qc * r * 2.0 / n
    # 1b. resolver compensation (compensation.compensate), exact
    if p.comp_mode != 0:
        s.sin_demod = acc_s
        s.cos_demod = acc_c
        acc_s, acc_c = reference_compensate(acc_s, acc_c, q)
    s.sin_res = acc_s
    s.cos_res = acc_c
    # 2. angle
    s.amp2 = (acc_s * acc_s + acc_c * acc_c) / HALF
    s.pres = _wrap_angle(math.atan2(acc_s, acc_c) * TURN / (2.0 * math.pi))
    # 3. error
    if p.error_mode == 0:
        s.err = _wrap_angle(s.pres - s.prd)
    else:
        a = s.prd * (2.0 * math.pi / TURN)
        x = acc_s * math.cos(a) - acc_c * math.sin(a)
        s.err = x * q.kx
    e = s.err
    # 4. tracking loop
    if p.rdc_mode == 1:
        s.a_int += q.kii * e
        a_pi = q.ki * e + s.a_int
        s.a_ff = q.kff * s.i_fb
    else:
        a_pi = q.ki * e
        s.a_ff = 0.0
    s.a_o = s.a_ff + a_pi
    s.v_int += s.a_o
    kpe = q.kp * e
    s.v_o = s.v_int + kpe
    s.a_dist = a_pi + kpe - s.kpe_prev
    s.kpe_prev = kpe
    prd_old = s.prd
    s.prd = _wrap_angle(prd_old + s.v_o / 65536.0)
    s.p_mech = _wrap_angle(s.p_mech + _wrap_angle(s.prd - prd_old) / p.pole_pairs)
    # 5. velocity loop, every vel_div-th ISR
    ph = int(s.vel_phase)
    s.vel_phase = 0.0 if ph + 1 >= p.vel_div else float(ph + 1)
    if ph == 0:
        _reference_velocity_loop(s, p, q)
    # 6. monitors
    _reference_monitors(s, q, e, clipped)
    s.isr_count += 1
    s.phase = (s.phase + 1) % p.n_phases


@njit(cache=True)
def _reference_velocity_loop(s, p, q):
    """The velocity PI of the float twin (``velocity.velocity_loop`` without quantisation)."""
    ev = (s.v_cmd - s.v_o) / 65536.0
    s.v_err = ev
    s.i_p = q.kvp * ev
    if p.decoupling != 0:
        s.a_dist_f += q.kdf * (s.a_dist - s.a_dist_f) / 256.0
        s.i_dec = q.kdec * s.a_dist_f / 256.0
    else:
        s.i_dec = 0.0
    lim = q.i_lim
    i_int_old = s.i_int
    i_int = min(lim * 65536.0, max(-lim * 65536.0, i_int_old + q.kvi * ev))
    u = s.i_p + i_int / 65536.0 - s.i_dec
    if (u > lim and ev > 0) or (u < -lim and ev < 0):
        i_int = i_int_old
        u = s.i_p + i_int / 65536.0 - s.i_dec
    s.i_int = i_int
    if u > lim:
        u = lim
        s.sat_cur += 1
    elif u < -lim:
        u = -lim
        s.sat_cur += 1
    s.i_cmd = u


@njit(cache=True)
def _reference_monitors(s, q, e, clipped):
    """The monitors of the float twin."""
    f = int(s.faults)
    if s.amp2 < q.amp2_low:
        f |= FAULT_AMP_LOW
    if s.amp2 > q.amp2_high or clipped > 0:
        f |= FAULT_AMP_HIGH
    if abs(e) > q.track_lim:
        f |= FAULT_TRACKING
    s.faults = f
    s.sat_adc += clipped


@njit(cache=True)
def _run_reference_kernel(s, p, q, adc_sin, adc_cos, i_fb, v_cmd, out):
    for k in range(adc_sin.shape[0]):
        reference_isr(s, p, q, adc_sin[k], adc_cos[k], float(i_fb[k]), float(v_cmd[k]))
        out[k] = s


def run_reference(compiled, adc_sin, adc_cos, i_fb, v_cmd, state=None):
    """The float twin over the same inputs as ``runner.run_firmware``; returns (trace, state)."""
    adc_sin, adc_cos, i_fb, v_cmd = firmware_inputs(
        compiled, adc_sin, adc_cos, i_fb, v_cmd, "run_reference"
    )
    if state is None:
        state = new_reference_state()
    out = np.zeros(adc_sin.shape[0], REF_STATE_DTYPE)
    q = reference_params(compiled)
    _run_reference_kernel(state, compiled.params, q, adc_sin, adc_cos, i_fb, v_cmd, out)
    return out, state
