"""The store of a sweep: its directory, batches on disk and results files.

``DIR/sweep.json``, ``DIR/batches/*.json`` (atomic), ``DIR/results.csv`` and
``DIR/results.parquet`` (see ``rdc.exec.sweep``); ``sweep_from_dir`` and
``read_results`` read a finished sweep back (``rdc-emu plot``).
"""

import csv
import json
import math
import os
import shutil
from pathlib import Path

from firmware_model._jit_cache import source_hash
from rdc import __version__
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_run import selected_columns
from rdc.exec.sweep_spec import SweepError
from rdc.fmt import csv_cell
from rdc.io.output import check_out_dir, write_atomic, write_json

MARKER = ".rdc-emu-sweep"


def batch_size(count):
    """Scenarios per batch: about 64 batches, 1..256 scenarios each (a function of the
    count alone, so that a resumed run finds the same batches).

    Parameters
    ----------
    count : int >= 0
        Scenarios of the sweep.
    """
    return max(1, min(256, math.ceil(count / 64)))


def batches(count):
    """``[(start, stop), ...]`` covering ``range(count)``.

    Parameters
    ----------
    count : int >= 0
        Scenarios of the sweep.
    """
    b = batch_size(count)
    return [(s, min(count, s + b)) for s in range(0, count, b)]


def batch_path(out, start, stop):
    """``DIR/batches/<start>-<stop>.json``, the file of one batch.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep directory.
    start, stop : int >= 0
        The batch's scenario indices ``start .. stop - 1``.
    """
    return Path(out) / "batches" / f"{start:09d}-{stop:09d}.json"


def code_hash():
    """The hash of the project's sources (``firmware_model._jit_cache.source_hash``): the
    batches of a sweep resume only under the code that computed them."""
    return source_hash(Path(__file__).resolve().parent.parent)


def _describe(sweep):
    d = sweep.describe()
    d["version"] = __version__
    d["code"] = code_hash()
    d["fingerprint"] = sweep.fingerprint()
    d["batch_size"] = batch_size(sweep.count)
    d["file_text"] = sweep.text
    d["base_text"] = sweep.base_text
    return d


def open_store(out, sweep, force=False):
    """Create ``out`` for ``sweep`` or check that it holds this same sweep (resume): True
    when created, False to resume.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep directory.
    sweep : rdc.exec.sweep_spec.Sweep
    force : bool
        Replace a directory holding another sweep, or this sweep from other code.
    """
    # the places no command may write to (the current or home directory, /, a file); the
    # foreign-directory rule follows below, with the sweep's own marker
    check_out_dir(out, force=True)
    out = Path(out)
    meta = out / "sweep.json"
    if out.is_dir() and any(out.iterdir()):
        old = None
        if (out / MARKER).exists() and meta.exists():
            try:
                old = json.loads(meta.read_text())
            except (OSError, ValueError):
                old = None
        same = old is not None and old.get("fingerprint") == sweep.fingerprint()
        if same and old.get("code") == code_hash():
            return False  # resume
        if same and not force:
            raise SweepError(
                "--out",
                str(out),
                "a directory holding this sweep run by this same code (to resume)",
                f"holds this sweep's batches from other code (rdc-emu {old.get('version')}, "
                f"sources {old.get('code')}; now {__version__}, {code_hash()}): resuming would "
                "mix rows of two versions; use another --out, or --force to start it again",
            )
        if not same and not force:
            what = (
                f"holds a different sweep ({old.get('source')}, {old.get('count')} scenarios)"
                if old is not None
                else "is not empty and holds no sweep of rdc-emu"
            )
            raise SweepError(
                "--out",
                str(out),
                "an empty or new directory, or one holding this same sweep (to resume)",
                f"{what}; use another --out or --force to replace it",
            )
        shutil.rmtree(out)
    (out / "batches").mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("sweep\n")
    write_json(meta, _describe(sweep), indent=1)
    return True


def finished(out, count):
    """The batches of ``range(count)`` already on disk (readable, complete).

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep directory.
    count : int >= 0
        Scenarios of the sweep.
    """
    done = {}
    for start, stop in batches(count):
        p = batch_path(out, start, stop)
        if p.exists():
            try:
                rows = json.loads(p.read_text())
            except (OSError, ValueError):
                continue  # never happens with atomic writes; recomputed if it does
            if [r["index"] for r in rows] == list(range(start, stop)):
                done[(start, stop)] = rows
    return done


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------


def columns(sweep):
    """The results table's columns, in order.

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    """
    axes = [a.key for a in sweep.axes]
    seed = [] if "run.seed" in axes else ["run.seed"]
    return ["index", *axes, *seed, *selected_columns(sweep.metrics), "wall_s"]


def write_results(out, sweep, rows):
    """``results.csv`` and ``results.parquet`` (atomic), rows sorted by index.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep directory.
    sweep : rdc.exec.sweep_spec.Sweep
    rows : iterable of dict
        Every scenario's row (``rdc.exec.sweep_run.sweep_rows``).
    """
    cols = columns(sweep)
    rows = sorted(rows, key=lambda r: r["index"])

    def write_csv(f):
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([csv_cell(r.get(c)) for c in cols])

    write_atomic(Path(out) / "results.csv", write_csv)
    # pyarrow on use: its import costs ~0.3 s
    import pyarrow as pa
    import pyarrow.parquet as pq  # (pyarrow: as above)

    table = pa.Table.from_pylist([{c: r.get(c) for c in cols} for r in rows])
    tmp = Path(out) / ".results.parquet.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, Path(out) / "results.parquet")
    return table


def read_results(out):
    """The results table of a finished sweep directory (a pyarrow Table).

    Parameters
    ----------
    out : str or pathlib.Path
        A finished sweep directory.
    """
    # pyarrow on use: its import costs ~0.3 s
    import pyarrow.parquet as pq

    p = Path(out) / "results.parquet"
    if not p.exists():
        raise SweepError(
            "DIR", str(out), "a finished sweep directory (results.parquet)", "holds no results"
        )
    return pq.read_table(p)


def sweep_from_dir(out):
    """Rebuild the Sweep of a sweep directory from its sweep.json.

    Parameters
    ----------
    out : str or pathlib.Path
        A sweep directory.
    """
    meta = Path(out) / "sweep.json"
    try:
        d = json.loads(meta.read_text())
    except (OSError, ValueError):
        raise SweepError(
            "DIR", str(out), "a sweep directory (with sweep.json)", "holds no sweep.json"
        ) from None
    return loads_sweep(d["file_text"], source=d["source"], base_text=d["base_text"])
