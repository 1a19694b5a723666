"""Run a ``Model`` (``rdc.sim.model``): chunking, decimation, the memory check, noise, progress.

``simulate(model)`` runs the jitted closed loop (``rdc.sim.timeline``) and returns a
``Result`` (SI trace columns, firmware registers, final states).  ``run_chunks`` is the
chunked loop itself with the ISR backend as an argument: the numba kernel here, a C ISR
in ``rdc.sil.loop``.  Memory: the SI trace and the register records are allocated for the
recorded ISRs only (``run.decimate``); the noise is drawn per chunk.  Same scenario and
seed give the same bits.

Streamed (``simulate(..., sink=...)``): the recording buffers hold ``STREAM_ISRS`` ISRs
(the kernel writes at the buffer's row and ISR bases, ``CONFIG_DTYPE.row_base`` and
``input_base``), and each full buffer is handed to the sink (``rdc.io.stream``), so the
memory a run holds does not grow with its length; the bits are those of a run in memory.
"""

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from firmware_model._jit_cache import announce_cold, is_cold
from firmware_model.reference import REF_STATE_DTYPE
from firmware_model.registers import STATE_DTYPE
from rdc.progress import Progress, shown
from rdc.scenario import ScenarioError
from rdc.sim import ranges as rg
from rdc.sim import timeline as tl
from rdc.sim.metrics import finish
from rdc.sim.model import Model, build, kernel_inputs

# ``build`` and ``Model`` live in rdc.sim.model; importers of rdc.sim.driver keep them.
__all__ = [
    "CHUNK",
    "MEMORY_LIMIT_BYTES",
    "STREAM_ISRS",
    "Model",
    "Result",
    "build",
    "check_memory",
    "memory_estimate",
    "progress_stream",
    "recorded_rows",
    "run_chunks",
    "simulate",
]

CHUNK = 16000  # ISRs per jitted call: progress granularity and noise buffer size
# ISRs a streamed run's buffers hold (a whole number of chunks): 64000 ISRs at decimate 1
# are 6.7 MB of SI trace and 14 MB of registers, and flushed in writes of >= 0.5 MB.
STREAM_ISRS = 4 * CHUNK


@dataclass
class Result:
    """A finished run.

    Attributes
    ----------
    model : rdc.sim.model.Model
        What was run.
    trace : dict of str to numpy.ndarray
        SI trace columns by name (``rdc.sim.timeline.TRACE_COLUMNS``, or
        ``rdc.sil.kernel.SIL_COLUMNS`` for a C ISR), one value per recorded ISR.
    regs : numpy.ndarray or None
        The firmware registers per recorded ISR (a structured array; empty when not
        recorded; None for a C ISR).
    fw_state : numpy.void or None
        The firmware's state after the last ISR (None for a C ISR).
    wall_s : float >= 0
        [s] Wall time of the loop (compilation excluded).
    extra : dict
        ``compile_s`` [s], ``inputs`` (``record_inputs``), ``firmware_c`` (a C ISR).
    metrics : dict
        ``rdc.sim.metrics.finish`` of the in-loop accumulator, at full ISR rate.
    """

    model: Model
    trace: dict
    regs: np.ndarray | None
    fw_state: np.void
    wall_s: float
    extra: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)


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
# A streamed trace is plotted from blocks of this many rows (rdc.io.stream.READ_ROWS).
PLOT_READ_ROWS = 1 << 18


def stream_rows(model):
    """``(isrs, rows)`` a streamed run's buffers hold: ``STREAM_ISRS`` ISRs (at most the
    run's) and the rows they record at most (``run.decimate``).

    Parameters
    ----------
    model : rdc.sim.model.Model
    """
    dec, n_rec = recorded_rows(model)
    isrs = min(model.n_isr, max(STREAM_ISRS, CHUNK))  # a buffer takes a chunk at least
    return isrs, min(n_rec, -(-isrs // dec))


def memory_estimate(model, n_rec, record_regs, record_inputs, streamed=False):
    """Bytes a run allocates beyond the process's baseline, by buffer: every array the
    simulation holds and, for a recorded run (run.record), what writing its outputs adds.
    Streamed, the buffers hold ``STREAM_ISRS`` ISRs, the ``.npz`` is packed through one
    16 MiB chunk and the plot reads its columns in blocks (``rdc.io.plots``).

    Parameters
    ----------
    model : rdc.sim.model.Model
    n_rec : int >= 0
        Recorded rows (``recorded_rows``).
    record_regs : bool
        The registers are recorded.
    record_inputs : bool
        The firmware's inputs of every ISR are recorded.
    streamed : bool
        The recording is streamed to disk (``simulate(..., sink=...)``).

    Returns
    -------
    dict
        [B] by buffer (``trace``, ``registers``, ``inputs``, ``noise``, ``npz``, ``plot``)
        and their ``total``.
    """
    sc = model.scenario
    n_s = sc["adc"]["samples_per_isr"]
    reg_size = (REF_STATE_DTYPE if model.reference else STATE_DTYPE).itemsize
    n_in, n_full = model.n_isr, n_rec
    if streamed:
        n_in, n_rec = stream_rows(model)
    need = {
        "trace": n_rec * len(tl.TRACE_COLUMNS) * 8,  # handed out as views, not copied
        "registers": n_rec * reg_size if record_regs else 0,
        "inputs": n_in * (2 * 8 + 2 * n_s * 4) if record_inputs else 0,
        "noise": 2 * min(model.n_isr, CHUNK) * n_s * 2 * 8,  # a chunk drawn, its scaled copy
    }
    if streamed:
        # a buffer's register fields made contiguous, one at a time, as they are written
        need["blocks"] = n_rec * 8
    if sc["run"]["record"]:
        need["npz"] = 3 * min(n_full * 8, NPZ_CHUNK_BYTES)  # a chunk of a whole column
        rows = min(n_rec, PLOT_READ_ROWS) if streamed else n_rec
        need["plot"] = PLOT_FIXED_BYTES + rows * PLOT_BYTES_PER_ROW
    need["total"] = sum(need.values())
    return need


def check_memory(model, n_rec, record_regs, record_inputs, streamed=False):
    """Refuse, before allocating, a run whose recording would not fit: ScenarioError
    (exit 2) on ``run.duration_s``.  Parameters as ``memory_estimate``.

    Parameters
    ----------
    model : Model
        The built model.
    n_rec : int >= 0
        Recorded rows.
    record_regs : bool
        Registers recorded.
    record_inputs : bool
        The firmware's inputs recorded (golden vectors).
    streamed : bool
        The recording streams to disk in buffers (only the buffers are held).
    """
    sc = model.scenario
    need = memory_estimate(model, n_rec, record_regs, record_inputs, streamed)["total"]
    if need > MEMORY_LIMIT_BYTES:
        raise ScenarioError(
            "run.duration_s",
            sc["run"]["duration_s"],
            f"a run whose recording fits in {MEMORY_LIMIT_BYTES / 2**30:g} GiB (this one needs "
            f"{need / 2**30:.3g} GiB for {n_rec} recorded ISRs, its outputs included): "
            "shorten it, raise run.decimate or set run.record = false",
        )


def recorded_rows(model):
    """``(decimate, rows)`` a run records: ``run.decimate``, raised when ``run.record`` is
    false so that at most ``SUMMARY_ROWS`` rows are kept (memory bounded however long the
    run; nothing is written but the summary).

    Parameters
    ----------
    model : rdc.sim.model.Model
    """
    run = model.scenario["run"]
    n = model.n_isr
    dec = run["decimate"]
    if not run["record"]:
        dec = max(dec, -(-n // SUMMARY_ROWS))
    return dec, (n + dec - 1) // dec


def run_chunks(model, step, progress=None):
    """Run every ISR of ``model`` in chunks of ``CHUNK``: ``step(k0, m, noise)`` runs ISRs
    ``k0 .. k0 + m - 1`` with ``noise`` (m, samples_per_isr, 2) [V] drawn per chunk from
    ``run.seed`` (the same bits for every backend); the wall time [s] of the loop.

    Parameters
    ----------
    model : rdc.sim.model.Model
    step : callable
        The backend: the numba kernel (``simulate``) or a C ISR (``rdc.sil.loop``).
    progress : file or None
        A stream for the progress bar (``rdc.progress.Progress``), or None.
    """
    n = model.n_isr
    n_s = model.compiled.config.samples_per_isr
    rng = np.random.default_rng(model.scenario["run"]["seed"])
    sigma = float(model.resolver["noise_v_rms"])
    t0 = time.perf_counter()
    done = 0
    with Progress(n, "ISR", progress) as bar:
        while done < n:
            m = min(CHUNK, n - done)
            if sigma > 0:
                noise = rng.standard_normal((m, n_s, 2)) * sigma
            else:
                noise = np.zeros((m, n_s, 2))
            step(done, m, noise)
            done += m
            bar.update(m)
    return time.perf_counter() - t0


def simulate(model, record_regs=True, progress=None, record_inputs=False, sink=None):
    """Run the model with the numba kernel; a ``Result``.

    Parameters
    ----------
    model : rdc.sim.model.Model
    record_regs : bool
        Record the firmware's registers every recorded ISR.
    progress : file or None
        A stream for a progress bar, or None.
    record_inputs : bool
        Also keep the firmware's inputs of every ISR (ADC codes, current feedback,
        velocity command) in ``Result.extra["inputs"]`` for golden vectors.
    sink : object or None
        Stream the recording (module docstring): ``sink.write(trace, regs, inputs,
        inputs_adc)`` takes each buffer's rows (``trace`` (columns, rows) [SI], ``regs``
        records or None, ``inputs`` (isrs, 2) and ``inputs_adc`` (isrs, 2, N) or empty),
        ``sink.finish()`` returns ``Result.trace``; ``Result.regs`` and
        ``Result.extra["inputs"]`` are then None.  None: the whole run in memory.

    Returns
    -------
    Result

    Notes
    -----
    A C ISR in place of the model: ``rdc.sil.loop.simulate(model, firmware=...)``.
    """
    dec, n_rec = recorded_rows(model)
    streamed = sink is not None
    check_memory(model, n_rec, record_regs, record_inputs, streamed)
    if streamed:
        cap_isrs, cap_rows = stream_rows(model)
        kernel_args, rec = kernel_inputs(
            model, cap_rows, dec, record_regs, record_inputs, n_inputs=cap_isrs
        )
    else:
        kernel_args, rec = kernel_inputs(model, n_rec, dec, record_regs, record_inputs)
    n_s = model.compiled.config.samples_per_isr

    kernel, args = tl.closed_loop_kernel, kernel_args
    col = rg.collector_for(model, kernel_args[0])  # run.ranges: rdc.sim.ranges
    if col is not None:
        kernel, args = rg.ranges_kernel, (col, *kernel_args)
    regs = rec.ref_regs if model.reference else rec.regs

    def step(k0, m, noise):
        kernel(k0, m, noise, *args)

    # Compile (or load from the cache) outside the timing: a call that runs no ISR; once
    # the kernel is loaded in this process the call is skipped (~40 us a run, which
    # matters for the many short runs of a sweep).
    tc = time.perf_counter()
    if not kernel.signatures:
        prefix = f"{kernel.__module__.rsplit('.', 1)[-1]}.{kernel.__name__}-"
        announce_cold(sys.stderr, is_cold(prefix))  # one line, on a terminal only
        step(0, 0, np.zeros((0, n_s, 2)))
    compile_s = time.perf_counter() - tc
    if streamed:
        buf = _Buffer(sink, rec, regs if record_regs else None, kernel_args[3], dec, cap_rows)
        wall = run_chunks(model, buf.stepper(step), progress)
        buf.flush()
    else:
        wall = run_chunks(model, step, progress)
    extra = {"compile_s": compile_s}
    if col is not None:
        extra["ranges"] = rg.finish(col)
    if record_inputs and not streamed:
        extra["inputs"] = {
            "adc_sin": rec.inputs_adc[:, 0, :],
            "adc_cos": rec.inputs_adc[:, 1, :],
            "i_fb": rec.inputs[:, 0],
            "v_cmd": rec.inputs[:, 1],
        }
    fw = kernel_args[0]
    if streamed:
        cols, regs = sink.finish(), None
    else:
        cols = dict(zip(tl.TRACE_COLUMNS, rec.trace, strict=True))  # contiguous rows, no copy
    return Result(
        model,
        cols,
        regs,
        fw.ref_state if model.reference else fw.state,
        wall,
        extra,
        finish(rec.metrics),
    )


class _Buffer:
    """A streamed run's recording buffers: the kernel writes at ``cfg.row_base`` and
    ``cfg.input_base``; before a chunk that would not fit, the rows and inputs held go to
    ``sink.write`` and the bases move on."""

    def __init__(self, sink, rec, regs, cfg, dec, cap_rows):
        self.sink, self.rec, self.regs, self.cfg = sink, rec, regs, cfg
        self.dec, self.cap_rows, self.cap_isrs = dec, cap_rows, rec.inputs.shape[0]
        self.rows = 0  # rows held
        self.isrs = 0  # ISRs of inputs held
        cfg["row_base"] = 0
        cfg["input_base"] = 0

    def flush(self):
        r, m, rec = self.rows, self.isrs, self.rec
        if r == 0 and m == 0:
            return
        regs = None if self.regs is None else self.regs[:r]
        self.sink.write(rec.trace[:, :r], regs, rec.inputs[:m], rec.inputs_adc[:m])
        self.cfg["row_base"] += r
        self.cfg["input_base"] += m
        self.rows = self.isrs = 0

    def stepper(self, step):
        dec = self.dec

        def buffered(k0, m, noise):
            rows = -(-(k0 + m) // dec) + (k0 // -dec)  # rows recorded by ISRs k0 .. k0+m-1
            if self.rows + rows > self.cap_rows or (
                self.cap_isrs and self.isrs + m > self.cap_isrs
            ):
                self.flush()
            step(k0, m, noise)
            self.rows += rows
            self.isrs += m if self.cap_isrs else 0

        return buffered


def progress_stream(n_isr):
    """stderr for long runs (a bar is drawn there, ``rdc.progress``), else None.

    Parameters
    ----------
    n_isr : int >= 0
        ISRs of the run.
    """
    return sys.stderr if (n_isr >= 4 * CHUNK and shown(sys.stderr)) else None
