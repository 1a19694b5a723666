"""Build a closed-loop run from a resolved scenario and drive the jitted loop in chunks.

``build(sc)`` validates what only the firmware and plant can judge
(representable gains, timing) and returns a ``Model``; ``simulate(model)``
runs it and returns a ``Result`` (SI trace columns, firmware registers,
final states).  Memory: the SI trace and the register records are
allocated for the recorded ISRs only (``run.decimate``); the noise is drawn
per chunk.  Same scenario and seed give the same bits.
"""

import math
import sys
import time
from dataclasses import dataclass, field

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
from rdc.sim import ranges as rg
from rdc.sim import timeline as tl
from rdc.sim.metrics import finish, new_metrics
from rdc.sim.motion import MOTION_NAMES
from rdc.sim.plant import discretize, initial_state, plant_from_scenario
from rdc.sim.resolver import carrier, resolver_params

CHUNK = 16000  # ISRs per jitted call: progress granularity and noise buffer size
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
    scenario: dict
    compiled: object
    plant: np.void
    resolver: np.void
    schedule: dict
    n_isr: int
    reference: bool = False


@dataclass
class Result:
    model: Model
    trace: dict
    regs: np.ndarray | None
    fw_state: np.void
    wall_s: float
    extra: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)  # rdc.sim.metrics.finish, full ISR rate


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


def build(sc, reference=False):
    """A Model from a scenario resolved by ``rdc.scenario.load``/``loads`` (which checks
    every key and every rule between keys, the firmware's representable ranges included:
    a scenario that loads builds)."""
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
    return Model(sc, compiled, plant, resolver, _schedule(sc, plant), isr_count(sc), reference)


def _progress(done, total, t0, stream):
    if stream is None:
        return
    frac = done / total
    bar = "#" * int(frac * 30)
    el = time.perf_counter() - t0
    stream.write(f"\r  [{bar:<30}] {frac * 100:5.1f}%  {done}/{total} ISRs  {el:6.1f} s")
    if done >= total:
        stream.write("\n")
    stream.flush()


WIRING = {
    "none": tl.FAULT_NONE,
    "sin_open": tl.FAULT_SIN_OPEN,
    "cos_open": tl.FAULT_COS_OPEN,
    "both_open": tl.FAULT_BOTH_OPEN,
    "excitation_lost": tl.FAULT_EXCITATION_LOST,
}

# Rows of the SI trace kept when run.record = false (nothing is written; the summary's
# metrics are accumulated at full rate in the loop, the rows serve the finiteness check).
SUMMARY_ROWS = 10_000
# What a run may allocate for its recording and outputs.
MEMORY_LIMIT_BYTES = 4 * 2**30
# Writing a recorded run (``rdc.cli.run.run_command``), measured as the rise of the peak
# resident set (VmHWM) on this machine: np.savez streams each array in chunks of at most
# 16 MiB (register fields are strided views, written chunk-wise, not copied: 3.4 MB for
# 480k rows); the plot (rdc.io.plots.run_plot, min/max envelopes) holds the time axis and
# five derived columns in full (48 B a row) plus a padded copy while it bins one (8 B),
# and matplotlib's figure: 13.7 / 18.6 / 31.0 MB for 32k / 160k / 480k rows, within
# 16 MiB + 64 B a row.  (The trace and registers measured exactly their size.)
NPZ_CHUNK_BYTES = 16 * 2**20
PLOT_FIXED_BYTES = 16 * 2**20
PLOT_BYTES_PER_ROW = 64


def memory_estimate(model, n_rec, record_regs, record_inputs):
    """Bytes a run allocates beyond the process's baseline, by buffer: every array the
    simulation holds and, for a recorded run (run.record), what writing its outputs adds."""
    sc = model.scenario
    n_s = sc["adc"]["samples_per_isr"]
    reg_size = (REF_STATE_DTYPE if model.reference else STATE_DTYPE).itemsize
    need = {
        "trace": n_rec * len(tl.TRACE_COLUMNS) * 8,  # handed out as views, not copied
        "registers": n_rec * reg_size if record_regs else 0,
        "inputs": model.n_isr * (2 * 8 + 2 * n_s * 4) if record_inputs else 0,
        "noise": 2 * CHUNK * n_s * 2 * 8,  # the draw and its scaled copy
    }
    if sc["run"]["record"]:
        need["npz"] = 3 * min(n_rec * 8, NPZ_CHUNK_BYTES)
        need["plot"] = PLOT_FIXED_BYTES + n_rec * PLOT_BYTES_PER_ROW
    need["total"] = sum(need.values())
    return need


def _check_memory(model, n_rec, record_regs, record_inputs):
    """Refuse, before allocating, a run whose recording would not fit (exit 2)."""
    sc = model.scenario
    need = memory_estimate(model, n_rec, record_regs, record_inputs)["total"]
    if need > MEMORY_LIMIT_BYTES:
        raise ScenarioError(
            "run.duration_s",
            sc["run"]["duration_s"],
            f"a run whose recording fits in {MEMORY_LIMIT_BYTES / 2**30:g} GiB (this one needs "
            f"{need / 2**30:.3g} GiB for {n_rec} recorded ISRs, its outputs included): "
            "shorten it, raise run.decimate or set run.record = false",
        )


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


def kernel_inputs(model, n_rec, decimate, record_regs, record_inputs):
    """The closed-loop kernel's records for a run (all but ``k0, n, noise``), and its
    ``Recording``: the one place a scenario becomes kernel inputs."""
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
        reference_params(c),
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
    n_in = model.n_isr if record_inputs else 0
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


def simulate(model, record_regs=True, progress=None, record_inputs=False, firmware=None):
    """Run the model; returns a Result.  ``progress``: a stream for a progress bar, or None.

    ``record_inputs``: also keep the firmware's inputs of every ISR (ADC codes, current
    feedback, velocity command) in ``Result.extra["inputs"]`` for golden vectors.
    ``firmware``: a C ISR (``rdc.sil.build.FirmwareC``) in place of the model, run in a
    child process by ``rdc.sil.loop.simulate_c`` (no registers, no inputs recorded).
    """
    if firmware is not None:
        rg.collector_for(model, None, firmware)  # run.ranges refused with a C ISR
        from rdc.sil.loop import simulate_c

        return simulate_c(model, firmware, progress)
    sc = model.scenario
    run = sc["run"]
    n = model.n_isr
    dec = run["decimate"]
    if not run["record"]:
        # Nothing is written but the summary: keep at most SUMMARY_ROWS rows, so memory
        # stays bounded however long the run.
        dec = max(dec, -(-n // SUMMARY_ROWS))
    n_rec = (n + dec - 1) // dec
    _check_memory(model, n_rec, record_regs, record_inputs)
    kernel_args, rec = kernel_inputs(model, n_rec, dec, record_regs, record_inputs)
    n_s = model.compiled.config.samples_per_isr
    rng = np.random.default_rng(run["seed"])
    sigma = float(model.resolver["noise_v_rms"])

    kernel, args = tl.closed_loop_kernel, kernel_args
    col = rg.collector_for(model, kernel_args[0])  # run.ranges: rdc.sim.ranges
    if col is not None:
        kernel, args = rg.ranges_kernel, (col, *kernel_args)

    def step(k0, m, noise):
        kernel(k0, m, noise, *args)

    # Compile (or load from the cache) outside the timing: a call that runs no ISR; once
    # the kernel is loaded in this process the call is skipped (~40 us a run, which
    # matters for the many short runs of a sweep).
    tc = time.perf_counter()
    if not kernel.signatures:
        step(0, 0, np.zeros((0, n_s, 2)))
    compile_s = time.perf_counter() - tc
    t0 = time.perf_counter()
    done = 0
    while done < n:
        m = min(CHUNK, n - done)
        if sigma > 0:
            noise = rng.standard_normal((m, n_s, 2)) * sigma
        else:
            noise = np.zeros((m, n_s, 2))
        step(done, m, noise)
        done += m
        _progress(done, n, t0, progress)
    wall = time.perf_counter() - t0
    extra = {"compile_s": compile_s}
    if col is not None:
        extra["ranges"] = rg.finish(col)
    if record_inputs:
        extra["inputs"] = {
            "adc_sin": rec.inputs_adc[:, 0, :],
            "adc_cos": rec.inputs_adc[:, 1, :],
            "i_fb": rec.inputs[:, 0],
            "v_cmd": rec.inputs[:, 1],
        }
    fw = kernel_args[0]
    cols = dict(zip(tl.TRACE_COLUMNS, rec.trace, strict=True))  # contiguous rows, no copy
    return Result(
        model,
        cols,
        rec.ref_regs if model.reference else rec.regs,
        fw.ref_state if model.reference else fw.state,
        wall,
        extra,
        finish(rec.metrics),
    )


def progress_stream(n_isr):
    """stderr for long runs on a terminal, else None."""
    return sys.stderr if (n_isr >= 4 * CHUNK and sys.stderr.isatty()) else None
