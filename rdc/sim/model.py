"""A closed-loop run built from a resolved scenario: the ``Model`` and its kernel inputs.

``build(sc)`` judges what only the firmware and plant can (representable gains, timing)
and returns a ``Model``: the compiled firmware, the plant and resolver records and the
schedule of one ISR period (sample and apply events, the plant's zero-order-hold
matrices between them).  ``kernel_inputs`` is the one place a model becomes the jitted
kernel's records; ``rdc.sim.driver.simulate`` runs them.
"""

import math
from dataclasses import dataclass

import numpy as np

from firmware_model.params import sample_offset
from firmware_model.reference import (
    REF_STATE_DTYPE,
    new_reference_state,
    reference_params,
)
from firmware_model.registers import STATE_DTYPE
from rdc.scenario import ScenarioError, isr_count
from rdc.scenario.firmware_map import compile_firmware
from rdc.sim import timeline as tl
from rdc.sim.metrics import new_metrics
from rdc.sim.motion import MOTION_NAMES
from rdc.sim.plant import discretize, initial_state, plant_from_scenario
from rdc.sim.resolver import carrier, resolver_params

MAX_SUBSTEP_FRACTION = 8  # Coulomb friction (if any) re-decided >= 8 times per ISR period
WAVES = {
    "none": tl.WAVE_NONE,
    "step": tl.WAVE_STEP,
    "velocity_step": tl.WAVE_STEP,
    "sine": tl.WAVE_SINE,
    "velocity_sine": tl.WAVE_SINE,
    "chirp": tl.WAVE_CHIRP,
    "velocity_chirp": tl.WAVE_CHIRP,
    "velocity_ramp": tl.WAVE_RAMP,
}


@dataclass
class Model:
    """One scenario ready to simulate (``build``).

    Attributes
    ----------
    scenario : dict
        The resolved scenario (``rdc.scenario.load``).
    compiled : rdc.scenario.firmware_map.Compiled
        The firmware's configuration, parameters, tables, scales and gains.
    plant : numpy.void
        The plant's record (``rdc.sim.plant``), SI units.
    resolver : numpy.void
        The resolver's record (``rdc.sim.resolver``), SI units.
    schedule : dict
        The events of one ISR period and the plant's ZOH matrices between them
        (``_schedule``); ``latency_s`` [s] the sample-to-apply latency.
    n_isr : int >= 1
        ISRs in the run.
    reference : bool
        Run the float twin (``firmware_model.reference``) instead of the fixed-point
        firmware.
    gains : str
        The float twin's gains: ``"ideal"`` (unquantised, the default) or
        ``"quantised"`` (the fixed-point firmware's; ``reference.reference_params``).
    """

    scenario: dict
    compiled: object
    plant: np.void
    resolver: np.void
    schedule: dict
    n_isr: int
    reference: bool = False
    gains: str = "ideal"


def _schedule(sc, plant):
    """The sorted events of one period and the ZOH matrices of the intervals between them."""
    T = 1.0 / sc["run"]["isr_hz"]
    n = sc["adc"]["samples_per_isr"]
    t0 = sc["adc"]["sample_time_us"] * 1e-6
    lat = sc["plant"]["latency_us"]
    lat = T if lat is None else lat * 1e-6
    d = int(math.floor(lat / T + 1e-12))
    off = lat - d * T
    if abs(off) < 1e-15:
        off = 0.0
    # (a latency before the last sample is refused by scenario.load: _check_latency)
    samples = sorted((sample_offset(t0, j, n, T), j) for j in range(n))
    # Events: samples (kind 0) then the apply event (kind 1); at equal times samples first.
    events = [(t, 0, j) for t, j in samples] + [(off, 1, 0)]
    events.sort(key=lambda e: (e[0], e[1]))
    kinds = np.array([e[1] for e in events], np.int64)
    args = np.array([e[2] for e in events], np.int64)
    offs = np.array([e[0] for e in events], np.float64)
    bounds = [0.0] + [e[0] for e in events] + [T]
    lengths = {}
    int_idx = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        h = b - a
        if h <= 1e-15:
            int_idx.append(-1)
            continue
        key = round(h * 1e12)
        if key not in lengths:
            lengths[key] = (len(lengths), h)
        int_idx.append(lengths[key][0])
    m = max(1, len(lengths))
    phis = np.zeros((m, 5, 5))
    gammas = np.zeros((m, 5, 3))
    subs = np.ones(m, np.int64)
    for idx, h in lengths.values():
        ns = max(1, math.ceil(h / (T / MAX_SUBSTEP_FRACTION) - 1e-9))
        if plant["coulomb_nm"] == 0.0:
            # Without Coulomb friction the plant is linear and the ZOH step exact for any
            # length: one step per interval (the same in exact arithmetic as ns sub-steps,
            # different by rounding, ~1e-16 relative a step; saves ~75 ns an ISR).
            ns = 1
        phis[idx], gammas[idx] = discretize(plant, h, ns)
        subs[idx] = ns
    first = min(i for i, k in enumerate(kinds) if k == 0)
    last = max(i for i, k in enumerate(kinds) if k == 0)
    return {
        "kinds": kinds,
        "args": args,
        "offs": offs,
        "int_idx": np.array(int_idx, np.int64),
        "phis": phis,
        "gammas": gammas,
        "substeps": subs,
        "delay_periods": d,
        "latency_s": lat,
        "e_first": first,
        "e_last": last,
    }


def build(sc, reference=False, gains="ideal"):
    """A Model from a scenario resolved by ``rdc.scenario.load``/``loads`` (which checks
    every key and every rule between keys, the firmware's representable ranges included:
    a scenario that loads builds).

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    reference : bool
        Build the float twin instead of the fixed-point firmware.
    gains : str
        The float twin's gains, ``"ideal"`` or ``"quantised"`` (``Model.gains``).

    Returns
    -------
    Model
    """
    pl, rs = sc["plant"], sc["resolver"]
    try:
        plant = plant_from_scenario(pl)
        resolver = resolver_params(
            **{
                k: rs[k]
                for k in (
                    "pole_pairs",
                    "excitation_hz",
                    "excitation_v",
                    "ratio",
                    "phase_shift_deg",
                    "amplitude_imbalance",
                    "offset_sin_v",
                    "offset_cos_v",
                    "quadrature_deg",
                    "harmonic",
                    "noise_v_rms",
                    "envelope_offset_sin",
                    "envelope_offset_cos",
                )
            }
        )
    except ValueError as e:
        raise ScenarioError("plant/resolver", "", str(e)) from None
    compiled = compile_firmware(sc)
    n = isr_count(sc)
    return Model(sc, compiled, plant, resolver, _schedule(sc, plant), n, reference, gains)


WIRING = {
    "none": tl.FAULT_NONE,
    "sin_open": tl.FAULT_SIN_OPEN,
    "cos_open": tl.FAULT_COS_OPEN,
    "both_open": tl.FAULT_BOTH_OPEN,
    "excitation_lost": tl.FAULT_EXCITATION_LOST,
}


def _wave(section, amplitude_key, unit, rate_key=None, stop_s=0.0):
    w = tl.new_record(tl.WAVE_DTYPE)
    w["kind"] = WAVES[section["kind"]]
    w["amplitude"] = section[amplitude_key]
    w["frequency_hz"] = section["frequency_hz"]
    w["start_s"] = section["start_s"]
    w["stop_s"] = stop_s
    w["rate"] = section[rate_key] if rate_key else 0.0
    w["unit"] = unit
    return w


def _metrics_record(model):
    """The in-loop metrics accumulator of a run (rdc.sim.metrics): a velocity step's response
    up to a later disturbance (which is not part of it); err and ripple over the second
    half of the run, from the instant of its last ISR's first sample."""
    sc = model.scenario
    cm, di = sc["command"], sc["disturbance"]
    step = cm["kind"] == "velocity_step" and "motion" not in sc
    target = cm["amplitude_rpm"] * math.pi / 30.0
    later = di["kind"] != "none" and di["start_s"] > cm["start_s"]
    T = 1.0 / sc["run"]["isr_hz"]
    t_last = (model.n_isr - 1) * T + model.schedule["offs"][model.schedule["e_first"]]
    return new_metrics(
        target, cm["start_s"], di["start_s"] if later else math.inf, t_last / 2, step=step
    )


def _carrier_table(model):
    """The carrier at each sample instant of the first M = isr_hz / excitation_hz ISRs
    (the scenario makes M an integer, so it repeats with period M ISRs).  Evaluated at
    the small instants k T + t_j rather than at the growing run time, which is the same
    value in exact arithmetic and differs by the rounding of 2 pi f t (< 1e-12 at 0.1 s)."""
    sc = model.scenario
    isr_hz, f_ex = sc["run"]["isr_hz"], sc["resolver"]["excitation_hz"]
    m = round(isr_hz / f_ex)
    if m < 1 or abs(m * f_ex - isr_hz) > 1e-9 * isr_hz:
        raise ValueError(f"isr_hz / excitation_hz = {isr_hz / f_ex!r} is not an integer")
    T = 1.0 / isr_hz
    sched = model.schedule
    n_s = sc["adc"]["samples_per_isr"]
    table = np.zeros((m, n_s))
    for e, kind in enumerate(sched["kinds"]):
        if kind == tl.EV_SAMPLE:
            for k in range(m):
                table[k, sched["args"][e]] = carrier(k * T + sched["offs"][e], model.resolver)
    return table


def kernel_inputs(model, n_rec, decimate, record_regs, record_inputs, n_inputs=None):
    """The closed-loop kernel's records for a run (all but ``k0, n, noise``), and its
    ``Recording``: the one place a scenario becomes kernel inputs.

    Parameters
    ----------
    model : Model
    n_rec : int >= 0
        Rows of the SI trace (and of the registers) to allocate.
    decimate : int >= 1
        One row recorded every ``decimate`` ISRs.
    record_regs : bool
        Record the firmware's registers.
    record_inputs : bool
        Record the firmware's inputs of every ISR.
    n_inputs : int >= 0 or None
        ISRs of inputs to allocate when ``record_inputs`` (None: every ISR of the run; a
        streamed run holds a block, ``rdc.sim.driver.simulate``).

    Returns
    -------
    tuple
        The kernel's arguments after ``k0, n, noise``, and the ``rdc.sim.timeline.Recording``
        among them.
    """
    sc = model.scenario
    run, c, sched = sc["run"], model.compiled, model.schedule
    n_s = c.config.samples_per_isr
    prescribed = "motion" in sc
    cfg = tl.new_record(tl.CONFIG_DTYPE)
    cfg["isr_hz"] = run["isr_hz"]
    cfg["duration_s"] = run["duration_s"]
    cfg["use_float"] = model.reference
    cfg["prescribed"] = prescribed
    cfg["adc_bits"] = c.config.adc_bits
    cfg["adc_full_scale_v"] = sc["adc"]["full_scale_v"]
    cfg["fault_kind"] = WIRING[sc["resolver"]["fault"]]
    cfg["fault_start_s"] = sc["resolver"]["fault_start_s"]
    cfg["decimate"] = decimate
    cfg["record_regs"] = record_regs
    scales = tl.new_record(tl.SCALES_DTYPE)
    for name in tl.SCALES_DTYPE.names:
        scales[name] = c.scales[name]
    motion = tl.new_record(tl.MOTION_DTYPE)
    if prescribed:
        mo = sc["motion"]
        motion["kind"] = MOTION_NAMES[mo["kind"]]
        motion["speed_rad_s"] = mo["speed_rpm"] * math.pi / 30.0
        motion["amplitude_rad"] = math.radians(mo["amplitude_deg"])
        motion["frequency_hz"] = mo["frequency_hz"]
        motion["duration_s"] = run["duration_s"]
        motion["acceleration_rad_s2"] = mo["acceleration_rps2"] * 2.0 * math.pi
        top = mo["max_speed_rpm"]
        motion["max_speed_rad_s"] = math.inf if top is None else top * math.pi / 30.0
        motion["start_s"] = mo["start_s"]
    cmd = _wave(sc["command"], "amplitude_rpm", math.pi / 30.0, "ramp_rpm_per_s", run["duration_s"])
    dist = _wave(sc["disturbance"], "amplitude_nm", 1.0, stop_s=run["duration_s"])
    assert STATE_DTYPE.itemsize % 8 == 0  # copied as int64 words by the kernel
    st = np.zeros(1, STATE_DTYPE)
    fw = tl.Firmware(
        st[0],
        st.view(np.int64),
        c.params,
        c.tables,
        new_reference_state(),
        reference_params(c, model.gains),
        np.zeros((2, int(c.params["n_samples"])), np.int32),
    )
    plant = tl.Plant(initial_state(model.plant), model.plant, model.resolver)
    schedule = tl.Schedule(
        sched["kinds"],
        sched["args"],
        sched["offs"],
        sched["int_idx"],
        sched["phis"],
        sched["gammas"],
        sched["substeps"],
        int(sched["e_first"]),
        int(sched["e_last"]),
        int(sched["delay_periods"]),
        _carrier_table(model),
    )
    n_in = (model.n_isr if n_inputs is None else n_inputs) if record_inputs else 0
    regs = np.zeros(n_rec if (record_regs and not model.reference) else 0, STATE_DTYPE)
    rec = tl.Recording(
        np.zeros((len(tl.TRACE_COLUMNS), n_rec)),
        regs,
        regs.view(np.int64).reshape(regs.shape[0], STATE_DTYPE.itemsize // 8),
        np.zeros(n_rec if (record_regs and model.reference) else 0, REF_STATE_DTYPE),
        np.zeros((n_in, 2), np.int64),
        np.zeros((n_in, 2, n_s), np.int32),
        _metrics_record(model),
    )
    loop = tl.new_record(tl.LOOP_DTYPE)
    return (fw, plant, schedule, cfg, loop, scales, motion, cmd, dist, rec), rec
