"""What each column of ``trace.npz`` is: its group, unit and, for a register, the linear
conversion from its raw integer to SI.

Groups: ``plant`` (the simulated motor and the command it is given), ``estimates`` (the
firmware's outputs in SI, as ``rdc-emu run`` records them) and ``registers`` (every
firmware register ``reg_<name>`` as its raw integer, ``firmware_model.registers``).

A register's SI value is ``raw * factor`` [unit], the factor derived from the register's
format and unit in ``firmware_model.registers.STATE_FIELDS`` and the run's scenario
(``firmware_model.params.register_scales``; the ADC full scale; the CORDIC gain):

==============================  =========================================  ==========
format, unit                    factor                                     SI unit
==============================  =========================================  ==========
angle, elec / mech              2 pi / 2^32                                rad
Q16, angle LSB                  2 pi / 2^48                                rad
Q0, angle LSB                   2 pi / 2^32                                rad
Q16, vel                        ``vel_rad_s`` (mechanical)                 rad/s
Q0, angle LSB/ISR               ``vel_rad_s * 2^16`` (mechanical)          rad/s
Q16, acc                        ``acc_rad_s2`` (mechanical)                rad/s^2
Q15, cur / Q31, cur             ``cur_a`` / ``cur_a / 2^16``               A
Q15, ADC FS / Q31, ADC FS       ``full_scale_v / 2^15`` / ``/ 2^31``       V
Q31, ADC FS^2                   ``full_scale_v^2 / 2^31``                  V^2
Q31*K, ADC FS                   ``full_scale_v / 2^31 / K_n`` (CORDIC)     V
Q0 and bits (counts, flags)     none (the raw value)                       its unit
==============================  =========================================  ==========
"""

from dataclasses import dataclass

import numpy as np

from firmware_model.cordic import cordic_gain
from firmware_model.registers import STATE_FIELDS
from rdc.errors import ScenarioError
from rdc.scenario.firmware_map import compile_firmware

GROUPS = ("plant", "estimates", "registers")

# SI columns of trace.npz (rdc.sim.timeline.TRACE_COLUMNS): group, unit, meaning.
SI_COLUMNS = {
    "t": ("plant", "s", "time of the ISR's first ADC sample"),
    "theta": ("plant", "rad", "motor angle (mechanical)"),
    "omega": ("plant", "rad/s", "motor speed (mechanical)"),
    "alpha": ("plant", "rad/s^2", "motor acceleration (mechanical)"),
    "td": ("plant", "Nm", "disturbance (load) torque"),
    "iq": ("plant", "A", "torque current the motor carries"),
    "v_cmd": ("plant", "rad/s", "velocity command (mechanical; input of the firmware)"),
    "iq_cmd": ("estimates", "A", "current command (output of the firmware)"),
    "p_est": ("estimates", "rad", "position estimate (mechanical, unwrapped)"),
    "v_est": ("estimates", "rad/s", "velocity estimate (mechanical)"),
    "a_est": ("estimates", "rad/s^2", "acceleration estimate (mechanical)"),
    "td_est": ("estimates", "Nm", "disturbance torque estimate"),
    "err": ("estimates", "rad", "tracking error P_RES - P_RD (electrical)"),
}

_STATE = {f[0]: f for f in STATE_FIELDS}


@dataclass(frozen=True)
class Channel:
    """One exported column: ``name`` as in trace.npz, its ``group``, ``unit`` (SI), raw
    ``dtype``, ``factor`` (register raw -> SI; None: the value is SI or a count as it
    is) and ``comment`` (meaning, format)."""

    name: str
    group: str
    unit: str
    dtype: np.dtype
    factor: float | None
    comment: str

    @property
    def is_integer(self):
        return self.dtype.kind in "iu"


def register_factor(fmt, unit, ctx):
    """``(factor, si_unit)`` of a register of format ``fmt`` and unit ``unit``
    (``STATE_FIELDS``); ``factor`` None for counts and flags.  ``ctx``: the scenario's
    ``scales`` (``register_scales``), ``full_scale_v`` [V] and ``cordic_iter``.

    Scaling and overflow
    --------------------
    The factor is the SI value of one raw LSB, a float64 (powers of two exact; the
    others rounded once, as ``register_scales`` rounds them).  A raw value times it is
    within one float rounding of the exact SI value for any raw value up to 2^53 in
    magnitude (all registers are, int64 ones limited to +-2^48); nothing overflows.
    KeyError for a format and unit pair not in the table (module docstring).

    Parameters
    ----------
    fmt : str
        The register's format (``"Q15"``, ``"Q31"``, ...).
    unit : str
        The register's unit class (``STATE_FIELDS``).
    ctx : dict
        ``scales``, ``full_scale_v`` [V] and ``cordic_iter`` of the scenario.
    """
    s = ctx["scales"]
    fs = ctx["full_scale_v"]
    table = {
        ("angle", "elec"): (s["angle_rad_elec"], "rad"),
        ("angle", "mech"): (s["angle_rad_mech"], "rad"),
        ("Q16", "angle LSB"): (s["angle_rad_elec"] * 2.0**-16, "rad"),
        ("Q0", "angle LSB"): (s["angle_rad_elec"], "rad"),
        ("Q16", "vel"): (s["vel_rad_s"], "rad/s"),
        ("Q0", "angle LSB/ISR"): (s["vel_rad_s"] * 2.0**16, "rad/s"),
        ("Q16", "acc"): (s["acc_rad_s2"], "rad/s^2"),
        ("Q15", "cur"): (s["cur_a"], "A"),
        ("Q31", "cur"): (s["cur_a"] * 2.0**-16, "A"),
        ("Q15", "ADC FS"): (fs * 2.0**-15, "V"),
        ("Q31", "ADC FS"): (fs * 2.0**-31, "V"),
        ("Q31", "ADC FS^2"): (fs * fs * 2.0**-31, "V^2"),
        ("Q31*K", "ADC FS"): (fs * 2.0**-31 / cordic_gain(ctx["cordic_iter"]), "V"),
    }
    if fmt in ("Q0", "bits") and (fmt, unit) not in table:
        return None, unit
    return table[(fmt, unit)]


def scenario_context(sc):
    """The register-scale context (``register_factor``) of a resolved scenario.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    """
    c = compile_firmware(sc)
    return {
        "scales": c.scales,
        "full_scale_v": float(sc["adc"]["full_scale_v"]),
        "cordic_iter": int(c.params["cordic_iter"]),
    }


def channels(trace):
    """A :class:`Channel` per column of ``trace`` (``rdc.io.export.trace_file.Trace``),
    in file order; registers ``reg_<name>`` of ``STATE_FIELDS`` get their conversion.

    Parameters
    ----------
    trace : rdc.io.export.trace_file.Trace
        The run's trace file.
    """
    ctx = None
    out = []
    for name, col in trace.columns.items():
        reg = name[4:] if name.startswith("reg_") else None
        if reg is not None:  # raw integers, or floats in the same units (the float twin)
            if reg in _STATE:
                if ctx is None:
                    ctx = scenario_context(trace.scenario)
                _, _, fmt, unit, _, meaning = _STATE[reg]
                factor, si = register_factor(fmt, unit, ctx)
                out.append(Channel(name, "registers", si, col.dtype, factor, f"{meaning} ({fmt})"))
            else:
                out.append(Channel(name, "registers", "", col.dtype, None, "register"))
            continue
        group, unit, meaning = SI_COLUMNS.get(name, ("plant", "", "trace column"))
        out.append(Channel(name, group, unit, col.dtype, None, meaning))
    return out


def select(chans, columns):
    """The channels named in ``columns`` (a comma-separated text or a list: trace.npz
    names or the group names ``plant``, ``estimates``, ``registers``; None: all), in file
    order, ``t`` (the time) always first.  ScenarioError ``--columns`` for an unknown name.

    Parameters
    ----------
    chans : list of Channel
        Every channel (:func:`channels`).
    columns : str, list of str or None
        The names wanted.
    """
    if columns is None:
        return list(chans)
    names = columns.split(",") if isinstance(columns, str) else list(columns)
    names = [n.strip() for n in names if n.strip()]
    known = {c.name for c in chans}
    want = set()
    for n in names:
        if n in GROUPS:
            want |= {c.name for c in chans if c.group == n}
        elif n in known:
            want.add(n)
        else:
            raise ScenarioError(
                "--columns",
                columns if isinstance(columns, str) else ",".join(names),
                f"names of trace.npz columns or the groups {', '.join(GROUPS)}",
                f"{n!r} is not one; the columns are {', '.join(sorted(known))}",
            )
    if not want - {"t"}:
        raise ScenarioError("--columns", columns, "at least one column name besides t")
    return [c for c in chans if c.name == "t" or c.name in want]
