"""MDF4 (ASAM MDF 4.10, ``.mf4``) with asammdf: CANape, INCA, the asammdf GUI, MATLAB.

One channel group per group of ``rdc.io.export.channels`` (``plant``, ``estimates``,
``registers``), each with its time master channel ``time`` [s] (the trace's ``t``).  SI
columns are float64 channels with their unit; a register is its raw integer (int32 or
int64, as in the firmware) with a linear conversion ``phys = factor * raw`` to its SI unit,
so a viewer shows physical values and the raw codes stay exact (``MDF.get(name,
raw=True)``).  The header comment holds the tool and its version and the resolved scenario
(JSON).  Blocks are appended with ``MDF.extend``; asammdf keeps them in its temporary file,
so memory stays bounded.
"""

import html

from rdc.io.export.channels import GROUPS
from rdc.io.export.trace_file import missing_extra


def _mdf():
    try:
        # asammdf: the optional extra rdc-emu[export], and slow to import
        from asammdf import MDF, Signal
    except ImportError:
        raise missing_extra("mf4", "asammdf") from None
    return MDF, Signal


def header_comment(text, properties):
    """The MDF4 header comment (``<HDcomment>``): ``text`` and ``properties`` (name ->
    str) as common properties.

    Parameters
    ----------
    text : str
        The comment's text.
    properties : dict of str
        Name -> value, written as common properties.
    """
    props = "".join(
        f'<e name="{html.escape(k)}">{html.escape(str(v))}</e>' for k, v in properties.items()
    )
    return (
        f"<HDcomment><TX>{html.escape(text)}</TX>"
        f"<common_properties>{props}</common_properties></HDcomment>"
    )


def write_mf4(path, trace, chans, start, stop, text, properties):
    """Write rows ``[start, stop)`` of the channels ``chans`` of ``trace`` to ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The MF4 file.
    trace : rdc.io.export.trace_file.Trace
        The run's trace file.
    chans : list of rdc.io.export.channels.Channel
        The channels written.
    start, stop : int
        The rows written, ``[start, stop)``.
    text : str
        The header comment's text.
    properties : dict of str
        The header's common properties.
    """
    MDF, Signal = _mdf()
    groups = [(g, [c for c in chans if c.group == g and c.name != "t"]) for g in GROUPS]
    groups = [(g, cs) for g, cs in groups if cs]
    names = [c.name for _, cs in groups for c in cs]
    mdf = MDF(version="4.10")
    try:
        index = {}
        for t, block in trace.blocks(names, start, stop):
            for g, cs in groups:
                if g not in index:
                    sigs = [
                        Signal(
                            block[c.name],
                            t,
                            unit=c.unit,
                            name=c.name,
                            comment=c.comment,
                            conversion=None if c.factor is None else {"a": c.factor, "b": 0.0},
                        )
                        for c in cs
                    ]
                    mdf.append(sigs, acq_name=g, comment=g, common_timebase=True)
                    index[g] = len(mdf.groups) - 1
                else:
                    mdf.extend(index[g], [(t, None)] + [(block[c.name], None) for c in cs])
        mdf.header.comment = header_comment(text, properties)
        with open(path, "wb+") as f:  # a file object: asammdf would rename a path to *.mf4
            mdf.save(f)
    finally:
        mdf.close()
