"""``rdc-emu export``: a run's ``trace.npz`` as MDF4, VCD, CSV or Parquet.

Works on what ``rdc-emu run``, ``rdc-emu capture`` and a batch member write (a directory
with ``trace.npz`` and ``summary.json``); ``rdc-emu run --export FORMAT`` writes the file
beside ``trace.npz``.  One module per format (``mf4``, ``vcd``, ``csvfile``,
``parquet``); what each column is (group, unit, a register's conversion to SI):
``rdc.io.export.channels``.  Every format streams ``trace.npz`` in row blocks
(``rdc.io.export.trace_file``), so memory stays bounded for a long run.

Output: ``--out FILE`` (default ``RUN_DIR/trace.<ext>``; a VCD also writes its GTKWave
save file beside it, ``.gtkw``) is written to a temporary and renamed; an existing file is
refused (exit 2) unless ``--force`` (``rdc.io.output.output_files``).
"""

import json
import os

from rdc import __version__
from rdc.errors import ScenarioError
from rdc.io.export.channels import channels, select
from rdc.io.export.csvfile import write_csv
from rdc.io.export.mf4 import write_mf4
from rdc.io.export.parquet import write_parquet
from rdc.io.export.trace_file import Trace
from rdc.io.export.vcd import write_vcd
from rdc.io.output import output_files

FORMATS = {"mf4": ".mf4", "vcd": ".vcd", "csv": ".csv", "parquet": ".parquet"}


def out_paths(fmt, out):
    """The files a format writes for ``--out`` ``out``: the file, and for VCD its
    ``.gtkw`` beside it (the VCD's name with ``.gtkw`` for its extension).

    Parameters
    ----------
    fmt : {"mf4", "vcd", "csv", "parquet"}
        The export format.
    out : pathlib.Path
        The ``--out`` file.
    """
    if fmt != "vcd":
        return [out]
    return [out, os.path.splitext(out)[0] + ".gtkw"]


def _properties(trace):
    return {
        "tool": "rdc-emu",
        "tool_version": __version__,
        "source": f"rdc-emu {trace.source}",
        "scenario": json.dumps(trace.scenario, sort_keys=True),
    }


def export_run(run_dir, fmt, out=None, columns=None, t_from=None, t_to=None, force=False):
    """Export ``RUN_DIR/trace.npz`` as ``fmt`` (``mf4``, ``vcd``, ``csv``, ``parquet``).

    Parameters
    ----------
    run_dir : str
        A directory of ``rdc-emu run``, ``capture`` or a batch member.
    fmt : str in FORMATS
        The file format.
    out : str, optional
        The file to write (default ``run_dir/trace.<ext>``).
    columns : str or list of str, optional
        trace.npz column names or group names (``rdc.io.export.channels.select``);
        default all.
    t_from, t_to : float, optional
        [s] Only the rows with ``t_from <= t <= t_to``.
    force : bool
        Replace an existing file.

    Returns
    -------
    dict
        ``paths`` written, ``rows``, ``channels`` (count without the time) and, for VCD,
        ``timescale``.

    Raises
    ------
    ScenarioError
        Naming the option and value: an unknown format, a run directory without a trace,
        an unknown column, an empty time range, an existing ``out`` without ``force``, a
        format whose library (the ``export`` extra) is missing.
    """
    if fmt not in FORMATS:
        raise ScenarioError("--format", fmt, f"one of {', '.join(FORMATS)}")
    trace = Trace(run_dir)
    chans = select(channels(trace), columns)
    start, stop = trace.row_range(t_from, t_to)
    out = out if out is not None else os.path.join(trace.run_dir, "trace" + FORMATS[fmt])
    paths = out_paths(fmt, os.fspath(out))
    props = _properties(trace)
    text = f"rdc-emu {__version__}: {trace.source} {trace.run_dir}"
    info = {"paths": paths, "rows": stop - start, "channels": len(chans) - 1}
    with output_files(paths, force) as tmps:
        if fmt == "mf4":
            scen = json.dumps(trace.scenario, indent=1, sort_keys=True)
            body = f"{text}\n\nscenario (resolved):\n{scen}"
            write_mf4(tmps[0], trace, chans, start, stop, body, props)
        elif fmt == "vcd":
            name = os.path.basename(paths[0])
            info["timescale"] = write_vcd(
                tmps[0], tmps[1], name, trace, chans, start, stop, text, f"rdc-emu {__version__}"
            )
        elif fmt == "csv":
            write_csv(tmps[0], trace, chans, start, stop)
        else:
            write_parquet(tmps[0], trace, chans, start, stop, props)
    return info


def export_into(run_dir, formats):
    """``rdc-emu run --export FORMAT``: each format into ``run_dir/trace.<ext>``.

    Parameters
    ----------
    run_dir : pathlib.Path
        The run's directory (holding ``trace.npz``).
    formats : iterable of str
        The export formats.
    """
    return [export_run(run_dir, fmt) for fmt in formats]
