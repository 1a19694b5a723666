"""VCD (IEEE 1364 value change dump) and a GTKWave save file: GTKWave, Surfer.

One scope per group of ``rdc.io.export.channels`` (``plant``, ``estimates``,
``registers``).  A register is an ``integer`` vector of its container width (32 or 64
bits, two's complement, leading zeros dropped as usual); an SI column (and a register of
the float twin, ``--reference float``) a ``real`` written
with the shortest text that reads back to the same float64 (so values are exact).  Time:
the coarsest timescale of 1 ns, 100 ps, ... 1 fs in which every recorded instant is a whole
number (1 ns for rates such as 16 kHz); when none is, 1 fs with the instants rounded (the
``$comment`` says so).  A trace starting before t = 0 (a capture with pre-trigger) is
shifted to start at 0 (the ``$comment`` gives the shift).

pyvcd writes the header (declarations, identifiers, ``$dumpvars``) and the ``.gtkw``
(signals grouped as the scopes, the SI columns as analog traces, registers as signed
decimals); the value changes are formatted a block at a time by pyarrow's string kernels
in the syntax pyvcd writes (a value only where it changed, a time only where something
changed), which keeps a 10 s full-rate trace to a few seconds where one ``change`` call
per value would take minutes.
"""

import io

import numpy as np
from numba import njit

from rdc.io.export.channels import GROUPS
from rdc.io.export.trace_file import missing_extra

SCOPES = dict(zip(GROUPS, GROUPS, strict=True))
# (timescale, seconds per unit), coarsest first
TIMESCALES = (
    ("1 ns", 1e-9),
    ("100 ps", 1e-10),
    ("10 ps", 1e-11),
    ("1 ps", 1e-12),
    ("100 fs", 1e-13),
    ("10 fs", 1e-14),
    ("1 fs", 1e-15),
)
# A time within this fraction of a unit (plus float rounding) of a whole number is one.
_WHOLE = 1e-3


def timescale(trace, start, stop):
    """``(timescale, seconds_per_unit, origin_s, exact)`` for rows ``[start, stop)``
    (module docstring): ``exact`` False when the instants had to be rounded to 1 fs.

    Parameters
    ----------
    trace : rdc.io.export.trace_file.Trace
        The run's trace file.
    start, stop : int
        The rows written, ``[start, stop)``.
    """
    origin = min(0.0, float(trace.columns["t"][start]))
    ok = [True] * len(TIMESCALES)
    last = [-1.0] * len(TIMESCALES)
    for t, _ in trace.blocks([], start, stop):
        for i, (_, unit) in enumerate(TIMESCALES):
            if not ok[i]:
                continue
            x = (t - origin) / unit
            r = np.rint(x)
            whole = np.all(np.abs(x - r) <= _WHOLE + 1e-15 * np.abs(x))
            rising = r[0] > last[i] and bool(np.all(r[1:] > r[:-1]))
            ok[i] = bool(whole and rising)
            last[i] = float(r[-1])
    for i, (name, unit) in enumerate(TIMESCALES):
        if ok[i]:
            return name, unit, origin, True
    return TIMESCALES[-1][0], TIMESCALES[-1][1], origin, False


def _libs():
    try:
        # pyvcd: the optional extra rdc-emu[export]
        from vcd import VCDWriter
        from vcd.gtkw import GTKWFlag, GTKWSave  # (pyvcd, as above)
    except ImportError:
        raise missing_extra("vcd", "pyvcd") from None
    return VCDWriter, GTKWSave, GTKWFlag


def _header(chans, ts_name, comment, version):
    """The VCD header by pyvcd and the identifier of each channel."""
    VCDWriter, _, _ = _libs()
    buf = io.StringIO()
    w = VCDWriter(buf, timescale=ts_name, date="", comment=comment, version=version)
    idents = {}
    for c in chans:
        if c.is_integer:
            var = w.register_var(SCOPES[c.group], c.name, "integer", size=8 * c.dtype.itemsize)
        else:
            var = w.register_var(SCOPES[c.group], c.name, "real", init=0.0)
        idents[c.name] = var.ident
    w.flush()  # declarations and $dumpvars at time 0
    text = buf.getvalue()
    w.close()
    return text, idents


@njit(cache=True)
def _write_rows(
    ts, stamp, kind, col, ivals, iwidth, ich, fch, fdata, foff, fstart, ids, idoff, out
):
    """Format the value changes of a block into ``out``; the number of bytes written.

    Per row ``r``: ``#ts[r]`` if ``stamp[r]``, then for each variable ``j`` (``kind`` 0:
    integer column ``col[j]`` of ``ivals``, changed where ``ich``; 1: real column
    ``col[j]``, changed where ``fch``, its texts consecutive in ``fdata``/``foff`` from
    ``fstart[col[j]]``) ``b<bits> <id>`` or ``r<text> <id>``, ``id`` = ``ids[idoff[j]:
    idoff[j + 1]]``.

    Scaling and overflow
    --------------------
    An integer is written as the two's complement of its ``iwidth`` (32 or 64) low bits
    of the int64 ``ivals`` (the sign-extended register), leading zeros dropped (at least
    one digit): exact for every value of the container.  ``ts`` >= 0 int64 in decimal.
    """
    pos = 0
    digits = np.empty(20, np.uint8)
    fcur = fstart.copy()
    one = np.uint64(1)
    for r in range(ts.size):
        if stamp[r]:
            out[pos] = 35  # '#'
            pos += 1
            v = ts[r]
            nd = 0
            while True:
                digits[nd] = 48 + v % 10
                nd += 1
                v //= 10
                if v == 0:
                    break
            for i in range(nd - 1, -1, -1):
                out[pos] = digits[i]
                pos += 1
            out[pos] = 10
            pos += 1
        for j in range(kind.size):
            k = col[j]
            if kind[j] == 0:
                if not ich[r, k]:
                    continue
                out[pos] = 98  # 'b'
                pos += 1
                u = np.uint64(ivals[r, k])
                nb = iwidth[k]
                while nb > 1 and ((u >> np.uint64(nb - 1)) & one) == 0:
                    nb -= 1
                for b in range(nb - 1, -1, -1):
                    out[pos] = 48 + np.uint8((u >> np.uint64(b)) & one)
                    pos += 1
            else:
                if not fch[r, k]:
                    continue
                out[pos] = 114  # 'r'
                pos += 1
                i = fcur[k]
                fcur[k] += 1
                for b in range(foff[i], foff[i + 1]):
                    out[pos] = fdata[b]
                    pos += 1
            out[pos] = 32
            pos += 1
            for b in range(idoff[j], idoff[j + 1]):
                out[pos] = ids[b]
                pos += 1
            out[pos] = 10
            pos += 1
    return pos


_NONE = np.zeros(0, np.uint8)


def _changed(x, prev, name):
    """Rows where ``x`` differs from the row before (bit for bit; ``prev``: the last
    value of the block before, by name)."""
    key = x.view(np.int64) if x.dtype == np.float64 else x
    ch = np.empty(x.size, bool)
    ch[0] = name not in prev or key[0] != prev[name]
    np.not_equal(key[1:], key[:-1], out=ch[1:])
    prev[name] = key[-1]
    return ch


def _body(f, trace, chans, idents, start, stop, unit, origin):
    # pyarrow: heavy to import, needed only here (the shortest exact text of a float64)
    import pyarrow as pa
    import pyarrow.compute as pc  # (pyarrow, as above)

    ints = [c for c in chans if c.is_integer]
    reals = [c for c in chans if not c.is_integer]
    order = ints + reals
    kind = np.array([0] * len(ints) + [1] * len(reals), np.int64)
    col = np.array(list(range(len(ints))) + list(range(len(reals))), np.int64)
    iwidth = np.array([8 * c.dtype.itemsize for c in ints], np.int64)
    id_bytes = [idents[c.name].encode() for c in order]
    ids = np.frombuffer(b"".join(id_bytes) or b" ", np.uint8)
    idoff = np.concatenate([[0], np.cumsum([len(b) for b in id_bytes])]).astype(np.int64)
    idlen = np.diff(idoff)
    prev = {}
    dumped = 0  # pyvcd's $dumpvars is at #0
    for t, block in trace.blocks([c.name for c in chans], start, stop):
        n = t.size
        ts = np.rint((t - origin) / unit).astype(np.int64)
        ivals = np.empty((n, len(ints)), np.int64)
        ich = np.empty((n, len(ints)), bool)
        for k, c in enumerate(ints):
            ivals[:, k] = block[c.name]
            ich[:, k] = _changed(block[c.name], prev, c.name)
        fch = np.empty((n, len(reals)), bool)
        texts, fstart, base, total = [], np.zeros(len(reals), np.int64), 0, 0
        offs = [np.zeros(1, np.int64)]
        for k, c in enumerate(reals):
            x = block[c.name].astype(np.float64)
            fch[:, k] = ch = _changed(x, prev, c.name)
            s = pc.cast(pa.array(x[ch]), pa.string())
            _, o, d = s.buffers()
            o = np.frombuffer(o, np.int32, count=len(s) + 1).astype(np.int64)
            texts.append(np.frombuffer(d, np.uint8, count=int(o[-1])) if o[-1] else _NONE)
            fstart[k] = base
            offs.append(o[1:] + total)
            base += len(s)
            total += int(o[-1])
        foff = np.concatenate(offs)
        fdata = np.concatenate(texts) if texts else _NONE
        stamp = (ich.any(axis=1) if ints else np.zeros(n, bool)) | fch.any(axis=1)
        if start + n >= stop:
            stamp[-1] = True  # the last instant, so that a viewer shows the whole span
        stamp[0] &= ts[0] != dumped
        size = (
            n * 22
            + int(fdata.size)
            + int(fch.sum()) * 3
            + int((fch.sum(0) * idlen[len(ints) :]).sum())
        )
        size += int((ich.sum(0) * (iwidth + 3 + idlen[: len(ints)])).sum())
        out = np.empty(size, np.uint8)
        m = _write_rows(
            ts,
            stamp,
            kind,
            col,
            ivals,
            iwidth,
            ich,
            fch,
            fdata,
            foff,
            fstart,
            ids,
            idoff,
            out,
        )
        f.write(memoryview(out)[:m])
        dumped = int(ts[-1])
        start += n


def write_gtkw(path, vcd_name, chans):
    """The GTKWave save file: the channels grouped as their scopes, SI columns as analog
    (interpolated) traces, registers as signed decimals; ``vcd_name`` relative to it.

    Parameters
    ----------
    path : pathlib.Path
        The ``.gtkw`` file.
    vcd_name : str
        The VCD file's name, relative to ``path``.
    chans : list of rdc.io.export.channels.Channel
        The channels in the VCD.
    """
    _, GTKWSave, GTKWFlag = _libs()
    with open(path, "w") as f:
        g = GTKWSave(f)
        g.dumpfile(vcd_name, abspath=False)
        g.sst_expanded(True)
        g.signals_width(220)
        for group in GROUPS:
            cs = [c for c in chans if c.group == group]
            if not cs:
                continue
            with g.group(group):
                for c in cs:
                    name = f"{SCOPES[group]}.{c.name}"
                    if c.is_integer:
                        g.trace(name, datafmt="signed")
                    else:
                        g.trace(name, datafmt="real", extraflags=GTKWFlag.analog_interpolated)
                        for _ in range(3):  # an analog trace four rows high
                            g.blank(analog_extend=True)


def write_vcd(path, gtkw_path, vcd_name, trace, chans, start, stop, text, version):
    """Write rows ``[start, stop)`` of ``chans`` (``t`` is the time) to ``path`` and the
    GTKWave save file to ``gtkw_path`` (naming the VCD ``vcd_name``).

    Parameters
    ----------
    path : pathlib.Path
        The VCD file.
    gtkw_path : pathlib.Path
        The GTKWave save file.
    vcd_name : str
        The VCD's name as the save file refers to it.
    trace : rdc.io.export.trace_file.Trace
        The run's trace file.
    chans : list of rdc.io.export.channels.Channel
        The channels written.
    start, stop : int
        The rows written, ``[start, stop)``.
    text : str
        The header comment.
    version : str
        The ``$version`` text.
    """
    chans = [c for c in chans if c.name != "t"]
    ts_name, unit, origin, exact = timescale(trace, start, stop)
    notes = [text]
    if origin != 0.0:
        notes.append(f"time 0 is t = {origin!r} s (the trace starts before 0)")
    if not exact:
        notes.append("the instants are not whole numbers of any timescale: rounded to 1 fs")
    comment = "\n".join(notes).replace("$end", "$ end")
    header, idents = _header(chans, ts_name, comment, version)
    with open(path, "wb") as f:
        f.write(header.encode())
        _body(f, trace, chans, idents, start, stop, unit, origin)
    write_gtkw(gtkw_path, vcd_name, chans)
    return ts_name
