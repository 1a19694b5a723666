"""Synthetic firmware inputs (resolver ADC codes) and the linear loop model behind test tolerances.

Inputs
------
``synth_adc(cfg, theta)`` makes the ADC codes one ISR per angle ``theta[k]``.  Sample ``j``
(``0 <= j < N``) of ISR ``k`` is taken at

    t = k / isr_hz + (sample_time_us * 1e-6 + j / (isr_hz * N))  mod  (1 / isr_hz)

(the within-ISR offset wraps into the ISR's own period, as ``params.sample_offset`` and the
float twin do; without the wrap, i.e. whenever ``sample_time + (N-1) T/N < T``, this is
``k/isr_hz + sample_time_us*1e-6 + j/(isr_hz N)``), and the resolver outputs, as fractions
of the ADC full scale (bipolar peak), are

    SIN = amp     * sin(p * theta[k]) * sin(2 pi f_ex t + phase) + dc_sin
    COS = amp_cos * cos(p * theta[k]) * sin(2 pi f_ex t + phase) + dc_cos

(``theta`` constant within an ISR; ``p`` the pole pairs unless ``electrical=True``), optionally
plus seeded Gaussian noise.  Codes: ``floor(2^(bits-1) * (1 + x) + 0.5)`` (round half up, as
``rdc.sim.adc``), clipped to ``0 .. 2^bits - 1``; mid-scale ``2^(bits-1)`` is zero volts.

Loop model
----------
The fixed-point tracking loop (``firmware_model.tracking.rdc_update``) is linear in its error
signal.  ``loop_impulse_l1`` simulates the deviation dynamics of that loop, with the ideal
integer-unit gains, for four injection points and returns the l1 norms of the impulse
responses to the three observable outputs; any bounded injection sequence ``|u[k]| <= U``
then moves the output by at most ``U * l1`` (the loop is linear and time-invariant, so this
is a rigorous bound over any run of at most ``n`` ISRs).  ``discrete_tf`` is the transfer
function of the same forward-Euler loop; ``continuous_tf`` equation (1).
"""

import math

import numpy as np

from firmware_model.cordic import ATAN_TABLE

TURN = 2.0**32
HALF_TURN = 2.0**31
LSB_PER_RAD = TURN / (2.0 * math.pi)

_CFG_KEYS = (
    "isr_hz",
    "excitation_hz",
    "samples_per_isr",
    "sample_time_us",
    "carrier_phase_deg",
    "adc_bits",
    "pole_pairs",
)


def _get(cfg, key):
    return cfg[key] if isinstance(cfg, dict) else getattr(cfg, key)


def sample_offsets(cfg):
    """Within-ISR sample instants [s], shape (N,): ``(sample_time + j T/N) mod T``."""
    isr_hz = float(_get(cfg, "isr_hz"))
    n = int(_get(cfg, "samples_per_isr"))
    period = 1.0 / isr_hz
    off = float(_get(cfg, "sample_time_us")) * 1e-6 + np.arange(n, dtype=np.float64) * period / n
    return np.where(off >= period, off - period, off)


def sample_times(cfg, n_isr):
    """Sample instants [s], shape (n_isr, N): ``k/isr_hz`` plus ``sample_offsets``."""
    k = np.arange(n_isr, dtype=np.float64)[:, None]
    return k / float(_get(cfg, "isr_hz")) + sample_offsets(cfg)[None, :]


def synth_adc(
    cfg,
    theta,
    amp=0.7,
    amp_cos=None,
    dc_sin=0.0,
    dc_cos=0.0,
    noise_codes=0.0,
    seed=None,
    electrical=False,
    phase_deg=None,
):
    """ADC codes of the SIN and COS channels for one angle per ISR.

    Parameters
    ----------
    cfg : FirmwareConfig or dict
        Needs ``isr_hz`` [Hz], ``excitation_hz`` [Hz], ``samples_per_isr`` (N),
        ``sample_time_us`` [us], ``carrier_phase_deg`` [deg], ``adc_bits``, ``pole_pairs``.
    theta : array_like of float, shape (n_isr,)
        Angle per ISR [rad]: mechanical (multiplied by the pole pairs) unless ``electrical``.
    amp, amp_cos : float
        Carrier-peak amplitude of SIN (and COS; default ``amp``), fraction of the ADC full
        scale [-]; above 1 the codes clip.
    dc_sin, dc_cos : float
        DC offsets, fraction of full scale [-].
    noise_codes : float >= 0
        Standard deviation of additive Gaussian noise [ADC codes] (before rounding).
    seed : int or None
        Seed of ``numpy.random.default_rng`` for the noise.
    electrical : bool
        ``theta`` is already electrical.
    phase_deg : float or None
        Carrier phase of the signals [deg]; default ``cfg.carrier_phase_deg`` (the phase the
        firmware assumes, i.e. a calibrated drive).

    Returns
    -------
    (adc_sin, adc_cos) : ndarray of int32, shape (n_isr, N)
        Unsigned codes in ``0 .. 2^bits - 1``.
    """
    for key in _CFG_KEYS:
        _get(cfg, key)
    theta = np.asarray(theta, dtype=np.float64).reshape(-1)
    bits = int(_get(cfg, "adc_bits"))
    pp = 1 if electrical else int(_get(cfg, "pole_pairs"))
    if phase_deg is None:
        phase_deg = float(_get(cfg, "carrier_phase_deg"))
    amp_cos = amp if amp_cos is None else amp_cos
    t = sample_times(cfg, theta.size)
    car = np.sin(2.0 * math.pi * float(_get(cfg, "excitation_hz")) * t + math.radians(phase_deg))
    el = (pp * theta)[:, None]
    xs = amp * np.sin(el) * car + dc_sin
    xc = amp_cos * np.cos(el) * car + dc_cos
    mid = 2.0 ** (bits - 1)
    cs = mid * (1.0 + xs)
    cc = mid * (1.0 + xc)
    if noise_codes:
        rng = np.random.default_rng(seed)
        cs = cs + rng.normal(0.0, noise_codes, cs.shape)
        cc = cc + rng.normal(0.0, noise_codes, cc.shape)
    top = 2**bits - 1
    adc_sin = np.clip(np.floor(cs + 0.5), 0, top).astype(np.int32)
    adc_cos = np.clip(np.floor(cc + 0.5), 0, top).astype(np.int32)
    return adc_sin, adc_cos


def zeros_inputs(n_isr):
    """``i_fb`` (Q15) and ``v_cmd`` (vel Q16) arrays of zeros, for runs that do not use them."""
    return np.zeros(n_isr, np.int32), np.zeros(n_isr, np.int64)


# --- binary angles -------------------------------------------------------------------------


def rad_to_lsb(x):
    """Radians to binary-angle LSB (float, not wrapped)."""
    return np.asarray(x, dtype=np.float64) * LSB_PER_RAD


def wrap_lsb(x):
    """Wrap a float or int angle difference in LSB to [-2^31, 2^31)."""
    x = np.asarray(x, dtype=np.float64)
    return x - TURN * np.floor((x + HALF_TURN) / TURN)


def unwrap_int32(a):
    """Unwrap an int32 binary-angle sequence to int64 (each step taken as the wrapped diff)."""
    a = np.asarray(a, dtype=np.int64)
    d = (np.diff(a) + 2**31) % 2**32 - 2**31
    return np.concatenate(([a[0]], a[0] + np.cumsum(d)))


def speed_to_vel_q16(omega_el, isr_hz):
    """Electrical speed [rad/s] to the vel register (angle LSB per ISR, Q16), float."""
    return omega_el / isr_hz * LSB_PER_RAD * 65536.0


# --- the linear loop model -----------------------------------------------------------------

INJECTIONS = ("e", "i", "a", "v")
OUTPUTS = ("e", "v", "p")


def loop_matrices(kp, ki, kii=0.0, g=1.0):
    """State space of the tracking loop's deviation dynamics (one step per ISR).

    State ``x = [P, v_int, a_int]`` before the ISR (``P`` position [angle LSB], ``v_int``
    [vel Q16], ``a_int`` [acc Q16]); inputs ``u = [u_e, u_i, u_a, u_v]``: added to the error
    (angle LSB, err units), to the ``a_int`` integrator, to the acceleration ``a_o`` (also
    what enters ``v_int``) and to ``v_o``.  Gains ``kp`` [vel Q16 per LSB], ``ki``, ``kii``
    [acc Q16 per LSB] as in ``Compiled.ideal``; ``g`` the detector gain (1 for atan2, the
    amplitude ratio for the cross product).  Per ISR (``tracking.rdc_update``)::

        e = -g P + u_e;  a_int += kii e + u_i;  a = ki e + a_int + u_a
        v_int += a;  v = v_int + kp e + u_v;  P += v / 2^16

    Outputs ``y = [e, v, P_next]`` (``P_next`` is the ``prd`` register of that ISR).
    Returns ``(A, B, C, D)``.
    """
    s = 1.0 / 65536.0
    k3 = kp + ki + kii
    a_mat = np.array(
        [[1.0 - g * k3 * s, s, s], [-g * (ki + kii), 1.0, 1.0], [-g * kii, 0.0, 1.0]],
        dtype=np.float64,
    )
    b_mat = np.array(
        [[k3 * s, s, s, s], [ki + kii, 1.0, 1.0, 0.0], [kii, 1.0, 0.0, 0.0]], dtype=np.float64
    )
    c_mat = np.array([[-g, 0.0, 0.0], [-g * k3, 1.0, 1.0], a_mat[0]], dtype=np.float64)
    d_mat = np.array([[1.0, 0.0, 0.0, 0.0], [k3, 1.0, 1.0, 1.0], b_mat[0]], dtype=np.float64)
    return a_mat, b_mat, c_mat, d_mat


def loop_impulse(kp, ki, kii=0.0, n=4096, g=1.0):
    """Impulse responses, shape (n, 3 outputs, 4 inputs) (see ``loop_matrices``)."""
    a_mat, b_mat, c_mat, d_mat = loop_matrices(kp, ki, kii, g)
    h = np.empty((n, 3, 4))
    h[0] = d_mat
    m = b_mat.copy()
    for k in range(1, n):
        h[k] = c_mat @ m
        m = a_mat @ m
    return h


def loop_impulse_l1(kp, ki, kii=0.0, n=4096, g=1.0):
    """l1 norms of the impulse responses over ``n`` ISRs: ``{(out, inj): sum_k |h_k|}``.

    ``out`` in ``OUTPUTS`` ("e" err [LSB], "v" v_o [Q16], "p" prd [LSB]), ``inj`` in
    ``INJECTIONS``.  The spectral radius must be below 1 (a stable loop), else ValueError;
    with ``kii = 0`` the ``a_int`` state is a decoupled integrator (eigenvalue 1, excited only
    by ``u_i``), so only the ``(P, v_int)`` block is checked and the ``"i"`` norms grow with
    ``n`` (still a valid bound over ``n`` ISRs).
    """
    a_mat = loop_matrices(kp, ki, kii, g)[0]
    if kii == 0.0:
        a_mat = a_mat[:2, :2]
    rho = max(abs(np.linalg.eigvals(a_mat)))
    if not rho < 1.0:
        raise ValueError(f"loop_impulse_l1: loop not stable (spectral radius {rho})")
    l1 = np.abs(loop_impulse(kp, ki, kii, n, g)).sum(axis=0)
    return {
        (o, i): float(l1[a, b]) for a, o in enumerate(OUTPUTS) for b, i in enumerate(INJECTIONS)
    }


def discrete_tf(kp_d, ki_d, z):
    """``P_RD / P_RES`` of the forward-Euler loop at ``z`` (per-ISR gains).

    ``kp_d = K_P T`` and ``ki_d = K_I T^2`` (dimensionless).  From ``e = R - P``,
    ``v_int[k] = v_int[k-1] + ki_d e[k]``, ``v[k] = v_int[k] + kp_d e[k]``,
    ``P[k+1] = P[k] + v[k]``:  ``V = (kp_d + ki_d z/(z-1)) E``, ``P = V/(z-1)``, so

        H(z) = ((kp_d + ki_d) z - kp_d) / (z^2 + (kp_d + ki_d - 2) z + 1 - kp_d)
    """
    z = np.asarray(z, dtype=np.complex128)
    return ((kp_d + ki_d) * z - kp_d) / (z * z + (kp_d + ki_d - 2.0) * z + 1.0 - kp_d)


def continuous_tf(kp, ki, f_hz):
    """Equation (1), ``(K_P s + K_I) / (s^2 + K_P s + K_I)`` at ``s = j 2 pi f`` [Hz]."""
    s = 2j * math.pi * np.asarray(f_hz, dtype=np.float64)
    return (kp * s + ki) / (s * s + kp * s + ki)


def sine_fit(y, omega):
    """Least-squares fit ``y[k] ~ Re(Y e^{j omega k}) + c`` over the samples given.

    Returns ``(Y, w)``: the complex amplitude and ``w``, the worst-case sensitivity
    ``sup |dY| / max|dy|`` of the fit (the l2 norm of the two pinv rows' l1 norms), so a
    perturbation ``|d[k]| <= D`` moves ``Y`` by at most ``w * D``.
    """
    y = np.asarray(y, dtype=np.float64)
    k = np.arange(y.size, dtype=np.float64)
    x = np.column_stack((np.cos(omega * k), np.sin(omega * k), np.ones_like(k)))
    pinv = np.linalg.pinv(x)
    c = pinv @ y
    w = math.hypot(np.abs(pinv[0]).sum(), np.abs(pinv[1]).sum())
    return complex(c[0], -c[1]), w


def loop_simulate(kp, ki, kii, u_e, g=1.0):
    """Ideal (float, linear) loop driven at the error input, from a zero state.

    ``u_e[k]`` is added to the error of ISR ``k`` (the reference angle in LSB, unwrapped, for
    ``e = R - P``).  Returns ``(e, v, p_next)`` per ISR (see ``loop_matrices``): the ideal
    forward-Euler loop's error, velocity (Q16) and next position, to separate the transient
    and the tracking of the motion itself from the fixed-point and quantisation effects.
    """
    a_mat, b_mat, c_mat, d_mat = loop_matrices(kp, ki, kii, g)
    u_e = np.asarray(u_e, dtype=np.float64)
    n = u_e.size
    x = np.zeros(3)
    y = np.empty((n, 3))
    a_col, b_col = b_mat[:, 0], d_mat[:, 0]
    for k in range(n):
        y[k] = c_mat @ x + b_col * u_e[k]
        x = a_mat @ x + a_col * u_e[k]
    return y[:, 0], y[:, 1], y[:, 2]


# --- angle error bounds --------------------------------------------------------------------


def cordic_bound_lsb(n):
    """Worst-case CORDIC angle error for ``n`` iterations [LSB of the 2^32 turn].

    The bound derived and asserted in tests/test_cordic.py (``angle_bound_lsb``):
    ``a_(n-1) + sum_(i<n) |a_i - t_i| + 2 E_n`` (+1e-3 LSB for the float reference), with
    ``a_i = atan(2^-i)``, ``t_i`` the rounded table and ``E_n`` the floors' turning.
    """
    lsb_per_rad = HALF_TURN / math.pi
    table_err = sum(abs(math.atan(2.0**-i) * lsb_per_rad - int(ATAN_TABLE[i])) for i in range(n))
    gain = [1.0]
    for i in range(n):
        gain.append(gain[-1] * math.sqrt(1.0 + 4.0**-i))
    e_n = sum(1.0001 * math.sqrt(2.0) / (gain[i + 1] * 2.0**30 - 100.0) for i in range(1, n))
    return (math.atan(2.0 ** -(n - 1)) + 2.0 * e_n) * lsb_per_rad + table_err + 1e-3


def adc_angle_bound_rad(bits, amp):
    """Angle error of a demodulated vector of length ``amp`` (fraction of FS) from the ADC
    rounding alone [rad]: each channel off by <= 1/2 code = ``0.5 / 2^(bits-1)`` FS, so the
    vector turns by at most ``asin(sqrt2 * 0.5 / (2^(bits-1) amp))``."""
    return math.asin(math.sqrt(2.0) * 0.5 / (2.0 ** (bits - 1) * amp))
