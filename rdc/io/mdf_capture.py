"""MDF4 captures (``rdc-emu capture FILE.mf4``): SIN, COS, excitation and angle channels of
a scope's or data logger's recording, read with asammdf (the ``export`` extra).

``--map sin=CHANNEL,...`` names the channels (default names ``sin``, ``cos``,
``excitation``, ``angle``); the time is the master channel of the ``sin`` channel's group,
or the channel ``t=CHANNEL`` names.  Values are the physical values (the channel's
conversion applied).  Every mapped channel must be sampled with ``sin`` (the same time
master): the capture's checks (``rdc.analysis.capture.read_capture``) then apply as for
CSV, NPZ and WAV.
"""

import numpy as np

from rdc.errors import ScenarioError

CHANNELS = ("sin", "cos", "excitation", "angle")


def _bad(path, reason):
    return ScenarioError("capture", str(path), "a valid capture", reason)


def _asammdf(path):
    try:
        # asammdf: the optional extra rdc-emu[export], and slow to import
        import asammdf
    except ImportError:
        raise _bad(path, "is MDF4, which needs asammdf: pip install 'rdc-emu[export]'") from None
    return asammdf


def _values(path, ch, samples):
    """A channel's physical values as float64: real numbers of at least 16 bits, one value
    per sample (as an NPZ capture's arrays), else ScenarioError naming the channel."""
    a = np.asarray(samples)
    kind = a.dtype.kind
    if kind not in "fiu" or (kind in "iu" and a.dtype.itemsize < 2) or a.ndim != 1:
        raise _bad(
            path,
            f"has channel {ch!r} of {a.dtype} values (shape {a.shape}); a capture's channels "
            "are real numbers (float, or integers of 16 bits or more), one per sample",
        )
    return np.asarray(a, float)


def read_mdf_columns(path, mapping):
    """The capture columns of the MDF4 file ``path`` for ``read_capture``: the mapped
    channels of ``t`` and CHANNELS as float64 arrays (``t`` the time master of ``sin``
    unless mapped), every other channel's name with the value None (named in messages).
    ``mapping``: the ``--map`` (capture name -> channel).  ScenarioError ``capture`` for
    a file asammdf cannot read, a channel name in several groups, a channel sampled on
    another time base than ``sin``, a channel of booleans, bytes, strings, complex values
    or arrays.

    Parameters
    ----------
    path : pathlib.Path
        The MDF4 file.
    mapping : dict or None
        Capture column -> channel name (``--map``).
    """

    asammdf = _asammdf(path)
    try:
        mdf = asammdf.MDF(str(path))
    except Exception as e:  # asammdf raises anything from struct.error to MdfException
        raise _bad(path, f"cannot be read as MDF4 ({type(e).__name__}: {e})") from None
    try:
        db = mdf.channels_db
        masters = {(g, mdf.masters_db.get(g)) for g in range(len(mdf.groups))}
        cols = {n: None for n, where in db.items() if not set(where) <= masters}
        base = None
        for name in ("sin", *CHANNELS[1:], "t"):
            ch = mapping.get(name, name)
            if ch not in db or (name == "t" and "t" not in mapping):
                continue
            where = db[ch]
            if len(where) > 1:
                groups = ", ".join(str(g) for g, _ in where)
                raise _bad(path, f"has channel {ch!r} in several groups ({groups}); rename it")
            sig = mdf.get(ch, group=where[0][0], index=where[0][1])
            stamps = np.asarray(sig.timestamps, float)
            if base is None:
                base = stamps
            elif name != "t" and not np.array_equal(stamps, base):
                raise _bad(
                    path,
                    f"has channel {ch!r} ({name}) on another time base than "
                    f"{mapping.get('sin', 'sin')!r}; record them in one channel group",
                )
            cols[ch] = _values(path, ch, sig.samples)
        if "t" not in mapping:
            cols["t"] = base  # None without sin: read_capture then names the missing sin
        return cols
    finally:
        mdf.close()


def write_mdf_capture(path, cap, comment="rdc-emu capture"):
    """Write the capture columns ``cap`` (``t`` and the channels by name, float64) as an
    MDF4 file: one channel group, time master [s], the signals [V], ``angle`` [rad].

    Parameters
    ----------
    path : pathlib.Path
        The MDF4 file.
    cap : dict of ndarray
        The capture columns (``t`` [s] and the channels).
    comment : str
        The file's header comment.
    """
    asammdf = _asammdf(path)
    t = np.asarray(cap["t"], float)
    sigs = [
        asammdf.Signal(np.asarray(cap[c], float), t, name=c, unit="rad" if c == "angle" else "V")
        for c in cap
        if c != "t"
    ]
    mdf = asammdf.MDF(version="4.10")
    try:
        mdf.append(sigs, acq_name="capture", comment=comment, common_timebase=True)
        with open(path, "wb+") as f:  # a file object: asammdf would rename a path to *.mf4
            mdf.save(f)
    finally:
        mdf.close()
