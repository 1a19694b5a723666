"""A run's ``trace.npz`` read column by column in row blocks (bounded memory).

``np.savez`` stores every column as an uncompressed ``.npy`` member of a ZIP file
(``rdc.io.summary.write_run``, ``rdc-emu capture``), so a column is a memory map at the
member's data offset: a block of rows is read from disk when it is sliced, and nothing is
held beyond the block being written.  A compressed member (a trace written by other
means) is read whole.

A run directory is what ``rdc-emu run`` (one scenario), ``rdc-emu capture`` or a member of
a batch (``run A.toml B.toml``: ``DIR/<stem>/``) writes: ``trace.npz`` beside
``summary.json`` (whose ``scenario`` gives the register scales).
"""

import json
import math
import os
import struct
import zipfile

import numpy as np
from numpy.lib import format as npy_format

from rdc.errors import ScenarioError
from rdc.io.output import MARKER

# Rows per block: 2^16 rows of 54 columns are ~20 MB in flight, and large enough that the
# per-block cost of the writers (asammdf's extend, pyarrow's kernels) is small.
BLOCK_ROWS = 1 << 16

_RUN_DIR_ALLOWED = (
    "a directory written by rdc-emu run, capture or a batch member, holding trace.npz and "
    "summary.json (a run with run.record = false has no trace)"
)


def missing_extra(fmt, module):
    """The ScenarioError (exit 2) for an export format whose library is not installed.

    Parameters
    ----------
    fmt : str
        The export format.
    module : str
        The library it needs.
    """
    return ScenarioError(
        "--format",
        fmt,
        f"a format whose library is installed ({module} is not: pip install 'rdc-emu[export]')",
    )


def _member(path, zf, info):
    """The array of one ``.npy`` member: a read-only memory map when stored."""
    if info.compress_type != zipfile.ZIP_STORED:
        with zf.open(info) as f:
            return npy_format.read_array(f)
    with open(path, "rb") as f:
        f.seek(info.header_offset)
        local = f.read(30)  # the local file header: its name and extra-field lengths
        name_len, extra_len = struct.unpack("<HH", local[26:30])
        f.seek(info.header_offset + 30 + name_len + extra_len)
        version = npy_format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = npy_format.read_array_header_1_0(f)
        else:
            shape, fortran, dtype = npy_format.read_array_header_2_0(f)
        offset = f.tell()
    if dtype.hasobject:
        raise ValueError(f"member {info.filename} holds Python objects")
    if math.prod(shape) == 0:
        return np.empty(shape, dtype)
    order = "F" if fortran else "C"
    return np.memmap(path, dtype=dtype, mode="r", shape=shape, order=order, offset=offset)


class Trace:
    """The columns of ``RUN_DIR/trace.npz`` (file order, ``t`` first) as memory maps, the
    run's ``summary.json`` and the command that wrote the directory (its marker).

    Raises ScenarioError ``RUN_DIR`` naming what is missing or unreadable.
    """

    def __init__(self, run_dir):
        self.run_dir = os.fspath(run_dir)
        path = os.path.join(self.run_dir, "trace.npz")
        if not os.path.isdir(self.run_dir):
            raise ScenarioError("RUN_DIR", self.run_dir, _RUN_DIR_ALLOWED)
        for need in ("trace.npz", "summary.json"):
            if not os.path.isfile(os.path.join(self.run_dir, need)):
                raise ScenarioError(
                    "RUN_DIR",
                    self.run_dir,
                    _RUN_DIR_ALLOWED,
                    f"has no {need}: must be " + _RUN_DIR_ALLOWED,
                )
        try:
            with open(os.path.join(self.run_dir, "summary.json")) as f:
                self.summary = json.load(f)
            self.scenario = self.summary["scenario"]
            cols = {}
            with zipfile.ZipFile(path) as zf:
                for info in zf.infolist():
                    if info.filename.endswith(".npy"):
                        cols[info.filename[:-4]] = _member(path, zf, info)
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as e:
            raise ScenarioError(
                "RUN_DIR", self.run_dir, _RUN_DIR_ALLOWED, f"cannot be read ({e})"
            ) from None
        if "t" not in cols or cols["t"].ndim != 1 or cols["t"].size == 0:
            raise ScenarioError(
                "RUN_DIR", self.run_dir, _RUN_DIR_ALLOWED, "has no recorded rows (column t)"
            )
        n = cols["t"].size
        bad = [k for k, v in cols.items() if v.shape != (n,) or v.dtype.kind not in "fiu"]
        if bad:
            raise ScenarioError(
                "RUN_DIR",
                self.run_dir,
                _RUN_DIR_ALLOWED,
                f"trace.npz column {bad[0]} is not a number per row of t",
            )
        self.columns = {"t": cols.pop("t"), **cols}
        self.rows = n
        try:
            with open(os.path.join(self.run_dir, MARKER)) as f:
                self.source = f.read().strip() or "run"
        except OSError:
            self.source = "run"

    def row_range(self, t_from=None, t_to=None):
        """``(start, stop)``: the rows with ``t_from <= t <= t_to`` [s] (None: open end).
        ScenarioError ``--from`` / ``--to`` for a value that is not finite, a reversed
        range or one without a recorded row.

        Parameters
        ----------
        t_from, t_to : float, optional
            The time range [s] (None: open end).
        """
        t = self.columns["t"]
        span = f"the trace spans {float(t[0]):.9g} .. {float(t[-1]):.9g} s"
        for key, v in (("--from", t_from), ("--to", t_to)):
            if v is not None and not (isinstance(v, int | float) and math.isfinite(v)):
                raise ScenarioError(key, v, f"a finite time [s] ({span})")
        if t_from is not None and t_to is not None and t_from > t_to:
            raise ScenarioError("--to", t_to, f"a time >= --from = {t_from:g} s")
        start = 0 if t_from is None else int(np.searchsorted(t, t_from, side="left"))
        stop = self.rows if t_to is None else int(np.searchsorted(t, t_to, side="right"))
        if stop <= start:
            key, v = ("--from", t_from) if t_from is not None else ("--to", t_to)
            raise ScenarioError(key, v, f"a range holding at least one recorded row ({span})")
        return start, stop

    def blocks(self, names, start, stop, rows=None):
        """Yield ``(t, {name: values})`` for consecutive row blocks of ``[start, stop)``
        (``rows`` each, default BLOCK_ROWS; arrays read into memory, in the columns' own
        dtypes).

        Parameters
        ----------
        names : iterable of str
            The columns read.
        start, stop : int
            The rows, ``[start, stop)``.
        rows : int > 0, optional
            Rows per block.
        """
        rows = rows or BLOCK_ROWS
        for s in range(start, stop, rows):
            e = min(stop, s + rows)
            t = np.array(self.columns["t"][s:e])
            yield t, {k: np.array(self.columns[k][s:e]) for k in names}
