"""The motor and its mechanics: current loop, rigid or two-mass rotor, viscous and Coulomb friction.

Model
-----
Sign convention: the disturbance torque ``T_D`` *adds* to the motor torque.

Current loop (both models), first order with clipped reference::

    d iq/dt = w_c * (clip(iq_ref, -I_max, +I_max) - iq),    w_c = 2 pi current_bandwidth_hz

Rigid rotor (``load_inertia_kgm2 == 0``), one mass carrying everything::

    J dw/dt = K_T iq + T_D - B w + T_f,      T_f = -T_c sign(w) while moving

Two-mass (``load_inertia_kgm2 > 0``): the motor inertia ``J_m`` carries ``K_T iq``, the viscous
and the Coulomb friction; the load inertia ``J_l`` carries ``T_D``; a shaft of stiffness ``k``
and damping ``c`` joins them::

    T_s   = k (theta_m - theta_l) + c (w_m - w_l)           (shaft torque, motor -> load)
    J_m dw_m/dt = K_T iq - B w_m - T_s + T_f
    J_l dw_l/dt = T_s + T_D

State
-----
``x`` is a float64[N_STATES] array, indexed by the module constants
``IQ`` [A], ``THETA_M`` [rad, unwrapped mechanical], ``OMEGA_M`` [rad/s], ``THETA_L`` [rad],
``OMEGA_L`` [rad/s].  For the rigid model the load states *track the motor*: after every
sub-step ``advance`` sets ``x[THETA_L] = x[THETA_M]`` and ``x[OMEGA_L] = x[OMEGA_M]`` exactly
(and the rigid ``Phi``/``Gamma`` load rows are copies of the motor rows).  Because the state is a
plain 1-D array, a batch of scenarios can be held as a 2-D array ``(N_STATES, n_lanes)``.

Discretisation
--------------
The linear part ``dx/dt = A x + B u`` with ``u = [iq_ref_clipped, T_friction_on_motor, T_D]`` is
discretised exactly for a zero-order-hold input over one sub-step ``h = dt / substeps``
(``discretize``: matrix exponential of the augmented matrix, computed once in Python).  The only
nonlinearity, Coulomb friction, enters as the input ``u[1]`` and is re-decided at the start of each
sub-step by ``advance``; see ``advance`` for the stiction rule and the sub-step error.

Parameters are a numpy structured record (``PLANT_DTYPE``, float64 fields, built and validated
by ``plant_params`` / ``plant_from_scenario``); numba passes it to the kernels by
reference.  The kernels read fields as ``rec["name"]``, which works both jitted and in
``.py_func`` (attribute access works only under numba).
"""

import math

import numpy as np
import scipy.linalg
from numba import njit

# State vector indices (float64[N_STATES]).
IQ = 0  # q-axis (torque-producing) current [A]
THETA_M = 1  # motor angle, mechanical, unwrapped [rad]
OMEGA_M = 2  # motor speed [rad/s]
THETA_L = 3  # load angle [rad] (rigid: equal to THETA_M)
OMEGA_L = 4  # load speed [rad/s] (rigid: equal to OMEGA_M)
N_STATES = 5

# Input vector indices of Gamma's columns.
U_IQ_REF = 0  # clipped current reference [A]
U_FRICTION = 1  # friction torque acting on the motor inertia [Nm] (signed, adds)
U_TD = 2  # disturbance torque [Nm] (adds; on the load, or on the single mass if rigid)
N_INPUTS = 3

# Parameter record layout.  All fields float64, SI units.
PLANT_DTYPE = np.dtype(
    [
        ("inertia_kgm2", np.float64),  # motor inertia J_m (rigid: the whole inertia) [kg m^2]
        ("kt_nm_per_a", np.float64),  # torque constant K_T [Nm/A]
        ("current_bandwidth_hz", np.float64),  # current-loop bandwidth [Hz]
        ("current_limit_a", np.float64),  # current reference clip I_max [A]
        ("viscous_nms", np.float64),  # viscous friction B on the motor [Nm s/rad]
        ("coulomb_nm", np.float64),  # Coulomb friction T_c on the motor [Nm]
        ("load_inertia_kgm2", np.float64),  # load inertia J_l [kg m^2]; 0 = rigid
        ("shaft_stiffness_nm_per_rad", np.float64),  # shaft stiffness k [Nm/rad]
        ("shaft_damping_nms_per_rad", np.float64),  # shaft damping c [Nm s/rad]
    ]
)


def _check(name, value, low, low_inclusive, allowed):
    """Validate one float field: finite and above ``low``; return it as float."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number; allowed: {allowed}") from None
    ok = math.isfinite(v) and (v >= low if low_inclusive else v > low)
    if not ok:
        raise ValueError(f"{name} = {value!r} is out of range; allowed: {allowed}")
    return v


def plant_params(
    *,
    inertia_kgm2,
    kt_nm_per_a,
    current_bandwidth_hz,
    current_limit_a,
    viscous_nms,
    coulomb_nm,
    load_inertia_kgm2,
    shaft_stiffness_nm_per_rad,
    shaft_damping_nms_per_rad,
):
    """Build a validated plant parameter record (``PLANT_DTYPE``).

    Every field is required: the defaults live in the scenario schema (``[plant]`` in
    ``rdc.scenario``) only; ``plant_from_scenario`` builds the record from a resolved
    scenario.

    Parameters
    ----------
    inertia_kgm2 : float > 0
        Motor inertia ``J_m`` [kg m^2]; the whole inertia when rigid.
    kt_nm_per_a : float > 0
        Torque constant ``K_T`` [Nm/A].
    current_bandwidth_hz : float > 0
        Current-loop bandwidth [Hz].
    current_limit_a : float > 0
        Current reference clip ``I_max`` [A].
    viscous_nms : float >= 0
        Viscous friction ``B`` on the motor [Nm s/rad].
    coulomb_nm : float >= 0
        Coulomb (and static, equal) friction ``T_c`` on the motor [Nm].
    load_inertia_kgm2 : float >= 0
        Load inertia ``J_l`` [kg m^2]; 0 selects the rigid model.
    shaft_stiffness_nm_per_rad : float >= 0
        Shaft stiffness ``k`` [Nm/rad]; must be > 0 when ``load_inertia_kgm2 > 0``.
    shaft_damping_nms_per_rad : float >= 0
        Shaft damping ``c`` [Nm s/rad].

    Returns
    -------
    numpy.void
        A record of ``PLANT_DTYPE`` (``np.zeros(1, PLANT_DTYPE)[0]``), accepted by the kernels.

    Raises
    ------
    ValueError
        Naming the field, its value and the allowed range.
    """
    rec = np.zeros(1, PLANT_DTYPE)[0]
    rec["inertia_kgm2"] = _check("inertia_kgm2", inertia_kgm2, 0.0, False, "finite, > 0 kg m^2")
    rec["kt_nm_per_a"] = _check("kt_nm_per_a", kt_nm_per_a, 0.0, False, "finite, > 0 Nm/A")
    rec["current_bandwidth_hz"] = _check(
        "current_bandwidth_hz", current_bandwidth_hz, 0.0, False, "finite, > 0 Hz"
    )
    rec["current_limit_a"] = _check("current_limit_a", current_limit_a, 0.0, False, "finite, > 0 A")
    rec["viscous_nms"] = _check("viscous_nms", viscous_nms, 0.0, True, "finite, >= 0 Nm s/rad")
    rec["coulomb_nm"] = _check("coulomb_nm", coulomb_nm, 0.0, True, "finite, >= 0 Nm")
    jl = _check("load_inertia_kgm2", load_inertia_kgm2, 0.0, True, "finite, >= 0 kg m^2")
    rec["load_inertia_kgm2"] = jl
    if jl > 0.0:
        k = _check(
            "shaft_stiffness_nm_per_rad",
            shaft_stiffness_nm_per_rad,
            0.0,
            False,
            "finite, > 0 Nm/rad when load_inertia_kgm2 > 0",
        )
    else:
        k = _check(
            "shaft_stiffness_nm_per_rad", shaft_stiffness_nm_per_rad, 0.0, True, "finite, >= 0"
        )
    rec["shaft_stiffness_nm_per_rad"] = k
    rec["shaft_damping_nms_per_rad"] = _check(
        "shaft_damping_nms_per_rad", shaft_damping_nms_per_rad, 0.0, True, "finite, >= 0"
    )
    return rec


def plant_from_scenario(plant_section):
    """The ``PLANT_DTYPE`` record of a resolved scenario's ``[plant]`` section.

    Parameters
    ----------
    plant_section : dict (a resolved scenario's ``[plant]``)
    """
    return plant_params(**{name: plant_section[name] for name in PLANT_DTYPE.names})


def is_rigid(params):
    """True when ``params`` selects the rigid (one-mass) model (``load_inertia_kgm2 == 0``).

    Parameters
    ----------
    params : PLANT_DTYPE record
    """
    return float(params["load_inertia_kgm2"]) == 0.0


def resonance_hz(params):
    """Two-mass anti-resonance and resonance frequencies (undamped).

    Parameters
    ----------
    params : PLANT_DTYPE record

    Returns
    -------
    (f_anti, f_res) : tuple of float
        ``f_anti = sqrt(k / J_l) / (2 pi)`` [Hz]: the zero of the motor-speed response to motor
        torque (the load alone oscillating on the shaft, motor held);
        ``f_res = sqrt(k (J_m + J_l) / (J_m J_l)) / (2 pi)`` [Hz]: the free oscillation of the two
        masses against each other.  ``(inf, inf)`` for the rigid model.
    """
    jm = float(params["inertia_kgm2"])
    jl = float(params["load_inertia_kgm2"])
    k = float(params["shaft_stiffness_nm_per_rad"])
    if jl == 0.0:
        return (math.inf, math.inf)
    f_anti = math.sqrt(k / jl) / (2.0 * math.pi)
    f_res = math.sqrt(k * (jm + jl) / (jm * jl)) / (2.0 * math.pi)
    return (f_anti, f_res)


def continuous_model(params):
    """Continuous-time linear part ``dx/dt = A x + B u`` of the plant.

    Parameters
    ----------
    params : PLANT_DTYPE record

    Returns
    -------
    (A, B) : float64 arrays of shape (N_STATES, N_STATES) and (N_STATES, N_INPUTS)
        Inputs ``u = [iq_ref_clipped [A], T_friction_on_motor [Nm], T_D [Nm]]``.  For the rigid
        model the load rows are zero (``discretize`` makes them copies of the motor rows).
    """
    jm = float(params["inertia_kgm2"])
    kt = float(params["kt_nm_per_a"])
    wc = 2.0 * math.pi * float(params["current_bandwidth_hz"])
    bv = float(params["viscous_nms"])
    jl = float(params["load_inertia_kgm2"])
    k = float(params["shaft_stiffness_nm_per_rad"])
    c = float(params["shaft_damping_nms_per_rad"])
    a = np.zeros((N_STATES, N_STATES))
    b = np.zeros((N_STATES, N_INPUTS))
    a[IQ, IQ] = -wc
    b[IQ, U_IQ_REF] = wc
    a[THETA_M, OMEGA_M] = 1.0
    a[OMEGA_M, IQ] = kt / jm
    a[OMEGA_M, OMEGA_M] = -bv / jm
    b[OMEGA_M, U_FRICTION] = 1.0 / jm
    if jl == 0.0:
        b[OMEGA_M, U_TD] = 1.0 / jm
    else:
        a[OMEGA_M, THETA_M] = -k / jm
        a[OMEGA_M, OMEGA_M] = -(bv + c) / jm
        a[OMEGA_M, THETA_L] = k / jm
        a[OMEGA_M, OMEGA_L] = c / jm
        a[THETA_L, OMEGA_L] = 1.0
        a[OMEGA_L, THETA_M] = k / jl
        a[OMEGA_L, OMEGA_M] = c / jl
        a[OMEGA_L, THETA_L] = -k / jl
        a[OMEGA_L, OMEGA_L] = -c / jl
        b[OMEGA_L, U_TD] = 1.0 / jl
    return a, b


def discretize(params, dt, substeps=1):
    """Exact zero-order-hold discretisation of the linear part for one sub-step ``dt/substeps``.

    ``expm([[A, B], [0, 0]] * h) = [[Phi, Gamma], [0, I]]`` with ``h = dt / substeps``, so that
    ``x[n+1] = Phi x[n] + Gamma u[n]`` is exact for inputs held constant over the sub-step.

    Parameters
    ----------
    params : PLANT_DTYPE record
    dt : float > 0
        Control period [s] (one call of ``advance``).
    substeps : int >= 1
        Sub-steps per period; Coulomb friction is re-decided at each.

    Returns
    -------
    (phi, gamma) : C-contiguous float64 arrays, shapes (N_STATES, N_STATES), (N_STATES, N_INPUTS)
        Inputs ``u = [iq_ref_clipped, T_friction_on_motor, T_D]``.  Rigid model: the load rows
        are copies of the motor rows and the load columns are zero, so the load tracks the motor.

    Raises
    ------
    ValueError
        For ``dt`` not finite > 0 or ``substeps`` not an integer >= 1.
    """
    dt = _check("dt", dt, 0.0, False, "finite, > 0 s")
    if isinstance(substeps, bool) or int(substeps) != substeps or int(substeps) < 1:
        raise ValueError(f"substeps = {substeps!r} is out of range; allowed: integer >= 1")
    h = dt / int(substeps)
    a, b = continuous_model(params)
    m = np.zeros((N_STATES + N_INPUTS, N_STATES + N_INPUTS))
    m[:N_STATES, :N_STATES] = a
    m[:N_STATES, N_STATES:] = b
    e = scipy.linalg.expm(m * h)
    phi = np.array(e[:N_STATES, :N_STATES], dtype=np.float64, order="C")
    gamma = np.array(e[:N_STATES, N_STATES:], dtype=np.float64, order="C")
    if float(params["load_inertia_kgm2"]) == 0.0:
        phi[THETA_L, :] = phi[THETA_M, :]
        phi[OMEGA_L, :] = phi[OMEGA_M, :]
        gamma[THETA_L, :] = gamma[THETA_M, :]
        gamma[OMEGA_L, :] = gamma[OMEGA_M, :]
    elif phi[THETA_L, THETA_L] == 0.0:
        # Phi[THETA_L, THETA_L] == 0 is advance's rigid marker; a two-mass Phi hits it only for
        # a sub-step tuned to cos(w_res h) = -J_l/J_m exactly, far beyond any useful sub-step.
        raise ValueError(
            f"dt/substeps = {h!r} s gives a degenerate two-mass Phi; allowed: a shorter sub-step"
        )
    return phi, gamma


@njit(cache=True)
def _row(phi, gamma, x, j, u0, u1, u2):
    """Row ``j`` of ``Phi x + Gamma u`` (scalar, no allocation)."""
    s = gamma[j, 0] * u0 + gamma[j, 1] * u1 + gamma[j, 2] * u2
    for k in range(N_STATES):
        s += phi[j, k] * x[k]
    return s


@njit(cache=True)
def _step(phi, gamma, x, u0, u1, u2):
    """``x <- Phi x + Gamma u`` in place (locals, no allocation)."""
    n0 = _row(phi, gamma, x, 0, u0, u1, u2)
    n1 = _row(phi, gamma, x, 1, u0, u1, u2)
    n2 = _row(phi, gamma, x, 2, u0, u1, u2)
    n3 = _row(phi, gamma, x, 3, u0, u1, u2)
    n4 = _row(phi, gamma, x, 4, u0, u1, u2)
    x[0] = n0
    x[1] = n1
    x[2] = n2
    x[3] = n3
    x[4] = n4


@njit(cache=True)
def _row3(phi, gamma, x, j, u0, u2):
    """Row ``j`` of ``Phi x + Gamma u`` for the rigid model without friction input: the
    load columns of Phi and ``u[1]`` are zero there, so the terms are skipped (the same sum
    in the same order as ``_row``, which only adds zeros to it)."""
    return (
        gamma[j, 0] * u0 + gamma[j, 2] * u2 + phi[j, 0] * x[0] + phi[j, 1] * x[1] + phi[j, 2] * x[2]
    )


@njit(cache=True)
def _step_rigid_free(phi, gamma, x, u0, u2):
    """``_step`` for the rigid model with no friction torque; the load copies the motor.

    Buys ~60 % of the plant's time in the default loop: 3 rows of 5 terms instead of
    5 rows of 8 (and no friction decision)."""
    n0 = _row3(phi, gamma, x, 0, u0, u2)
    n1 = _row3(phi, gamma, x, 1, u0, u2)
    n2 = _row3(phi, gamma, x, 2, u0, u2)
    x[0] = n0
    x[1] = n1
    x[2] = n2
    x[3] = n1
    x[4] = n2


@njit(cache=True)
def clip_current(iq_ref, i_max):
    """Clip a current reference to ``[-i_max, +i_max]`` [A].

    Parameters
    ----------
    iq_ref, i_max : float (i_max > 0)
        The current reference and its limit [A].
    """
    if iq_ref > i_max:
        return i_max
    if iq_ref < -i_max:
        return -i_max
    return iq_ref


@njit(cache=True)
def advance(x, phi, gamma, substeps, iq_ref, t_d, coulomb_nm, i_max):
    """Advance the plant state in place by one period ``dt = substeps * h``.

    Inputs are held constant over the period (zero-order hold).  Coulomb friction is decided at
    the start of every sub-step from the current state; it is the only nonlinear part.

    Stiction rule (static friction = Coulomb friction ``T_c``).  With ``g = Gamma[OMEGA_M,
    U_FRICTION]`` (motor speed gained per Nm of friction over a sub-step, ~ ``h / J_m``), let
    ``w_free`` be the motor speed the linear model reaches at the end of the sub-step with no
    friction, ``T_stop = -w_free / g`` the constant friction that brings the speed to exactly
    zero at the end of the sub-step, and ``T_rest`` the same for the state with its motor speed
    set to zero: the friction that holds a rotor at rest against the current, the shaft and
    ``T_D`` (the sub-step-average driving torque, sign flipped).

    * stuck (``x[OMEGA_M] == 0.0``): if ``|T_rest| <= T_c`` the rotor stays stuck: friction
      ``T_rest`` is applied to the rest of the state and ``THETA_M``, ``OMEGA_M`` are held exactly
      (no chatter); otherwise it breaks away with kinetic friction ``-T_c sign(w_free)``.
    * moving with sign ``s``: friction ``-T_c s``.  If the speed would reach or cross zero in this
      sub-step, then if ``|T_rest| <= T_c`` the rotor stops: ``T_stop`` is applied (then
      ``|T_stop| <= T_c``) and ``OMEGA_M`` is set to exactly 0, stuck from the next sub-step;
      otherwise it reverses and the friction is the time-average of ``-T_c s`` before and
      ``+T_c s`` after the crossing instant, which is estimated by linear interpolation of the
      speed (exact for a rigid rotor under constant torque).

    Sub-step error (``h = dt / substeps``).  The linear part is exact (ZOH), and so is the
    friction between zero crossings of the motor speed, since it is constant there: away from
    zero speed the result does not depend on ``substeps``.  Errors arise only in a sub-step where
    the speed reaches zero: a stop is moved to the end of that sub-step (speed error after it: 0;
    position error at most ``|a| h^2 / 2`` per stop, ``a`` the deceleration before it); at a
    reversal the crossing instant is interpolated (speed error below ``2 T_c h / J_m``, usually
    far smaller); a stick/break-away decision uses the sub-step-average driving torque and so
    can be late by at most one sub-step.  Two-mass with the motor held: the hold friction is
    constant over a sub-step, so the load's motion includes the motor's small within-sub-step
    motion; it shows as a slight artificial damping of the load ringing against the held motor,
    scaling as ``h^3`` (measured, ``J_l/J_m = 3``: relative amplitude loss per load period
    1.7e-5 at ``2 pi f_anti h = 0.036``, 2.2e-6 at 0.018).

    Parameters
    ----------
    x : float64[N_STATES]
        State (updated in place): ``IQ`` [A], ``THETA_M`` [rad], ``OMEGA_M`` [rad/s],
        ``THETA_L`` [rad], ``OMEGA_L`` [rad/s].
    phi, gamma : float64 arrays from ``discretize(params, dt, substeps)``
    substeps : int >= 1
        The same ``substeps`` as given to ``discretize``.
    iq_ref : float
        Current reference [A] (clipped to ``+-i_max`` here).
    t_d : float
        Disturbance torque [Nm], adds to the motor torque (on the load if two-mass).
    coulomb_nm : float >= 0
        Coulomb friction ``T_c`` [Nm] (normally ``params["coulomb_nm"]``).
    i_max : float > 0
        Current limit [A] (normally ``params["current_limit_a"]``).
    """
    u0 = clip_current(iq_ref, i_max)
    tc = coulomb_nm
    g = gamma[OMEGA_M, U_FRICTION]
    rigid = phi[THETA_L, THETA_L] == 0.0  # discretize's rigid marker: load columns are zero
    for _ in range(substeps):
        w = x[OMEGA_M]
        if rigid and tc == 0.0 and w != 0.0:
            # No friction, moving: the branches below would apply a zero friction torque
            # (+-0.0), so this is the same step.  (At w == 0 the stuck test still runs.)
            _step_rigid_free(phi, gamma, x, u0, t_d)
            continue
        w_free = _row(phi, gamma, x, OMEGA_M, u0, 0.0, t_d)
        t_rest = -(w_free - phi[OMEGA_M, OMEGA_M] * w) / g
        if w == 0.0:
            if abs(t_rest) <= tc:
                th = x[THETA_M]
                _step(phi, gamma, x, u0, t_rest, t_d)
                x[THETA_M] = th
                x[OMEGA_M] = 0.0
            else:
                _step(phi, gamma, x, u0, -tc if w_free > 0.0 else tc, t_d)
        else:
            s = 1.0 if w > 0.0 else -1.0
            w_new = w_free - g * tc * s
            if w_new * s > 0.0:
                _step(phi, gamma, x, u0, -tc * s, t_d)
            elif abs(t_rest) <= tc:
                _step(phi, gamma, x, u0, -w_free / g, t_d)
                x[OMEGA_M] = 0.0
            else:
                f = w / (w - w_new)  # fraction of the sub-step before the crossing, (0, 1]
                _step(phi, gamma, x, u0, tc * s * (1.0 - 2.0 * f), t_d)
        if rigid:
            x[THETA_L] = x[THETA_M]
            x[OMEGA_L] = x[OMEGA_M]


@njit(cache=True, inline="always")
def advance_interval(x, phis, gammas, i, substeps, iq_ref, t_d, coulomb_nm, i_max):
    """``advance(x, phis[i], gammas[i], substeps, ...)``: the same arithmetic, but the
    rigid plant without friction is stepped here from ``phis[i, j, k]`` directly.

    Why: slicing ``phis[i]`` and passing arrays to a non-inlined function costs numba a
    reference-count increment and decrement per array (~55 ns of the default loop's
    ~110 ns plant time); the common case (rigid, no Coulomb friction, moving) needs
    neither.

    Parameters
    ----------
    x : ndarray of float64 (the plant state, advanced in place)
    phis, gammas : ndarray of float64 (the ZOH matrices of each interval of the period)
    i : int (the interval)
    substeps : int >= 1 (sub-steps of the interval: Coulomb friction)
    iq_ref, t_d, coulomb_nm, i_max : float
        Current reference [A], disturbance torque [Nm], Coulomb friction (>= 0) [Nm] and
        current limit (> 0) [A].
    """
    if coulomb_nm == 0.0 and phis[i, THETA_L, THETA_L] == 0.0:
        u0 = clip_current(iq_ref, i_max)
        for _ in range(substeps):
            if x[OMEGA_M] == 0.0:  # at rest: advance's stuck test decides
                advance(x, phis[i], gammas[i], 1, iq_ref, t_d, coulomb_nm, i_max)
                continue
            n0 = gammas[i, 0, 0] * u0 + gammas[i, 0, 2] * t_d + phis[i, 0, 0] * x[0]
            n0 = n0 + phis[i, 0, 1] * x[1] + phis[i, 0, 2] * x[2]
            n1 = gammas[i, 1, 0] * u0 + gammas[i, 1, 2] * t_d + phis[i, 1, 0] * x[0]
            n1 = n1 + phis[i, 1, 1] * x[1] + phis[i, 1, 2] * x[2]
            n2 = gammas[i, 2, 0] * u0 + gammas[i, 2, 2] * t_d + phis[i, 2, 0] * x[0]
            n2 = n2 + phis[i, 2, 1] * x[1] + phis[i, 2, 2] * x[2]
            x[0] = n0
            x[1] = n1
            x[2] = n2
            x[3] = n1
            x[4] = n2
        return
    advance(x, phis[i], gammas[i], substeps, iq_ref, t_d, coulomb_nm, i_max)


@njit(cache=True)
def shaft_torque(x, params):
    """Shaft torque motor -> load, ``k (theta_m - theta_l) + c (w_m - w_l)`` [Nm]; 0 if rigid.

    Parameters
    ----------
    x : ndarray of float64 (the plant state)
    params : PLANT_DTYPE record
    """
    if params["load_inertia_kgm2"] == 0.0:
        return 0.0
    return params["shaft_stiffness_nm_per_rad"] * (x[THETA_M] - x[THETA_L]) + params[
        "shaft_damping_nms_per_rad"
    ] * (x[OMEGA_M] - x[OMEGA_L])


@njit(cache=True)
def motor_accel(x, params, t_d, coulomb_nm):
    """Instantaneous motor acceleration ``dw_m/dt`` [rad/s^2] at state ``x`` (for the trace).

    Uses the continuous model (not the sub-step average).  At zero speed the stiction rule
    applies: if the driving torque's magnitude is at most ``T_c`` the acceleration is 0,
    otherwise the driving torque less ``T_c`` in its direction.

    Parameters
    ----------
    x : float64[N_STATES]
    params : PLANT_DTYPE record
    t_d : float
        Disturbance torque [Nm] (acts on the motor only in the rigid model).
    coulomb_nm : float >= 0
        Coulomb friction ``T_c`` [Nm].

    Returns
    -------
    float
        [rad/s^2]
    """
    w = x[OMEGA_M]
    drive = params["kt_nm_per_a"] * x[IQ] - params["viscous_nms"] * w - shaft_torque(x, params)
    if params["load_inertia_kgm2"] == 0.0:
        drive += t_d
    if w > 0.0:
        drive -= coulomb_nm
    elif w < 0.0:
        drive += coulomb_nm
    elif abs(drive) <= coulomb_nm:
        drive = 0.0
    elif drive > 0.0:
        drive -= coulomb_nm
    else:
        drive += coulomb_nm
    return drive / params["inertia_kgm2"]


@njit(cache=True)
def load_accel(x, params, t_d, coulomb_nm):
    """Instantaneous load acceleration ``dw_l/dt`` [rad/s^2]; the motor's if rigid.

    Parameters
    ----------
    x : ndarray of float64 (the plant state)
    params : PLANT_DTYPE record
    t_d, coulomb_nm : float
        Disturbance torque and Coulomb friction (>= 0) [Nm].
    """
    if params["load_inertia_kgm2"] == 0.0:
        return motor_accel(x, params, t_d, coulomb_nm)
    return (shaft_torque(x, params) + t_d) / params["load_inertia_kgm2"]


def initial_state(params, iq=0.0, theta_m=0.0, omega_m=0.0, theta_l=None, omega_l=None):
    """A new state vector (float64[N_STATES]).

    Parameters
    ----------
    params : PLANT_DTYPE record
    iq : float
        [A]
    theta_m, omega_m : float
        [rad], [rad/s]
    theta_l, omega_l : float or None
        [rad], [rad/s]; default (and always, if rigid) equal to the motor's: untwisted shaft.
    """
    x = np.zeros(N_STATES, dtype=np.float64)
    x[IQ] = iq
    x[THETA_M] = theta_m
    x[OMEGA_M] = omega_m
    rigid = is_rigid(params)
    x[THETA_L] = theta_m if (rigid or theta_l is None) else theta_l
    x[OMEGA_L] = omega_m if (rigid or omega_l is None) else omega_l
    return x
