"""The batch kernel: many closed-loop runs (scenarios x time) in one jitted call.

A sweep runs thousands of short scenarios whose recordings it does not keep.  Run one
by one (``rdc.sim.driver.simulate``), each pays the kernel's dispatch (numba types every
record argument on every call, ~0.1 ms), its own recording buffers and a Python chunk
loop.  :func:`run_batch` stacks the kernel inputs of a batch of models
(``rdc.sim.model.kernel_inputs``, the one place a scenario becomes kernel inputs) into
structures of arrays, one field per array row, and runs them with :func:`batch_kernel`:
the scenarios in the outer loop, the ISRs of a chunk inside, through the same inlined
``rdc.sim.timeline.event_loop`` and ``_run_isr`` as a single run.  The metrics accumulate
in the kernel at full rate; no trace is kept but the rows the finiteness check of a
sweep row reads (``rdc.exec.sweep_run.run_scenario``), checked in the kernel chunk by chunk
in a scratch buffer shared by the batch.

Same bits as a single run by construction: the same kernel inputs, the same event loop,
the same noise (drawn per scenario and chunk from ``run.seed`` exactly as
``rdc.sim.driver.run_chunks`` draws it), the same recorded-row phase (``run.decimate``
raised to keep at most ``SUMMARY_ROWS`` rows).  ``tests/test_batch_kernel.py`` checks
every result against ``simulate`` of the model alone.

Only models the batch can hold run here (:func:`batchable`): the fixed-point firmware
(not the float twin), no register recording, no golden-vector inputs, no range collection
(``run.ranges``: its own kernel), and within one call the same shapes (ISR count, samples
per ISR, events a period, ZOH intervals, carrier period) and the same firmware tables
(:func:`group_key`).  The rest run alone, as before.
"""

from collections import namedtuple

import numpy as np
from numba import njit

from firmware_model.cmsis import ATAN2_COEFS_Q15, ATAN2_COEFS_Q31
from firmware_model.cordic import ATAN_TABLE
from firmware_model.reference import REF_STATE_DTYPE, new_reference_state
from firmware_model.registers import STATE_DTYPE
from firmware_model.trig import SIN_TABLE
from rdc.sim import timeline as tl
from rdc.sim.driver import CHUNK, recorded_rows
from rdc.sim.model import kernel_inputs
from rdc.sim.timeline import Firmware, Plant, Recording, Schedule

__all__ = [
    "BATCH_NOISE_BYTES",
    "BatchRecording",
    "BatchResult",
    "batch_kernel",
    "batchable",
    "group_key",
    "run_batch",
]

#: The noise a batch call draws for one chunk at most (B x ISRs x samples x 2 x 8 bytes):
#: the batch is split into calls of fewer scenarios when it would hold more.
BATCH_NOISE_BYTES = 32 * 2**20

# The plant's trace rows (rdc.sim.timeline.PLANT_COLUMNS, the first rows of the trace).
N_PLANT_ROWS = len(tl.PLANT_COLUMNS)

#: The batch's outputs: ``Recording``'s fields with ``metrics`` (B,) and the finite flags
#: ``finite`` (B,) uint8 (0: a kept row of the plant's columns was not finite).
BatchRecording = namedtuple(
    "BatchRecording", "trace regs regs_words ref_regs inputs inputs_adc metrics finite"
)

# The firmware's constant tables (module arrays shared by every compile).
_SHARED_TABLES = (ATAN_TABLE, SIN_TABLE, ATAN2_COEFS_Q31, ATAN2_COEFS_Q15)

#: What a batch gives back per model: the in-loop metrics accumulator, the firmware's
#: final register state, and whether the kept rows of the plant's columns stayed finite.
BatchResult = namedtuple("BatchResult", "metrics fw_state finite")


def batchable(model):
    """Whether ``model`` can run in a batch (the module docstring).

    Parameters
    ----------
    model : rdc.sim.model.Model
    """
    return not model.reference and not model.scenario["run"].get("ranges", False)


def group_key(model):
    """Models with equal keys can share one batch call: the shapes of their kernel
    inputs and their firmware tables (the parameters and the plant may differ).

    Parameters
    ----------
    model : rdc.sim.model.Model
    """
    s = model.schedule
    tables = model.compiled.tables
    return (
        model.n_isr,
        int(model.compiled.params["n_samples"]),
        s["kinds"].shape[0],
        s["phis"].shape[0],
        round(model.scenario["run"]["isr_hz"] / model.scenario["resolver"]["excitation_hz"]),
        # the same table object is the same table (the constant ones are module arrays);
        # others (the demodulation reference) by their bytes
        tuple(
            id(t) if any(t is u for u in _SHARED_TABLES) else (t.dtype.str, t.shape, t.tobytes())
            for t in tables
        ),
    )


@njit(cache=True, _nrt=False)
def batch_kernel(k0, n, noise, noise_row, fw, plant, sched, cfg, loop, scales, motion, cmd, dist,
                 rec):  # fmt: skip
    """Advance every scenario of a batch by ``n`` ISRs from ISR ``k0``.

    The arguments are those of ``rdc.sim.timeline.closed_loop_kernel`` with one entry per
    scenario along their first axis (the firmware tables, the float twin's records and the
    ADC scratch shared), and ``rec`` a ``Recording`` whose ``trace`` (columns, rows) is a
    scratch for one scenario's chunk and whose ``metrics`` has one accumulator per scenario.
    ``rec.finite`` (B,) is set to 0 where a kept row of the plant's columns is not finite
    (the trace itself is not kept).

    Parameters
    ----------
    k0 : int >= 0
        Index of the chunk's first ISR (the same for every scenario).
    n : int >= 0
        Number of ISRs.
    noise : ndarray of float64, shape (R, n, N, 2)
        The SIN/COS input noise of the chunk [V]: row 0 zeros, one row per scenario with
        noise.
    noise_row : ndarray of int64, shape (B,)
        Each scenario's row of ``noise`` (0: no noise).
    fw : Firmware
        ``state`` (B,), ``state_words`` (B, W), ``params`` (B,); the rest shared.
    plant : Plant
        ``x`` (B, 5), ``params`` (B,), ``resolver`` (B,).
    sched : Schedule
        Every field with a leading axis of B.
    cfg, loop, scales, motion, cmd, dist : structured ndarray, shape (B,)
        The records of each scenario.
    rec : BatchRecording
        The shared trace scratch, empty register and input buffers, ``metrics`` (B,),
        the finite flags (above).
    """
    finite = rec.finite
    tr = rec.trace
    for i in range(noise_row.shape[0]):
        c = cfg[i]
        c.row_base = k0 // c.decimate
        for r in range(N_PLANT_ROWS):
            for j in range(tr.shape[1]):
                tr[r, j] = 0.0
        f = Firmware(
            fw.state[i], fw.state_words[i], fw.params[i], fw.tables, fw.ref_state,
            fw.ref_params, fw.adc,
        )  # fmt: skip
        p = Plant(plant.x[i], plant.params[i], plant.resolver[i])
        s = Schedule(
            sched.kind[i], sched.arg[i], sched.offset[i], sched.interval[i], sched.phis[i],
            sched.gammas[i], sched.substeps[i], sched.first[i], sched.last[i],
            sched.delay_periods[i], sched.carrier[i],
        )  # fmt: skip
        r1 = Recording(
            tr, rec.regs, rec.regs_words, rec.ref_regs, rec.inputs, rec.inputs_adc,
            rec.metrics[i],
        )  # fmt: skip
        tl.event_loop(
            k0, n, noise[noise_row[i]], f.adc, f, p, s, c, loop[i], scales[i], motion[i], cmd[i],
            dist[i], r1, tl._run_isr,
        )  # fmt: skip
        for r in range(N_PLANT_ROWS):
            for j in range(tr.shape[1]):
                if not np.isfinite(tr[r, j]):
                    finite[i] = 0


def _stack(records):
    """One structured array of equal-dtype 0-d records."""
    out = np.empty(len(records), records[0].dtype)
    for i, r in enumerate(records):
        out[i] = r
    return out


def _group(models):
    """The batch kernel's inputs of models of one ``group_key``, and their noise
    generators and noise levels."""
    ins = []
    for m in models:
        dec, _ = recorded_rows(m)
        args, _rec = kernel_inputs(m, 0, dec, False, False)
        ins.append(args)
    fw0 = ins[0][0]
    n_s = fw0.adc.shape[1]
    state = _stack([a[0].state for a in ins])
    words = state.view(np.int64).reshape(len(ins), STATE_DTYPE.itemsize // 8)
    fw = Firmware(
        state,
        words,
        _stack([a[0].params for a in ins]),
        fw0.tables,
        new_reference_state(),
        fw0.ref_params,
        np.zeros((2, n_s), np.int32),
    )
    plant = Plant(
        np.stack([a[1].x for a in ins]),
        _stack([a[1].params for a in ins]),
        _stack([a[1].resolver for a in ins]),
    )
    sched = Schedule(*(np.stack([getattr(a[2], f) for a in ins]) for f in Schedule._fields))
    recs = [_stack([a[k] for a in ins]) for k in range(3, 9)]  # cfg loop scales motion cmd dist
    n_rows = min(models[0].n_isr, CHUNK) + 2
    regs = np.zeros(0, STATE_DTYPE)
    out = BatchRecording(
        np.zeros((len(tl.TRACE_COLUMNS), n_rows)),
        regs,
        regs.view(np.int64).reshape(0, STATE_DTYPE.itemsize // 8),
        np.zeros(0, REF_STATE_DTYPE),
        np.zeros((0, 2), np.int64),
        np.zeros((0, 2, n_s), np.int32),
        _stack([a[9].metrics for a in ins]),
        np.ones(len(ins), np.uint8),
    )
    return (fw, plant, sched, *recs, out), n_s


def _run_group(models):
    """Run models of one ``group_key`` in batch-kernel calls of ``CHUNK`` ISRs."""
    args, n_s = _group(models)
    sigmas = [float(m.resolver["noise_v_rms"]) for m in models]
    # a generator only where noise is drawn (seeding one costs ~30 us; zero noise draws none)
    rngs = [
        np.random.default_rng(m.scenario["run"]["seed"]) if s > 0 else None
        for m, s in zip(models, sigmas, strict=True)
    ]
    n = models[0].n_isr
    noisy = [i for i, sigma in enumerate(sigmas) if sigma > 0]
    noise_row = np.zeros(len(models), np.int64)
    noise_row[noisy] = np.arange(1, len(noisy) + 1)
    done = 0
    while done < n:
        m = min(CHUNK, n - done)
        noise = np.zeros((len(noisy) + 1, m, n_s, 2))  # row 0: the scenarios without noise
        for r, i in enumerate(noisy):  # drawn as rdc.sim.driver.run_chunks draws it
            noise[r + 1] = rngs[i].standard_normal((m, n_s, 2)) * sigmas[i]
        batch_kernel(done, m, noise, noise_row, *args)
        done += m
    fw, out = args[0], args[-1]
    return [
        BatchResult(out.metrics[i], fw.state[i], bool(out.finite[i])) for i in range(len(models))
    ]


def run_batch(models):
    """Run models (each ``batchable``) with the batch kernel; a ``BatchResult`` per model,
    in order: bit for bit what ``rdc.sim.driver.simulate(model, record_regs=False)`` gives
    (its metrics accumulator, final register state, and the finiteness of the kept plant
    rows).

    Models are grouped by ``group_key``; a group runs in calls of at most as many
    scenarios as keep a chunk's noise within ``BATCH_NOISE_BYTES``.

    Parameters
    ----------
    models : sequence of rdc.sim.model.Model
        Built models, ``batchable`` each.

    Returns
    -------
    list of BatchResult
    """
    results = [None] * len(models)
    groups = {}
    for j, m in enumerate(models):
        if not batchable(m):
            raise ValueError(f"model {j} cannot run in a batch (float twin or run.ranges)")
        groups.setdefault(group_key(m), []).append(j)
    for idx in groups.values():
        first = models[idx[0]]
        n_s = int(first.compiled.params["n_samples"])
        per = max(1, BATCH_NOISE_BYTES // (min(first.n_isr, CHUNK) * n_s * 16))
        for s in range(0, len(idx), per):
            part = idx[s : s + per]
            for j, r in zip(part, _run_group([models[j] for j in part]), strict=True):
                results[j] = r
    return results
