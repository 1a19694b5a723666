"""Recordings streamed to disk in blocks: memory bounded whatever the run's length.

A long run's recording does not fit in memory (600 s at ``run.decimate = 1`` records
9.6 M rows of 13 SI columns and 224 B of registers: 3.1 GB).  ``rdc.sim.driver.simulate``
with a ``sink`` holds a buffer of ``rdc.sim.driver.STREAM_ISRS`` ISRs and hands each full
buffer to the sink; ``TraceSink`` (``rdc-emu run``) appends each column to its own
``.npy`` file (``ColumnFiles``: its header written first, for the run's known length),
``rdc.io.vectors.VectorSink`` the golden vectors' CSV rows and arrays.  At the end the
columns are packed into the ``.npz`` file (``ColumnFiles.pack``) member by member, each
file removed once copied, so the disk holds the outputs plus one column.

The bytes are those of ``np.savez`` (and ``np.savez_compressed``) of the same arrays: the
same ``.npy`` headers, the same ZIP members in the same order, the data handed to the ZIP
writer in the chunks ``numpy.lib.format.write_array`` uses (16 MiB), so a compressed
member deflates to the same bytes.  ``tests/test_streaming.py`` compares them.
"""

import io
import os
import shutil
import zipfile
from collections.abc import Mapping

import numpy as np
from numpy.lib import format as npy_format

# numpy.lib.format.write_array writes an array in chunks of this many bytes (rounded down
# to whole items); the ZIP writer is given the same chunks.
NPY_WRITE_BYTES = 16 * 2**20
# A part file's columns are read back in blocks of this many rows (the run plot).
READ_ROWS = 1 << 18
# ZIP bookkeeping per member (local header, ZIP64 extra fields, central directory entry)
# and the .npy header, bounded: for the disk-space estimate.
MEMBER_OVERHEAD_BYTES = 512


def free_bytes(path):
    """Free space [B] of the file system holding ``path`` (an existing directory); the
    disk-space check reads it through this function (tests replace it).

    Parameters
    ----------
    path : str
        An existing directory.
    """
    return shutil.disk_usage(path).free


def npy_header(dtype, shape):
    """The ``.npy`` header ``np.save`` writes for a C-ordered array of ``dtype`` and
    ``shape`` (format 1.0: every header of this project fits).

    Parameters
    ----------
    dtype : numpy.dtype
        The array's element type.
    shape : tuple of int
        The array's shape.
    """
    d = {"descr": npy_format.dtype_to_descr(np.dtype(dtype)), "fortran_order": False}
    d["shape"] = tuple(int(s) for s in shape)
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, d)
    return buf.getvalue()


class ColumnFiles:
    """Arrays of known shape written block by block along their first axis, one ``.npy``
    file each in ``directory``.

    Parameters
    ----------
    directory : str
        An existing directory (the output set's temporary directory, or one inside it).
    specs : list of (str, numpy.dtype, tuple)
        Name, dtype and full shape of each array, in the order of the ``.npz`` members.
    """

    def __init__(self, directory, specs):
        self.directory = directory
        self.specs = [(name, np.dtype(dt), tuple(shape)) for name, dt, shape in specs]
        self.files = {}
        self.offsets = {}
        self.written = dict.fromkeys((s[0] for s in self.specs), 0)
        for name, dt, shape in self.specs:
            head = npy_header(dt, shape)
            f = open(self.path(name), "wb")  # noqa: SIM115 (closed in close())
            f.write(head)
            self.files[name] = f
            self.offsets[name] = len(head)

    def path(self, name):
        """The part file of array ``name``.

        Parameters
        ----------
        name : str
            The array.
        """
        return os.path.join(self.directory, name + ".npy")

    def append(self, name, block):
        """Append ``block`` (rows of array ``name``; any strides) to its file.

        Parameters
        ----------
        name : str
            The array.
        block : numpy.ndarray
            Rows of it.
        """
        a = np.ascontiguousarray(block, dtype=dict((s[0], s[1]) for s in self.specs)[name])
        self.files[name].write(memoryview(a).cast("B"))
        self.written[name] += a.shape[0]

    def close(self):
        """Close every file; a ``ValueError`` names an array short of its length."""
        for f in self.files.values():
            f.close()
        self.files = {}
        for name, _, shape in self.specs:
            if self.written[name] != shape[0]:
                raise ValueError(f"{name}: {self.written[name]} rows written, {shape[0]} expected")

    def read(self, name, a, b):
        """Rows ``a .. b - 1`` of a closed array ``name``, read from its file.

        Parameters
        ----------
        name : str
            The array.
        a, b : int >= 0
            The first row and one past the last.
        """
        dt, shape = next((s[1], s[2]) for s in self.specs if s[0] == name)
        per_row = int(np.prod(shape[1:], dtype=np.int64))
        out = np.fromfile(
            self.path(name),
            dt,
            count=(b - a) * per_row,
            offset=self.offsets[name] + a * per_row * dt.itemsize,
        )
        return out.reshape((b - a, *shape[1:]))

    def pack(self, npz_path, compress=False):
        """Pack the closed arrays into ``npz_path`` as ``np.savez`` (``compress``:
        ``np.savez_compressed``) would, removing each file once copied.

        Parameters
        ----------
        npz_path : str
            The ``.npz`` file written.
        compress : bool
            Deflate the members.
        """
        mode = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
        with zipfile.ZipFile(npz_path, mode="w", compression=mode, allowZip64=True) as zf:
            for name, dt, _ in self.specs:
                chunk = max(NPY_WRITE_BYTES // dt.itemsize, 1) * dt.itemsize
                left = os.path.getsize(self.path(name)) - self.offsets[name]
                with zf.open(name + ".npy", "w", force_zip64=True) as out:
                    with open(self.path(name), "rb") as f:
                        out.write(f.read(self.offsets[name]))
                        while left > 0:  # read(n) allocates n bytes first: no more than left
                            data = f.read(min(chunk, left))
                            out.write(data)
                            left -= len(data)
                os.remove(self.path(name))


def npz_bytes(specs):
    """Size [B] of the ``.npz`` file of ``specs`` (as ``ColumnFiles``), stored, with the
    ZIP and header overhead bounded by ``MEMBER_OVERHEAD_BYTES`` a member.

    Parameters
    ----------
    specs : list of (str, numpy.dtype, tuple)
        Each array's name, element type and shape.
    """
    total = 0
    for _, dt, shape in specs:
        total += int(np.prod(shape, dtype=np.int64)) * np.dtype(dt).itemsize
        total += MEMBER_OVERHEAD_BYTES
    return total


class TraceSink:
    """``rdc-emu run``'s streamed recording: the SI columns and the register fields of
    every recorded row appended to ``.npy`` part files in ``directory``, checked finite
    per block, packed into ``trace.npz`` by ``rdc.io.summary.write_run``.

    Parameters
    ----------
    directory : str
        Where the part files go (inside the output set's temporary directory).
    columns : sequence of str
        The SI trace columns (``rdc.sim.timeline.TRACE_COLUMNS``).
    regs_dtype : numpy.dtype or None
        The register record (None: no registers recorded).
    n_rows : int >= 0
        Rows the run records.
    """

    def __init__(self, directory, columns, regs_dtype, n_rows):
        self.columns = list(columns)
        self.regs_names = list(regs_dtype.names) if regs_dtype is not None else []
        specs = [(c, np.float64, (n_rows,)) for c in self.columns]
        for name in self.regs_names:
            sub = regs_dtype[name]
            specs.append(("reg_" + name, sub.base, (n_rows, *sub.shape)))
        self.n_rows = n_rows
        self.nonfinite = set()
        self.files = ColumnFiles(directory, specs)

    def write(self, trace, regs, inputs=None, inputs_adc=None):
        """One buffer: ``trace`` (n_columns, rows) [SI], ``regs`` (rows,) records or None.

        Parameters
        ----------
        trace : numpy.ndarray
            (n_columns, rows) SI columns.
        regs : numpy.ndarray or None
            (rows,) STATE_DTYPE records.
        inputs, inputs_adc : numpy.ndarray or None
            The firmware's inputs (not part of a trace: ignored).
        """
        for i, c in enumerate(self.columns):
            col = trace[i]
            if c not in self.nonfinite and not np.all(np.isfinite(col)):
                self.nonfinite.add(c)
            self.files.append(c, col)
        if self.regs_names and regs is not None:
            for name in self.regs_names:
                self.files.append("reg_" + name, regs[name])

    def finish(self):
        """Close the part files; the trace as ``Result.trace`` gives it (``StreamedTrace``)."""
        self.files.close()
        return StreamedTrace(self)


class StreamedTrace(Mapping):
    """The SI columns of a streamed run by name: read-only memory maps of the part files,
    opened on first use (valid until ``rdc.io.summary.write_run`` packs them), with
    ``sink`` (``TraceSink``) and ``nonfinite`` (the columns, in order, holding a value
    that is not finite)."""

    def __init__(self, sink):
        self.sink = sink
        self.nonfinite = [c for c in sink.columns if c in sink.nonfinite]
        self._maps = {}

    def __iter__(self):
        return iter(self.sink.columns)

    def __len__(self):
        return len(self.sink.columns)

    def __getitem__(self, key):
        if key not in self.sink.columns:
            raise KeyError(key)
        if key not in self._maps:
            self._maps[key] = np.load(self.sink.files.path(key), mmap_mode="r")
        return self._maps[key]

    def read(self, name, a, b):
        """Rows ``a .. b - 1`` of column ``name`` (read from disk, no memory map).

        Parameters
        ----------
        name : str
            The column.
        a, b : int >= 0
            The first row and one past the last.
        """
        return self.sink.files.read(name, a, b)

    @property
    def n_rows(self):
        """Rows of every column."""
        return self.sink.n_rows
