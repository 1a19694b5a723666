"""What each stage of the closed loop costs per ISR (default scenario, one sample per ISR,
1.5 LSB rms noise): the resolver model, the ADC, the plant (its ZOH steps, the
acceleration and the disturbance), the metrics accumulator, the recording of one trace row
and one register row, and the firmware ISR; each timed alone in a jitted loop over the
inputs of a real run (its ADC codes, angles, states), against the whole closed loop with
and without recording in the same session.  The stages' sum against the whole loop: the
rest is the event loop's own bookkeeping.  No assertions on speed.
"""

import math

import numpy as np
import pytest
from numba import njit
from report import record

from firmware_model.isr import isr
from rdc import scenario
from rdc.sim import timeline as tl
from rdc.sim.adc import adc_code
from rdc.sim.driver import build, simulate
from rdc.sim.metrics import accumulate
from rdc.sim.model import kernel_inputs
from rdc.sim.plant import advance_interval, motor_accel
from rdc.sim.resolver import signals_at_carrier

N_SECONDS = 2.0
SETS = [f"run.duration_s={N_SECONDS}", "resolver.noise_v_rms=0.003"]


@njit(cache=False, _nrt=False)
def _resolver(plant, sched, theta, noise):
    acc = 0.0
    m = sched.carrier.shape[0]
    ci = 0
    for k in range(theta.shape[0]):
        vs, vc = signals_at_carrier(sched.carrier[ci, 0], theta[k], plant.resolver, noise[k, 0],
                                    noise[k, 1])  # fmt: skip
        acc += vs + vc
        ci += 1
        if ci == m:
            ci = 0
    return acc


@njit(cache=False, _nrt=False)
def _adc(volts, cfg):
    acc = 0
    for k in range(volts.shape[0]):
        acc += adc_code(volts[k, 0], cfg.adc_bits, cfg.adc_full_scale_v)
        acc += adc_code(volts[k, 1], cfg.adc_bits, cfg.adc_full_scale_v)
    return acc


@njit(cache=False, _nrt=False)
def _plant(n, plant, sched, dist, iq):
    x = plant.x
    acc = 0.0
    T = 1.0 / 16000.0
    for k in range(n):
        t = k * T
        for e in range(sched.interval.shape[0]):
            ii = sched.interval[e]
            if ii >= 0:
                td = tl.wave_si(dist, t)
                advance_interval(x, sched.phis, sched.gammas, ii, sched.substeps[ii], iq[k], td,
                                 plant.params.coulomb_nm, plant.params.current_limit_a)  # fmt: skip
        td = tl.wave_si(dist, t)
        acc += motor_accel(x, plant.params, td, plant.params.coulomb_nm)
    return acc


@njit(cache=False, _nrt=False)
def _metrics(m, t, omega, v_est, err):
    for k in range(t.shape[0]):
        accumulate(m, t[k], omega[k], v_est[k], err[k])
    return m.n_half


@njit(cache=False, _nrt=False)
def _recording(trace, words, regs_words, loop, vals):
    for k in range(vals.shape[0]):
        v = vals[k]
        tl.record_columns(trace, k, v, loop, v, v, v, v)
        trace[tl.C_A_EST, k] = v
        trace[tl.C_TD_EST, k] = v
        trace[tl.C_ERR, k] = v
        for j in range(words.shape[0]):
            regs_words[k, j] = words[j]
    return trace[0, vals.shape[0] - 1]


@njit(cache=False, _nrt=False)
def _firmware(st, p, adc_s, adc_c, i_fb, v_cmd, tables):
    for k in range(adc_s.shape[0]):
        isr(st, p, adc_s[k], adc_c[k], i_fb[k], v_cmd[k], tables)
    return st.v_o


@njit(cache=False, inline="always")
def _stub_isr(k, keep, row, t_rec, t_ev, fw, adc_s, adc_c, cfg, loop, scales, cmd, rec):
    """No firmware: the command stays zero (the pending-command shift kept)."""
    loop.pend2 = loop.pend1
    loop.pend1 = loop.pend0
    loop.pend0 = 0.0


@njit(cache=False, _nrt=False)
def _loop_without_firmware(k0, n, noise, fw, plant, sched, cfg, loop, scales, motion, cmd, dist,
                           rec):  # fmt: skip
    tl.event_loop(k0, n, noise, fw.adc, fw, plant, sched, cfg, loop, scales, motion, cmd, dist,
                  rec, _stub_isr)  # fmt: skip


def _kernel_args(model):
    """Fresh inputs of one kernel call over the whole run (noise drawn here, not timed)."""
    args, _ = kernel_inputs(model, 1, model.n_isr, False, False)  # one row: the first ISR's
    noise = np.random.default_rng(1).standard_normal((model.n_isr, 1, 2)) * 0.003
    return (0, model.n_isr, noise, *args), {}


@pytest.mark.parametrize("firmware", [True, False])
def test_loop_kernel_alone(benchmark, firmware):
    """The closed-loop kernel in one call (no Python chunk loop, the noise drawn before), with the
    firmware ISR and with a stub in its place: their difference is the firmware's cost
    inside the loop."""
    model = build(scenario.load(None, SETS + ["run.record=false"]))
    kernel = tl.closed_loop_kernel if firmware else _loop_without_firmware
    a, _ = _kernel_args(model)
    kernel(*a)  # compile outside the timing
    benchmark.pedantic(kernel, setup=lambda: _kernel_args(model), rounds=5, iterations=1)
    what = "the firmware ISR" if firmware else "a stub ISR (no firmware)"
    record(benchmark, f"stage: closed-loop kernel, one call, with {what}", model.n_isr,
           sim_seconds=N_SECONDS, ref=None)  # fmt: skip


@pytest.fixture(scope="module")
def run():
    """A recorded default run with golden-vector inputs: the stages' realistic inputs."""
    model = build(scenario.load(None, SETS))
    res = simulate(model, record_regs=True, record_inputs=True)
    return model, res


def _timed(benchmark, name, fn, n, *args):
    fn(*args)  # compile outside the timing
    benchmark.pedantic(fn, args=args, rounds=5, iterations=1)
    return record(benchmark, f"stage: {name}", n, sim_seconds=N_SECONDS, ref=None)


def test_stage_resolver(benchmark, run):
    model, res = run
    args, _ = kernel_inputs(model, 0, 1, False, False)
    rng = np.random.default_rng(1)
    noise = rng.standard_normal((model.n_isr, 2)) * 0.003
    _timed(benchmark, "resolver (SIN, COS at the sample)", _resolver, model.n_isr, args[1],
           args[2], np.ascontiguousarray(res.trace["theta"]), noise)  # fmt: skip


def test_stage_adc(benchmark, run):
    model, res = run
    args, _ = kernel_inputs(model, 0, 1, False, False)
    th = res.trace["theta"]
    volts = np.stack([2.0 * np.sin(th), 2.0 * np.cos(th)], axis=1)
    _timed(benchmark, "ADC (two conversions)", _adc, model.n_isr, volts, args[3])


def test_stage_plant(benchmark, run):
    model, res = run
    args, _ = kernel_inputs(model, 0, 1, False, False)
    iq = np.ascontiguousarray(res.trace["iq_cmd"])
    _timed(benchmark, "plant (ZOH steps, acceleration, disturbance)", _plant, model.n_isr,
           model.n_isr, args[1], args[2], args[8], iq)  # fmt: skip


def test_stage_metrics(benchmark, run):
    model, res = run
    tr = res.trace
    args, rec = kernel_inputs(model, 0, 1, False, False)
    _timed(benchmark, "metrics accumulator", _metrics, model.n_isr, rec.metrics,
           np.ascontiguousarray(tr["t"]), np.ascontiguousarray(tr["omega"]),
           np.ascontiguousarray(tr["v_est"]), np.ascontiguousarray(tr["err"]))  # fmt: skip


def test_stage_recording(benchmark, run):
    model, _ = run
    args, rec = kernel_inputs(model, model.n_isr, 1, True, False)
    vals = np.linspace(0.0, 1.0, model.n_isr)
    _timed(benchmark, "recording (a trace row and a register row)", _recording, model.n_isr,
           rec.trace, args[0].state_words, rec.regs_words, args[4], vals)  # fmt: skip


def test_stage_firmware(benchmark, run):
    model, res = run
    inp = res.extra["inputs"]
    args, _ = kernel_inputs(model, 0, 1, False, False)
    fw = args[0]
    _timed(benchmark, "firmware ISR", _firmware, model.n_isr, fw.state, fw.params,
           np.ascontiguousarray(inp["adc_sin"]), np.ascontiguousarray(inp["adc_cos"]),
           np.ascontiguousarray(inp["i_fb"]), np.ascontiguousarray(inp["v_cmd"]),
           fw.tables)  # fmt: skip


@pytest.mark.parametrize("recorded", [False, True])
def test_whole_loop(benchmark, recorded):
    sets = SETS + ([] if recorded else ["run.record=false"])
    model = build(scenario.load(None, sets))
    simulate(model, record_regs=recorded)
    benchmark.pedantic(lambda: simulate(model, record_regs=recorded), rounds=5, iterations=1)
    what = "every register recorded" if recorded else "run.record = false"
    record(benchmark, f"stage: the whole closed loop, {what}", model.n_isr,
           sim_seconds=N_SECONDS, ref=None, noise_v_rms=0.003)  # fmt: skip
    assert math.isfinite(benchmark.stats.stats.min)
