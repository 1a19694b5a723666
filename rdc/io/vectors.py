"""Golden vectors: the firmware's parameters, tables, inputs and every register after every
ISR, written so that a C build of the firmware (``build/replay``) or a target test harness can
replay them and must reproduce every register bit for bit.

A vector set is a directory:

=================  ============================================================================
``meta.json``      format name and version, counts, config, SHA-256 of every other file
``params.csv``     ``name,value``: every parameter register (``PARAM_DTYPE`` order)
``tables.csv``     ``table,index,value``: ``demod_ref`` (index ``m * n_samples + j``),
                   ``atan_table``, ``sin_table``, ``atan2_coefs_q31``, ``atan2_coefs_q15``
``state0.csv``     ``name,value``: the state before the first ISR (reset state unless given)
``inputs.csv``     ``isr,i_fb,v_cmd,adc_sin_0..adc_sin_{N-1},adc_cos_0..adc_cos_{N-1}``: one row
                   per ISR, the values exactly as the ISR receives them (int32 codes and current,
                   int64 velocity command)
``trace.csv``      ``isr,<every STATE_DTYPE register>``: the state after each ISR
``vectors.npz``    the same arrays for Python (``read_vectors``)
=================  ============================================================================

All values are decimal integers.  The set is written as every rdc-emu output set is
(``rdc.io.output``): into a temporary directory beside ``out_dir``, then swapped in whole, so a
reader never sees a half-written or mixed set.  The CSV files are written in blocks of
``BLOCK_ROWS`` rows, so writing needs memory for one block, not for a copy of the whole run.
"""

import hashlib
import json
import os
from dataclasses import asdict, is_dataclass

import numpy as np

from firmware_model.registers import PARAM_DTYPE, STATE_DTYPE, new_state
from firmware_model.runner import firmware_inputs
from rdc.io import stream
from rdc.io.output import output_dir, write_json
from rdc.sim.driver import memory_estimate, simulate, stream_rows

FORMAT = "rdc-fw-vectors"
VERSION = 1
TABLE_NAMES = ("demod_ref", "atan_table", "sin_table", "atan2_coefs_q31", "atan2_coefs_q15")
CSV_FILES = ("params.csv", "tables.csv", "state0.csv", "inputs.csv", "trace.csv")
BLOCK_ROWS = 1 << 15  # rows formatted at a time: 32768 x 39 int64 = 10 MB of trace block


def _inputs(compiled, adc_sin, adc_cos, i_fb, v_cmd):
    """The inputs converted exactly as ``runner.run_firmware`` converts them."""
    return firmware_inputs(compiled, adc_sin, adc_cos, i_fb, v_cmd, "write_vectors")


def _write_csv(path, header, n, columns):
    """Write ``n`` rows: ``isr`` and then ``columns(k0, k1)``'s 1-d or 2-d integer arrays
    side by side, one block of rows at a time."""
    with open(path, "w", newline="\n") as f:
        f.write(",".join(header) + "\n")
        for k0 in range(0, n, BLOCK_ROWS):
            k1 = min(n, k0 + BLOCK_ROWS)
            block = np.column_stack([np.arange(k0, k1), *columns(k0, k1)])
            block = block.astype(np.int64, copy=False)
            np.savetxt(f, block, fmt="%d", delimiter=",")


def write_peak_bytes(n_isr, n_samples):
    """Memory [bytes] ``write_vectors`` allocates beyond its arguments at most: the inputs
    converted to contiguous arrays (when they are not already), one CSV block (its columns
    stacked) and numpy's write buffer of at most 16 MiB per ``vectors.npz`` member with its
    deflated copy, plus 1 MiB for the small files, the zip index and the row text.

    Parameters
    ----------
    n_isr : int >= 0
        ISRs of the set.
    n_samples : int >= 1
        ADC samples per ISR and channel.
    """
    inputs = n_isr * (2 * n_samples * 4 + 4 + 8)
    n_cols = 1 + max(len(STATE_DTYPE.names), 2 + 2 * n_samples)
    block = min(n_isr, BLOCK_ROWS) * (n_cols + 1) * 8
    npz = 2 * min(16 * 2**20, n_isr * STATE_DTYPE.itemsize)
    return inputs + block + npz + 2**20


def _write_record(path, rec, dtype):
    with open(path, "w", newline="\n") as f:
        f.write("name,value\n")
        for name in dtype.names:
            f.write(f"{name},{int(rec[name])}\n")


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_vectors(
    out_dir, compiled, adc_sin, adc_cos, i_fb, v_cmd, trace, initial_state=None, force=False
):
    """Write a golden-vector set (module docstring) to ``out_dir``, atomically.

    Parameters
    ----------
    out_dir : str or path
        Directory to create, by the output rule of ``rdc.io.output``: an existing rdc-emu
        output set (or empty directory) there is replaced whole; anything else is refused
        (ScenarioError on ``--out``) unless ``force``, so user files are never deleted by
        accident.
    compiled : firmware_model.params.Compiled
        The parameters and tables the trace was produced with.
    adc_sin, adc_cos : array of int, shape (n_isr, N)
        Unsigned ADC codes per ISR, as passed to ``run_firmware``.
    i_fb : array of int, shape (n_isr,)
        Current feedback (Q15).
    v_cmd : array of int, shape (n_isr,)
        Velocity command (vel Q16).
    trace : structured array of STATE_DTYPE, shape (n_isr,)
        Every register after every ISR (``run_firmware(...)[0]``).
    initial_state : STATE_DTYPE record, optional
        The state before the first ISR; the reset state (all zeros) if omitted.
    force : bool
        Replace ``out_dir`` even if it holds files rdc-emu did not write.

    Returns
    -------
    str
        The absolute path of the vector set.

    Raises
    ------
    ValueError
        Shapes or dtypes that do not fit together (the message names the argument).
    rdc.errors.ScenarioError
        ``out_dir`` may not be replaced (``rdc.io.output.check_out_dir``): it holds other
        files (and not ``force``), it is not a directory, or a place never written to.
    """
    if compiled.params.dtype != PARAM_DTYPE:
        raise ValueError("write_vectors: compiled.params is not a PARAM_DTYPE record")
    adc_sin, adc_cos, i_fb, v_cmd = _inputs(compiled, adc_sin, adc_cos, i_fb, v_cmd)
    n, n_s = adc_sin.shape
    trace = np.asarray(trace)
    if trace.dtype != STATE_DTYPE or trace.shape != (n,):
        raise ValueError(
            f"write_vectors: trace must be a STATE_DTYPE array of shape ({n},) (one record per "
            f"ISR), got dtype {trace.dtype} shape {trace.shape}"
        )
    state0 = new_state() if initial_state is None else initial_state
    if getattr(state0, "dtype", None) != STATE_DTYPE:
        raise ValueError("write_vectors: initial_state must be a STATE_DTYPE record")
    tables = [np.asarray(t).astype(np.int64).reshape(-1) for t in compiled.tables]
    if len(tables) != len(TABLE_NAMES):
        raise ValueError(
            f"write_vectors: compiled.tables has {len(tables)} tables, expected "
            f"{len(TABLE_NAMES)} ({', '.join(TABLE_NAMES)})"
        )

    with output_dir(out_dir, "vectors", force) as tmp:
        p = compiled.params
        _write_head(tmp, compiled, state0, tables)
        _write_csv(
            os.path.join(tmp, "inputs.csv"),
            _inputs_header(n_s),
            n,
            lambda k0, k1: (i_fb[k0:k1], v_cmd[k0:k1], adc_sin[k0:k1], adc_cos[k0:k1]),
        )
        _write_csv(
            os.path.join(tmp, "trace.csv"),
            ["isr", *trace.dtype.names],
            n,
            lambda k0, k1: [trace[f][k0:k1] for f in trace.dtype.names],
        )
        state0_arr = np.zeros(1, STATE_DTYPE)
        state0_arr[0] = state0
        params_arr = np.zeros(1, PARAM_DTYPE)
        params_arr[0] = p
        arrays = dict(zip(TABLE_NAMES, (np.asarray(t) for t in compiled.tables), strict=True))
        np.savez_compressed(
            os.path.join(tmp, "vectors.npz"),
            params=params_arr,
            state0=state0_arr,
            adc_sin=adc_sin,
            adc_cos=adc_cos,
            i_fb=i_fb,
            v_cmd=v_cmd,
            trace=trace,
            **arrays,
        )
        _write_meta(tmp, compiled, n, n_s)
    return out_dir


def _inputs_header(n_s):
    header = ["isr", "i_fb", "v_cmd"]
    return header + [f"adc_sin_{j}" for j in range(n_s)] + [f"adc_cos_{j}" for j in range(n_s)]


def _write_head(tmp, compiled, state0, tables):
    """params.csv, state0.csv and tables.csv (``tables``: int64, flat)."""
    _write_record(os.path.join(tmp, "params.csv"), compiled.params, PARAM_DTYPE)
    _write_record(os.path.join(tmp, "state0.csv"), state0, STATE_DTYPE)
    with open(os.path.join(tmp, "tables.csv"), "w", newline="\n") as f:
        f.write("table,index,value\n")
        for name, t in zip(TABLE_NAMES, tables, strict=True):
            rows = np.column_stack([np.arange(t.size), t])
            f.writelines(f"{name},{i},{v}\n" for i, v in rows.tolist())


def _write_meta(tmp, compiled, n, n_s):
    cfg = getattr(compiled, "config", None)
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "n_isr": int(n),
        "n_samples": int(n_s),
        "registers": list(STATE_DTYPE.names),
        "config": asdict(cfg) if is_dataclass(cfg) else None,
        "replay": "build/replay DIR (make replay)",
        "sha256": {name: _sha256(os.path.join(tmp, name)) for name in (*CSV_FILES, "vectors.npz")},
    }
    write_json(os.path.join(tmp, "meta.json"), meta)


class VectorSink:
    """A closed-loop run's golden vectors streamed into the output set's temporary
    directory ``tmp`` (``rdc.sim.driver.simulate(..., sink=...)``): each buffer's inputs
    and registers appended to inputs.csv and trace.csv and to the arrays of vectors.npz
    (``rdc.io.stream.ColumnFiles``, packed compressed by ``finish``).  The files are those
    ``write_vectors`` writes for the same run, byte for byte.

    Parameters
    ----------
    tmp : str
        The output set's temporary directory.
    compiled : rdc.scenario.firmware_map.Compiled
        The firmware's parameters and tables.
    n_isr : int >= 1
        ISRs of the run (every one a vector).
    """

    def __init__(self, tmp, compiled, n_isr):
        self.tmp, self.compiled, self.n = tmp, compiled, n_isr
        self.n_s = n_s = int(compiled.params["n_samples"])
        tables = [np.asarray(t).astype(np.int64).reshape(-1) for t in compiled.tables]
        _write_head(tmp, compiled, new_state(), tables)
        self.parts = os.path.join(tmp, ".vector-parts")
        os.makedirs(self.parts)
        arrays = dict(zip(TABLE_NAMES, (np.asarray(t) for t in compiled.tables), strict=True))
        specs = [
            ("params", PARAM_DTYPE, (1,)),
            ("state0", STATE_DTYPE, (1,)),
            ("adc_sin", np.int32, (n_isr, n_s)),
            ("adc_cos", np.int32, (n_isr, n_s)),
            ("i_fb", np.int32, (n_isr,)),
            ("v_cmd", np.int64, (n_isr,)),
            ("trace", STATE_DTYPE, (n_isr,)),
        ] + [(k, v.dtype, v.shape) for k, v in arrays.items()]
        self.files = stream.ColumnFiles(self.parts, specs)
        params_arr = np.zeros(1, PARAM_DTYPE)
        params_arr[0] = compiled.params
        self.files.append("params", params_arr)
        self.files.append("state0", np.zeros(1, STATE_DTYPE))
        for k, v in arrays.items():
            self.files.append(k, np.ascontiguousarray(v))
        self.csv_in = open(os.path.join(tmp, "inputs.csv"), "w", newline="\n")  # noqa: SIM115
        self.csv_in.write(",".join(_inputs_header(n_s)) + "\n")
        self.csv_tr = open(os.path.join(tmp, "trace.csv"), "w", newline="\n")  # noqa: SIM115
        self.csv_tr.write(",".join(["isr", *STATE_DTYPE.names]) + "\n")
        self.k = 0  # ISRs written

    def write(self, trace, regs, inputs, inputs_adc):
        """One buffer of ISRs: ``regs`` (isrs,) STATE_DTYPE, ``inputs`` (isrs, 2) int64 and
        ``inputs_adc`` (isrs, 2, N) int32 (``trace``, the SI columns, is not part of a set).

        Parameters
        ----------
        trace : dict
            The SI columns (unused).
        regs : numpy.ndarray
            STATE_DTYPE registers of the buffer's ISRs.
        inputs : numpy.ndarray
            (isrs, 2) int64: current feedback and velocity command.
        inputs_adc : numpy.ndarray
            (isrs, 2, N) int32: the ADC codes.
        """
        for a in range(0, inputs.shape[0], BLOCK_ROWS):
            b = min(inputs.shape[0], a + BLOCK_ROWS)
            adc_sin, adc_cos, i_fb, v_cmd = _inputs(
                self.compiled,
                inputs_adc[a:b, 0, :],
                inputs_adc[a:b, 1, :],
                inputs[a:b, 0],
                inputs[a:b, 1],
            )
            rg = regs[a:b]
            isr = np.arange(self.k + a, self.k + b)
            _csv_block(self.csv_in, [isr, i_fb, v_cmd, adc_sin, adc_cos])
            _csv_block(self.csv_tr, [isr, *(rg[f] for f in STATE_DTYPE.names)])
            for name, v in (("adc_sin", adc_sin), ("adc_cos", adc_cos), ("i_fb", i_fb)):
                self.files.append(name, v)
            self.files.append("v_cmd", v_cmd)
            self.files.append("trace", rg)
        self.k += inputs.shape[0]

    def finish(self):
        """Close the CSV files, pack vectors.npz (compressed), write meta.json; the empty
        SI trace (``Result.trace``)."""
        self.csv_in.close()
        self.csv_tr.close()
        self.files.close()
        self.files.pack(os.path.join(self.tmp, "vectors.npz"), compress=True)
        os.rmdir(self.parts)
        _write_meta(self.tmp, self.compiled, self.n, self.n_s)
        return {}


def stream_vectors(out_dir, model, force=False, progress=None):
    """Simulate ``model`` closed loop and write its golden-vector set to ``out_dir`` as it
    runs (``VectorSink``): the files of ``write_vectors``, in memory bounded whatever the
    run's length.  The output rule of ``write_vectors`` (``rdc.io.output``).

    Parameters
    ----------
    out_dir : str or path
        The vector set's directory.
    model : rdc.sim.model.Model
        The fixed-point run (not the float twin).
    force : bool
        Replace ``out_dir`` even if it holds files rdc-emu did not write.
    progress : file or None
        A stream for a progress bar, or None.

    Returns
    -------
    rdc.sim.driver.Result
        The run (its trace and registers empty: they went to disk).
    """
    with output_dir(out_dir, "vectors", force) as tmp:
        sink = VectorSink(tmp, model.compiled, model.n_isr)
        res = simulate(model, True, progress, True, sink=sink)
        if sink.k != model.n_isr:
            raise ValueError(f"stream_vectors: {sink.k} ISRs written, {model.n_isr} run")
    return res


def _csv_block(f, columns):
    block = np.column_stack(columns).astype(np.int64, copy=False)
    np.savetxt(f, block, fmt="%d", delimiter=",")


def read_vectors(out_dir):
    """Load a vector set's ``vectors.npz``.

    Returns
    -------
    dict
        ``params`` (PARAM_DTYPE record), ``state0`` (STATE_DTYPE record), ``tables`` (tuple in
        ``Compiled.tables`` order), ``adc_sin``, ``adc_cos`` (n_isr, N), ``i_fb``, ``v_cmd``
        (n_isr,), ``trace`` (STATE_DTYPE, n_isr) and ``meta`` (the parsed meta.json).

    Raises
    ------
    ValueError
        If ``out_dir`` is not a vector set of this format and version.

    Parameters
    ----------
    out_dir : str or os.PathLike
        A vector set's directory.
    """
    out_dir = os.fspath(out_dir)
    try:
        with open(os.path.join(out_dir, "meta.json")) as f:
            meta = json.load(f)
    except (OSError, ValueError) as exc:
        raise ValueError(f"read_vectors: {out_dir} is not a vector set: {exc}") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise ValueError(
            f"read_vectors: {out_dir}: format {meta.get('format')!r} version "
            f"{meta.get('version')!r}, expected {FORMAT!r} version {VERSION}"
        )
    with np.load(os.path.join(out_dir, "vectors.npz")) as z:
        d = {k: z[k] for k in z.files}
    return {
        "params": d["params"][0],
        "state0": d["state0"][0],
        "tables": tuple(d[name] for name in TABLE_NAMES),
        "adc_sin": d["adc_sin"],
        "adc_cos": d["adc_cos"],
        "i_fb": d["i_fb"],
        "v_cmd": d["v_cmd"],
        "trace": d["trace"],
        "meta": meta,
    }


def peak_bytes(model):
    """Memory [bytes] ``vectors_command`` needs at its peak for ``model``, streamed
    (``stream_vectors``): the simulation's buffers of ``rdc.sim.driver.STREAM_ISRS`` ISRs
    (``rdc.sim.driver.memory_estimate``: the SI trace rows, registers, inputs, a chunk of
    noise; one memory model) and writing one buffer (``write_peak_bytes`` of its ISRs).
    The same for every run length.  It must stay >= the real peak:
    ``tests/test_vectors_cli.py`` measures it with tracemalloc.

    Parameters
    ----------
    model : rdc.sim.model.Model
    """
    n = model.n_isr
    n_s = int(model.compiled.params["n_samples"])
    need = memory_estimate(model, n, True, True, streamed=True)
    held = need["trace"] + need["registers"] + need["inputs"] + need["noise"] + need["blocks"]
    isrs = stream_rows(model)[0]
    # one block written (write_peak_bytes of a buffer, less its npz term), and vectors.npz
    # packed from the parts through one chunk of its largest member and the deflated copy
    block = write_peak_bytes(isrs, n_s) - 2 * min(16 * 2**20, isrs * STATE_DTYPE.itemsize)
    return held + block + 2 * min(16 * 2**20, n * STATE_DTYPE.itemsize)
