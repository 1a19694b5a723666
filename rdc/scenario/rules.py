"""Conditions between scenario keys: each declared once, as text for the reference page
(``doc``) and as the check :func:`rdc.scenario.resolve.load` runs (``check``).

The rules run in :data:`RULES` order on a scenario whose every value is already type- and
range-checked; the last one is the parameter compiler itself
(:func:`rdc.scenario.firmware_map.check_firmware`): what the firmware cannot represent,
named by scenario key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_model.registers import CARRIER_RATIOS
from firmware_model.sampling import sample_offsets
from rdc.fmt import fmt_num as _num
from rdc.fmt import fmt_value as _fmt_value
from rdc.scenario.firmware_map import check_firmware
from rdc.scenario.schema import FIELDS, ScenarioError

__all__ = ["EFFECTS", "EFFECTS_BY_KEY", "RULES", "Effect", "Rule", "inert_because", "rules_for"]

_PERIOD = "the ISR period 1e6 / run.isr_hz"


@dataclass(frozen=True)
class Rule:
    """A condition on ``key`` that involves other keys: ``doc`` goes into the reference
    table's allowed column, ``check(sc)`` raises ScenarioError naming ``key``.

    Parameters
    ----------
    key : str
        The scenario key ``"section.key"`` the condition is on (``""``: the firmware check,
        which names its own key).
    doc : str
        The condition as the reference page states it.
    check : callable
        ``check(sc)`` on a scenario whose values are type- and range-checked; raises
        ScenarioError.
    """

    key: str
    doc: str
    check: object


def _isr_txt(sc):
    return f"run.isr_hz = {_num(sc['run']['isr_hz'])}"


def _check_excitation(sc):
    isr_hz, ex = sc["run"]["isr_hz"], sc["resolver"]["excitation_hz"]
    ratio = isr_hz / ex
    n = round(ratio)
    if not (n in CARRIER_RATIOS and abs(ratio - n) <= 1e-9 * ratio):
        ns = " or ".join(str(k) for k in CARRIER_RATIOS)
        allowed = f"run.isr_hz / N for N = {ns} [Hz]"
        eg = " or ".join(_num(isr_hz / k) for k in CARRIER_RATIOS)
        raise ScenarioError(
            "resolver.excitation_hz",
            ex,
            allowed,
            f"must be {allowed} (e.g. {eg}): every ISR must see a carrier peak (one sample) "
            f"or half a carrier period (several samples); with {_isr_txt(sc)} the ratio "
            f"run.isr_hz / resolver.excitation_hz is {_num(ratio)}",
        )


def _check_samples(sc):
    n = sc["adc"]["samples_per_isr"]
    if n == 2 and round(sc["run"]["isr_hz"] / sc["resolver"]["excitation_hz"]) == 1:
        raise ScenarioError(
            "adc.samples_per_isr",
            n,
            "1, 4, 8 or 16 when run.isr_hz == resolver.excitation_hz (two samples a whole "
            "carrier period apart are not an orthogonal set: sum sin^2 depends on the phase)",
        )


def _check_sample_time(sc):
    t, period_us = sc["adc"]["sample_time_us"], 1e6 / sc["run"]["isr_hz"]
    if t is not None and not t < period_us:
        raise ScenarioError(
            "adc.sample_time_us",
            t,
            f"< the ISR period 1e6 / run.isr_hz = {_num(period_us)} [us] ({_isr_txt(sc)})",
        )


def _check_bandwidth(sc):
    bw, isr_hz = sc["firmware"]["bandwidth_hz"], sc["run"]["isr_hz"]
    if not bw < isr_hz / 4:
        raise ScenarioError(
            "firmware.bandwidth_hz",
            bw,
            f"< run.isr_hz / 4 = {_num(isr_hz / 4)} [Hz] ({_isr_txt(sc)})",
        )


def _check_amp_fractions(sc):
    lo, hi = sc["firmware"]["amp_low_fraction"], sc["firmware"]["amp_high_fraction"]
    if not hi > lo:
        raise ScenarioError(
            "firmware.amp_high_fraction", hi, f"> firmware.amp_low_fraction = {_num(lo)}"
        )


def _check_current_limit(sc):
    fw, pl = sc["firmware"]["current_limit_a"], sc["plant"]["current_limit_a"]
    if not fw <= pl:
        raise ScenarioError(
            "firmware.current_limit_a",
            fw,
            f"<= plant.current_limit_a = {_num(pl)} [A] (the firmware's current scale: "
            "Q15 full scale)",
        )


def _check_shaft(sc):
    pl = sc["plant"]
    if pl["load_inertia_kgm2"] > 0 and not pl["shaft_stiffness_nm_per_rad"] > 0:
        raise ScenarioError(
            "plant.shaft_stiffness_nm_per_rad",
            pl["shaft_stiffness_nm_per_rad"],
            f"> 0 [Nm/rad] when plant.load_inertia_kgm2 > 0 (plant.load_inertia_kgm2 = "
            f"{_num(pl['load_inertia_kgm2'])}; set it to 0 for a rigid shaft)",
        )


def _last_sample_s(sc):
    """Instant of the last ADC sample within the ISR period [s] (as the timeline orders)."""
    adc = sc["adc"]
    return max(sample_offsets(sc["run"]["isr_hz"], adc["samples_per_isr"], adc["sample_time_us"]))


def _check_latency(sc):
    lat, period_us = sc["plant"]["latency_us"], 1e6 / sc["run"]["isr_hz"]
    if lat is None:
        return
    if not lat <= 2 * period_us:
        raise ScenarioError(
            "plant.latency_us",
            lat,
            f"<= 2 ISR periods = {_num(2 * period_us)} [us] ({_isr_txt(sc)})",
        )
    # The same arithmetic as the timeline's schedule: whole periods, then the offset.
    T, lat_s = period_us * 1e-6, lat * 1e-6
    d = int(math.floor(lat_s / T + 1e-12))
    off = lat_s - d * T
    off = 0.0 if abs(off) < 1e-15 else off
    t_last = _last_sample_s(sc)
    if d == 0 and off < t_last:
        raise ScenarioError(
            "plant.latency_us",
            lat,
            f">= the last ADC sample instant {t_last * 1e6:.4g} [us] (adc.sample_time_us, "
            "adc.samples_per_isr) or >= one ISR period: the command cannot act before the "
            "ISR has its samples",
        )


def _below_nyquist(name):
    section, key = name.split(".")

    def check(sc):
        isr_hz = sc["run"]["isr_hz"]
        if section in sc and not sc[section][key] < isr_hz / 2:
            raise ScenarioError(
                name,
                sc[section][key],
                f"< run.isr_hz / 2 = {_num(isr_hz / 2)} [Hz] ({_isr_txt(sc)})",
            )

    return check


def _unused_under_motion(section, why):
    def check(sc):
        if "motion" not in sc:
            return
        for f in FIELDS[section].values():
            if sc[section][f.key] != f.default:
                raise ScenarioError(
                    f.name,
                    sc[section][f.key],
                    f"{_fmt_value(f.default)} (the default) under prescribed motion ([motion] "
                    f"present): {why}",
                )

    return check


@dataclass(frozen=True)
class Effect:
    """Key ``key`` has an effect only when ``used(sc)``: elsewhere it must keep its
    default, or a scenario (or a sweep axis over it) would set something that changes
    nothing.

    Parameters
    ----------
    key : str
        The scenario key ``"section.key"``.
    when : str
        The setting under which it has an effect, as the messages and the reference page
        state it (e.g. ``'firmware.angle = "cordic"'``).
    by : tuple of str
        The keys ``when`` is made of, whose values the message names.
    used : callable
        ``used(sc)``: True if ``key`` has an effect in the resolved scenario ``sc``.
    """

    key: str
    when: str
    by: tuple
    used: object


def _kinds(section, kinds):
    """``used`` of a key that only ``section.kind`` in ``kinds`` reads."""
    return lambda sc: sc[section]["kind"] in kinds


def _kind_effect(section, key, kinds):
    """The Effect of ``section.key``, which only ``section.kind`` in ``kinds`` reads."""
    if "none" in FIELDS[section]["kind"].choices and len(kinds) + 1 == len(
        FIELDS[section]["kind"].choices
    ):
        when = f'{section}.kind is not "none"'
    else:
        when = f"{section}.kind = " + " or ".join(f'"{k}"' for k in kinds)
    return Effect(f"{section}.{key}", when, (f"{section}.kind",), _kinds(section, kinds))


_CMD_ON = ("velocity_step", "velocity_sine", "velocity_chirp", "velocity_ramp")
_DIST_ON = ("step", "sine", "chirp")

#: Every key that has an effect only under some setting of other keys, and that setting.
#: (A section that is absent, ``[motion]`` under closed loop, has no keys to check;
#: ``[command]`` and ``[disturbance]`` under ``[motion]`` keep their defaults by the rules
#: above.  ``firmware.kt_over_j_est`` is not here although only the observer and the
#: decoupling read it: a sweep over it for both converter structures, as
#: ``examples/robustness.toml``, has the traditional loop's rows as the reference.)
EFFECTS = (
    _kind_effect("motion", "amplitude_deg", ("sine", "chirp", "step")),
    _kind_effect("motion", "frequency_hz", ("sine", "chirp")),
    _kind_effect("motion", "acceleration_rps2", ("ramp",)),
    _kind_effect("motion", "max_speed_rpm", ("ramp",)),
    _kind_effect("motion", "start_s", ("ramp", "step")),
    _kind_effect("command", "amplitude_rpm", _CMD_ON),
    _kind_effect("command", "frequency_hz", ("velocity_sine", "velocity_chirp")),
    _kind_effect("command", "start_s", _CMD_ON),
    _kind_effect("command", "ramp_rpm_per_s", ("velocity_ramp",)),
    _kind_effect("disturbance", "amplitude_nm", _DIST_ON),
    _kind_effect("disturbance", "frequency_hz", ("sine", "chirp")),
    _kind_effect("disturbance", "start_s", _DIST_ON),
    Effect("resolver.fault_start_s", 'resolver.fault is not "none"', ("resolver.fault",),
           lambda sc: sc["resolver"]["fault"] != "none"),
    Effect("firmware.kii", 'firmware.rdc = "observer"', ("firmware.rdc",),
           lambda sc: sc["firmware"]["rdc"] == "observer"),
    Effect("firmware.kii_fraction", 'firmware.rdc = "observer" and firmware.kii absent',
           ("firmware.rdc", "firmware.kii"),
           lambda sc: sc["firmware"]["rdc"] == "observer" and sc["firmware"]["kii"] is None),
    Effect("firmware.feedforward", 'firmware.rdc = "observer"', ("firmware.rdc",),
           lambda sc: sc["firmware"]["rdc"] == "observer"),
    Effect("firmware.cordic_iterations", 'firmware.angle = "cordic"', ("firmware.angle",),
           lambda sc: sc["firmware"]["angle"] == "cordic"),
    Effect("firmware.dc_shift", "firmware.dc_offset_removal = true",
           ("firmware.dc_offset_removal",), lambda sc: sc["firmware"]["dc_offset_removal"]),
    Effect("firmware.decoupling_filter_hz", "firmware.decoupling = true",
           ("firmware.decoupling",), lambda sc: sc["firmware"]["decoupling"]),
)  # fmt: skip

#: ``EFFECTS_BY_KEY[name]`` -> the Effect of ``"section.key"`` (keys that always act: absent).
EFFECTS_BY_KEY = {e.key: e for e in EFFECTS}


def _get(sc, name):
    section, key = name.split(".")
    return sc[section][key]


def inert_because(sc, name):
    """Why key ``name`` has no effect in ``sc``, or ``None`` if it has one.

    Parameters
    ----------
    sc : dict
        A resolved scenario (values type- and range-checked).
    name : str
        A scenario key ``"section.key"``.

    Returns
    -------
    str or None
        ``'firmware.angle = "cmsis_q31"'`` (the values of the keys that make it inert), or
        ``None`` when the key acts (or its section is absent from ``sc``).
    """
    e = EFFECTS_BY_KEY.get(name)
    if e is None or name.split(".")[0] not in sc or e.used(sc):
        return None
    return ", ".join(f"{k} = {_fmt_value(_get(sc, k))}" for k in e.by)


def _default_text(f):
    return "absent" if f.default is None else f"{_fmt_value(f.default)} (the default)"


def _effect_check(e):
    f = FIELDS[e.key.split(".")[0]][e.key.split(".")[1]]

    def check(sc):
        if f.section not in sc or sc[f.section][f.key] == f.default:
            return
        now = inert_because(sc, e.key)
        if now is not None:
            default = _default_text(f)
            raise ScenarioError(
                e.key,
                sc[f.section][f.key],
                f"{default} unless {e.when}",
                f"must be {default} unless {e.when}: with {now} it has no effect; remove it",
            )

    return check


def _check_ramp_end(sc):
    mo = sc.get("motion")
    if mo is None or mo["kind"] != "ramp" or mo["max_speed_rpm"] is None:
        return
    top, w0, a = mo["max_speed_rpm"], mo["speed_rpm"], mo["acceleration_rps2"]
    if (top - w0) * a < 0:
        side = ">=" if a > 0 else "<="
        raise ScenarioError(
            "motion.max_speed_rpm",
            top,
            f"{side} motion.speed_rpm = {_num(w0)} [rpm] (the ramp accelerates at "
            f"motion.acceleration_rps2 = {_num(a)} rev/s^2 towards it)",
        )


#: Every condition between keys, in the order they are checked.
RULES = (
    Rule("resolver.excitation_hz", "run.isr_hz / excitation_hz must be 1 or 2", _check_excitation),
    Rule("adc.samples_per_isr", "not 2 when run.isr_hz == resolver.excitation_hz", _check_samples),
    Rule("adc.sample_time_us", f"< {_PERIOD}", _check_sample_time),
    Rule("firmware.bandwidth_hz", "< run.isr_hz / 4", _check_bandwidth),
    Rule("firmware.amp_high_fraction", "> firmware.amp_low_fraction", _check_amp_fractions),
    Rule("firmware.current_limit_a", "<= plant.current_limit_a", _check_current_limit),
    Rule("plant.shaft_stiffness_nm_per_rad", "> 0 when plant.load_inertia_kgm2 > 0", _check_shaft),
    Rule(
        "plant.latency_us",
        f"<= 2 * {_PERIOD}; >= the last ADC sample instant when below one period",
        _check_latency,
    ),
    *(
        Rule(name, "< run.isr_hz / 2", _below_nyquist(name))
        for name in (
            "command.frequency_hz",
            "motion.frequency_hz",
            "firmware.decoupling_filter_hz",
            "disturbance.frequency_hz",
        )
    ),
    Rule(
        "command.kind",
        "every [command] key at its default when [motion] is present",
        _unused_under_motion("command", "the rotor follows the profile, the loop is off"),
    ),
    Rule(
        "disturbance.kind",
        "every [disturbance] key at its default when [motion] is present",
        _unused_under_motion(
            "disturbance",
            "the rotor follows the profile, so a load torque would have no effect",
        ),
    ),
    *(
        Rule(e.key, f"no effect (keep the default) unless {e.when}", _effect_check(e))
        for e in EFFECTS
    ),
    Rule(
        "motion.max_speed_rpm",
        "ramp: on the side the acceleration goes ((max_speed_rpm - speed_rpm) * "
        "acceleration_rps2 >= 0)",
        _check_ramp_end,
    ),
    # Last: everything else the parameter compiler refuses, named by scenario key.
    Rule("", "", check_firmware),
)


def rules_for(name):
    """The documented conditions on key ``name``, joined by ``; ``.

    Parameters
    ----------
    name : str
        A scenario key ``"section.key"``.

    Returns
    -------
    str
        The ``doc`` of every rule on ``name`` in :data:`RULES` order (``""`` if none).
    """
    return "; ".join(r.doc for r in RULES if r.key == name)
