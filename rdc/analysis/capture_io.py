"""Capture files: reading, writing and the example captures of ``rdc-emu capture``.

A capture holds the SIN and COS outputs [V] over time [s], optionally the excitation [V]
and a reference angle (encoder: mechanical angle [rad]).  Formats (by file extension):

* CSV: a header row names the columns (default names ``t``, ``sin``, ``cos``,
  ``excitation``, ``angle``; ``--map sin=NAME,...`` renames);
* NumPy ``.npz``: arrays of those names;
* MDF4 ``.mf4``: channels of those names (``rdc.io.mdf_capture``; time: ``sin``'s master);
* WAV (PCM 8/16/24/32 bit): 2-4 channels in the order sin, cos, excitation, angle; time
  from the sample rate; the signals are the normalised samples (-1..1) times ``--scale``,
  the angle channel is ``pi`` times the normalised sample (a wrapped angle).

``--scale V_PER_UNIT`` multiplies the SIN, COS and excitation values (CSV, NPZ, MF4, WAV).
"""

import math
import os
import warnings
import wave
import zipfile

import numpy as np

from rdc.analysis.signals import wrap
from rdc.config import MAX_CAPTURE_BYTES, MAX_CAPTURE_LINE, MAX_CAPTURE_SAMPLES
from rdc.io.mdf_capture import read_mdf_columns, write_mdf_capture
from rdc.io.output import check_out_dir, output_dir, refuse_inputs_inside
from rdc.scenario import ScenarioError
from rdc.scenario.schema import FIELDS

COLUMNS = ("t", "sin", "cos", "excitation", "angle")


REQUIRED = ("t", "sin", "cos")


WAV_CHANNELS = ("sin", "cos", "excitation", "angle")


def bad_capture(path, reason):
    """The ScenarioError of a capture file ``path`` that is not valid, for ``reason``.

    Parameters
    ----------
    path : str or os.PathLike
        The capture file.
    reason : str
        What is wrong with it.
    """
    return ScenarioError("capture", str(path), "a valid capture", reason)


class Capture(dict):
    """The columns of a capture (``t``, ``sin``, ``cos``, ...) and the file they came from
    (``path``), so that later checks name it."""

    def __init__(self, columns, path="capture"):
        super().__init__(columns)
        self.path = path


def capture_path(cap):
    """The file a capture came from (``"capture"`` if it has none), for messages.

    Parameters
    ----------
    cap : dict
        A capture (:func:`read_capture`).
    """
    return getattr(cap, "path", "capture")


def parse_map(text):
    """``"sin=A,cos=B"`` -> ``{"sin": "A", "cos": "B"}`` (capture column -> file name).
    ScenarioError ``--map`` for a name given twice (``sin=A,sin=B``) or two names mapped
    to one column (``sin=A,cos=A``, or ``sin=cos``: the file's ``cos`` would be read as
    SIN while the COS stays the file's ``cos``).

    Parameters
    ----------
    text : str
        The ``--map`` text: comma-separated ``capture column=file column`` pairs.
    """

    out = {}
    for item in filter(None, (text or "").split(",")):
        name, sep, col = item.partition("=")
        name = name.strip()
        if not sep or name not in COLUMNS or not col.strip():
            raise ScenarioError(
                "--map", text, f"NAME=COLUMN pairs, NAME one of {', '.join(COLUMNS)}"
            )
        if name in out:
            raise ScenarioError("--map", text, "each NAME at most once", f"maps {name} twice")
        out[name] = col.strip()
    # the column each capture name reads: its mapping, else its own name
    reads = {}
    for name in COLUMNS:
        col = out.get(name, name)
        if col in reads:
            other = reads[col]
            raise ScenarioError(
                "--map",
                text,
                "one file column per capture name",
                f"{other} and {name} would both read the column {col!r}",
            )
        reads[col] = name
    return out


def _check_size(path):
    size = os.path.getsize(path)
    if size > MAX_CAPTURE_BYTES:
        raise bad_capture(
            path,
            f"is {size} bytes, larger than the {MAX_CAPTURE_BYTES} bytes (1 GiB) a capture may "
            "be; cut it to the part to analyse",
        )


def _too_many(path, n=None):
    """The refusal of a capture of ``n`` samples per channel (None: more than the bound)."""
    many = "more than" if n is None else f"{n}, more than"
    return bad_capture(
        path,
        f"has {many} {MAX_CAPTURE_SAMPLES} samples per channel, the most a capture may "
        "have; cut it or decimate it",
    )


_DELIMITERS = {";": "semicolons", "\t": "tabs", "|": "vertical bars"}


def _delimiter_hint(line):
    """The reason for a CSV line separated by another character than a comma, or None."""
    if "," in line:
        return None
    for d, name in _DELIMITERS.items():
        if d in line:
            return (
                f"is separated by {name} ({d!r}), not commas; a capture CSV is "
                "comma-separated with a '.' decimal point (export it so, or convert it)"
            )
    return None


def _read_csv(path):
    with open(path, "rb") as f:
        head = f.read(MAX_CAPTURE_LINE * 2)
    if not head.strip(b"\xef\xbb\xbf \t\r\n"):
        raise bad_capture(path, "is empty; a capture CSV has a header row and data rows")
    if b"\x00" in head:
        raise bad_capture(path, "is not text (it holds NUL bytes); a capture CSV is text")
    lines = head.split(b"\n")
    if len(lines) < 3 and len(head) == MAX_CAPTURE_LINE * 2:
        raise bad_capture(
            path, f"has a line longer than {MAX_CAPTURE_LINE} bytes; a capture CSV is text rows"
        )
    try:
        data, header = _parse_csv(path)
    except UnicodeDecodeError as e:
        raise bad_capture(path, f"is not UTF-8 text ({e.reason} at byte {e.start})") from None
    if data.size == 0:
        raise bad_capture(path, "has a header but no data rows")
    if data.shape[0] > MAX_CAPTURE_SAMPLES:
        raise _too_many(path)
    if data.shape[1] != len(header):
        raise bad_capture(path, f"has {data.shape[1]} columns but a header of {len(header)} names")
    return {h: data[:, i] for i, h in enumerate(header)}


def _parse_csv(path):
    """The numbers and the header of a CSV capture (its refusals as ``_read_csv``)."""
    # utf-8-sig: a byte-order mark (spreadsheet and scope exports) is not part of the name
    with open(path, encoding="utf-8-sig") as f:
        first = f.readline().strip()
        header = [h.strip() for h in first.split(",")]
        hint = _delimiter_hint(first)
        if hint and len(header) == 1:
            raise bad_capture(path, hint)
        dup = sorted({h for h in header if header.count(h) > 1})
        if dup:
            raise bad_capture(
                path, f"has the column name {dup[0]!r} more than once in its header {first!r}"
            )
        if "" in header:
            raise bad_capture(path, f"has an empty column name in its header {first!r}")
        try:
            with warnings.catch_warnings():  # no data rows: refused below, not a warning
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(f, delimiter=",", ndmin=2, max_rows=MAX_CAPTURE_SAMPLES + 1)
        except UnicodeDecodeError:
            raise
        except ValueError as e:
            f.seek(0)
            f.readline()
            hint = _delimiter_hint(f.readline(MAX_CAPTURE_LINE))
            raise bad_capture(path, hint or f"has a row that is not numbers ({e})") from None
    return data, header


def _npz_column(path, name, a):
    """A NPZ array as float64 values: real numbers of at least 16 bits, one axis."""
    kind = a.dtype.kind
    if kind in "mM":
        raise bad_capture(
            path,
            f"array {name!r} is {a.dtype} (dates or durations); save the time in seconds "
            "as float64",
        )
    if kind not in "fiu" or (kind in "iu" and a.dtype.itemsize < 2) or a.dtype.itemsize > 8:
        raise bad_capture(
            path,
            f"array {name!r} is {a.dtype}; a capture's arrays are real numbers (float, or "
            "integers of 16 bits or more), not booleans, bytes, strings or complex values",
        )
    if sum(d > 1 for d in a.shape) > 1:
        raise bad_capture(path, f"array {name!r} has the shape {a.shape}; one axis is needed")
    return np.asarray(a, float).ravel()


def _read_npz(path):
    try:
        z = np.load(path)  # allow_pickle=False: a pickle or object array is refused
    except ValueError as e:
        raise bad_capture(path, f"cannot be read ({e}; pickled data is not a capture)") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise bad_capture(path, "is a single NumPy array, not an .npz archive of named arrays")
    with z:
        total = sum(i.file_size for i in z.zip.infolist())
        if total > MAX_CAPTURE_BYTES:
            raise bad_capture(
                path,
                f"holds {total} bytes uncompressed, more than the {MAX_CAPTURE_BYTES} bytes "
                "(1 GiB) a capture may be",
            )
        cols = {}
        for k in z.files:
            try:
                a = z[k]
            except ValueError as e:
                raise bad_capture(
                    path, f"array {k!r} cannot be read ({e}; object arrays are not a capture)"
                ) from None
            cols[k] = _npz_column(path, k, a)
            if cols[k].size > MAX_CAPTURE_SAMPLES:
                raise _too_many(path, cols[k].size)
    return cols


def _read_wav(path, scale):
    with wave.open(str(path), "rb") as w:
        nch, width, rate, n = w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()
        if not 2 <= nch <= 4:
            raise bad_capture(
                path, f"has {nch} channels; a WAV capture has 2-4 (sin, cos, excitation, angle)"
            )
        if n > MAX_CAPTURE_SAMPLES:
            raise _too_many(path, n)
        raw = w.readframes(n)
    if width == 3:
        b = np.frombuffer(raw, np.uint8).reshape(-1, 3)
        x = (
            b[:, 0].astype(np.int32)
            | b[:, 1].astype(np.int32) << 8
            | b[:, 2].astype(np.int32) << 16
        )
        x = np.where(x >= 2**23, x - 2**24, x) / 2.0**23
    elif width == 1:
        x = (np.frombuffer(raw, np.uint8).astype(float) - 128.0) / 128.0
    else:
        x = np.frombuffer(raw, {2: "<i2", 4: "<i4"}[width]).astype(float) / 2.0 ** (8 * width - 1)
    x = x.reshape(-1, nch)
    out = {"t": np.arange(x.shape[0]) / float(rate)}
    for i, name in enumerate(WAV_CHANNELS[:nch]):
        out[name] = x[:, i] * (math.pi if name == "angle" else 1.0)
    return out, True


def read_capture(path, mapping=None, scale=1.0):
    """The capture's columns as float64 arrays: ``t``, ``sin``, ``cos`` and, when present,
    ``excitation``, ``angle``.  ScenarioError ``capture`` naming the problem: unknown
    format, a file larger than ``MAX_CAPTURE_BYTES`` or with more than
    ``MAX_CAPTURE_SAMPLES`` rows (``rdc.config``), an empty CSV, a CSV separated by
    another character than a comma, a column name twice, an NPZ of pickled data, object,
    boolean, 8-bit, string, complex or date arrays, missing column, different lengths, NaN
    or infinite values, time not strictly increasing, fewer than 2 samples.

    Parameters
    ----------
    path : str or os.PathLike
        A CSV, NPZ, MF4 or WAV capture file.
    mapping : dict, optional
        Capture column -> the file's column name (:func:`parse_map`).
    scale : float > 0
        Factor applied to the signals (a WAV's full scale [V]).
    """

    mapping = dict(mapping or {})
    if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0):
        raise ScenarioError("--scale", scale, "a finite number > 0 [V per unit]")
    ext = os.path.splitext(str(path))[1].lower()
    if not os.path.isfile(path):
        raise bad_capture(path, "is not a readable file")
    try:
        _check_size(path)
        if ext == ".csv":
            cols, scaled = _read_csv(path), False
        elif ext == ".npz":
            cols, scaled = _read_npz(path), False
        elif ext == ".mf4":
            cols, scaled = read_mdf_columns(path, mapping), False
        elif ext == ".wav":
            cols, scaled = _read_wav(path, scale)
            mapping = {}
        else:
            raise bad_capture(path, "has an unknown format; use .csv, .npz, .mf4 or .wav")
    except (OSError, EOFError, wave.Error, KeyError, zipfile.BadZipFile) as e:
        raise bad_capture(path, f"cannot be read ({e})") from None
    out = {}
    for name in COLUMNS:
        col = mapping.get(name, name)
        if col in cols:
            out[name] = np.asarray(cols[col], float)
        elif name in REQUIRED:
            have = ", ".join(sorted(cols)) or "none"
            raise bad_capture(path, f"has no column {col!r} ({name}); columns: {have} (see --map)")
    n = out["t"].size
    if n > MAX_CAPTURE_SAMPLES:
        raise _too_many(path, n)
    for name, a in out.items():
        if a.size != n:
            raise bad_capture(path, f"column {name} has {a.size} values, t has {n}")
        if not np.all(np.isfinite(a)):
            i = int(np.nonzero(~np.isfinite(a))[0][0])
            raise bad_capture(path, f"column {name} has a NaN or infinite value at row {i}")
    if n < 2:
        raise bad_capture(path, f"has {n} samples; at least 2 are needed")
    dt = np.diff(out["t"])
    if not np.all(dt > 0):
        i = int(np.nonzero(dt <= 0)[0][0])
        raise bad_capture(path, f"time is not strictly increasing at row {i + 1}")
    for name in ("sin", "cos", "excitation"):
        if name in out and (scale != 1.0 or scaled):
            out[name] = out[name] * scale
    return Capture(out, path=str(path))


def example_capture(n_isr=1600, rate_hz=1.0e6, speed_rpm=1200.0):
    """A small synthetic capture (default scenario's resolver and carrier, constant speed):
    the columns of :func:`read_capture`.  By default 0.1 s at 1200 rpm: 1.6 turns after
    the 20 ms of start-up the statistics leave out (``capture.settle_s``), so its angle
    error harmonics are fitted over one whole turn
    (``rdc.analysis.signals.error_harmonics``).

    Parameters
    ----------
    n_isr : int >= 2
        Length of the capture in ISR periods of the default scenario.
    rate_hz : float > 0
        Sample rate of the capture [Hz].
    speed_rpm : float
        Constant speed of the rotor [rpm].
    """
    rs = FIELDS["resolver"]
    exc_v = rs["excitation_v"].default
    t = np.arange(int(n_isr / FIELDS["run"]["isr_hz"].default * rate_hz)) / rate_hz
    w = 2 * math.pi * rs["excitation_hz"].default
    theta = speed_rpm / 60.0 * 2 * math.pi * t
    amp = rs["ratio"].default * exc_v * np.sin(w * t)
    return {
        "t": t,
        "sin": amp * np.sin(theta),
        "cos": amp * np.cos(theta),
        "excitation": exc_v * np.sin(w * t),
        "angle": wrap(theta),
    }


def write_capture(path, cap, wav_full_scale_v=8.0):
    """Write a capture as CSV, NPZ, MF4 or WAV (16-bit PCM; signals divided by
    ``wav_full_scale_v``, the angle by pi; read it back with ``--scale wav_full_scale_v``).

    Parameters
    ----------
    path : str or os.PathLike
        The file; its suffix (``.csv``, ``.npz``, ``.mf4``, ``.wav``) picks the format.
    cap : dict
        The capture's columns (:func:`read_capture`).
    wav_full_scale_v : float > 0
        The signal level written as WAV full scale [V].
    """
    ext = os.path.splitext(str(path))[1].lower()
    names = [c for c in COLUMNS if c in cap]
    if ext == ".csv":
        data = np.column_stack([cap[c] for c in names])
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    elif ext == ".npz":
        np.savez(path, **{c: cap[c] for c in names})
    elif ext == ".mf4":
        write_mdf_capture(path, {c: cap[c] for c in names})
    elif ext == ".wav":
        chans = [c for c in WAV_CHANNELS if c in cap]
        x = np.column_stack(
            [cap[c] / (math.pi if c == "angle" else wav_full_scale_v) for c in chans]
        )
        pcm = np.clip(np.round(x * 32768), -32768, 32767).astype("<i2")
        rate = round(1.0 / (cap["t"][1] - cap["t"][0]))
        with wave.open(str(path), "wb") as w:
            w.setnchannels(len(chans))
            w.setsampwidth(2)
            w.setframerate(rate)
            w.writeframes(pcm.tobytes())
    else:
        raise ValueError(f"write_capture: unknown format {ext!r}")


def refuse_input_inside(path, out_dir):
    """The output set replaces ``out_dir`` whole: an input file inside it would be deleted
    (exit 2 before anything runs; ``rdc.io.output.refuse_inputs_inside``, the one rule).

    Parameters
    ----------
    path : str or os.PathLike
        The input (capture) file.
    out_dir : str or os.PathLike
        The output directory.
    """
    refuse_inputs_inside(out_dir, [path])


def write_examples(out_dir, force=False):
    """``rdc-emu capture --write-example DIR``: ``example.csv``, ``example.npz`` and
    ``example.wav`` (read with ``--scale 8``) of :func:`example_capture`.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The directory the example files go into.
    force : bool
        Replace existing files.
    """
    check_out_dir(out_dir, force)
    cap = example_capture()
    with output_dir(out_dir, "capture-examples", force) as tmp:
        for ext in ("csv", "npz", "wav"):
            write_capture(os.path.join(tmp, f"example.{ext}"), cap)
    print(f"rdc-emu capture -> {out_dir}/  example.csv, example.npz, example.wav (--scale 8)")
    print(f"  try: rdc-emu capture {out_dir}/example.csv --out out/capture")
    return 0
