"""The store of a sweep: its directory, batches on disk and results files.

``DIR/sweep.json``, ``DIR/batches/*.json`` (atomic), ``DIR/results.csv`` and
``DIR/results.parquet`` (see ``rdc.exec.sweep``); ``sweep_from_dir`` and
``read_results`` read a finished sweep back (``rdc-emu plot``).
"""

import csv
import fcntl
import json
import math
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from firmware_model._jit_cache import source_hash
from rdc import __version__
from rdc.exec.sweep_parse import loads_sweep
from rdc.exec.sweep_run import selected_columns
from rdc.exec.sweep_spec import SweepError
from rdc.fmt import csv_cell
from rdc.io.output import check_out_dir, umask, write_atomic, write_json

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


# What differs between two sweeps, by sweep.json key, in words
_CHANGES = (
    ("base", "base scenario file"),
    ("base_sha256", "base scenario's content"),
    ("samples", "samples"),
    ("seed", "seed"),
    ("metrics", "metrics"),
    ("set", "[set] values"),
    ("axes", "axes"),
    ("count", "scenario count"),
    ("firmware_c", "C firmware (--firmware-c)"),
    ("ranges", "ranges setting"),
)


def _changes(old, sweep):
    """What of ``sweep`` differs from the sweep described by ``old`` (sweep.json), in words."""
    new = sweep.describe()
    found = [what for key, what in _CHANGES if old.get(key) != new.get(key)]
    return ", ".join(found) or "scenarios"


def plan_store(out, sweep, force=False):
    """What running ``sweep`` into ``out`` does, checked before anything is changed:
    ``"new"`` (create the store), ``"resume"`` (it holds this same sweep from this code) or
    ``"replace"`` (``force``: it holds something else); SweepError (exit 2) when refused.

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
    if not (out.is_dir() and any(out.iterdir())):
        return "new"
    old = None
    if (out / MARKER).exists() and meta.exists():
        try:
            old = json.loads(meta.read_text())
        except (OSError, ValueError):
            old = None
        if not isinstance(old, dict):
            old = None
    same = old is not None and old.get("fingerprint") == sweep.fingerprint()
    if same and old.get("code") == code_hash():
        return "resume"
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
            f"holds a different sweep ({old.get('source')}, {old.get('count')} scenarios; "
            f"this one differs in its {_changes(old, sweep)})"
            if old is not None
            else "is not empty and holds no sweep of rdc-emu"
        )
        raise SweepError(
            "--out",
            str(out),
            "an empty or new directory, or one holding this same sweep (to resume)",
            f"{what}; use another --out or --force to replace it",
        )
    return "replace"


def open_store(out, sweep, force=False, plan=None):
    """Create ``out`` for ``sweep`` or check that it holds this same sweep (resume): True
    when created, False to resume.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep directory.
    sweep : rdc.exec.sweep_spec.Sweep
    force : bool
        Replace a directory holding another sweep, or this sweep from other code.
    plan : str, optional
        ``plan_store``'s answer, when already asked (a ``"replace"`` whose old store the
        caller has moved aside creates the store afresh).
    """
    plan = plan_store(out, sweep, force) if plan is None else plan
    if plan == "resume":
        return False
    out = Path(out)
    if plan == "replace" and out.exists():
        shutil.rmtree(out)
    (out / "batches").mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("sweep\n")
    write_json(out / "sweep.json", _describe(sweep), indent=1)
    return True


@contextmanager
def locked(out):
    """Hold the sweep directory ``out``'s lock (``flock`` on the directory itself) for the
    duration: two sweeps finishing together in one directory write its results files one
    after the other.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep directory (existing).
    """
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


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
    fd, tmp = tempfile.mkstemp(prefix=".results.parquet.", suffix=".tmp", dir=out)
    try:
        os.fchmod(fd, 0o666 & ~umask())  # as open() would create it (mkstemp's is 0600)
        with os.fdopen(fd, "wb") as f:
            pq.write_table(table, f)
        os.replace(tmp, Path(out) / "results.parquet")
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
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
    import pyarrow as pa  # (pyarrow: as above)

    try:
        return pq.read_table(p)
    except (OSError, pa.ArrowException) as e:
        raise SweepError(
            "DIR",
            str(out),
            "a finished sweep directory (results.parquet)",
            f"has a results.parquet that cannot be read ({e}); run the sweep again into it "
            "(its batches are kept) to write it anew",
        ) from None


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
    if not isinstance(d, dict) or not isinstance(d.get("file_text"), str):
        raise SweepError(
            "DIR",
            str(out),
            "a sweep directory (with the sweep.json rdc-emu sweep wrote)",
            "has a sweep.json without the sweep's text (file_text): not written by rdc-emu "
            "sweep, or edited",
        )
    source = d.get("source") if isinstance(d.get("source"), str) else str(meta)
    base = d.get("base_text") if isinstance(d.get("base_text"), str) else None
    return loads_sweep(d["file_text"], source=source, base_text=base)
