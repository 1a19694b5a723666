"""``rdc-emu sweep``: run every scenario of a sweep file, resumably, on all cores or Dask.

The output directory is a resumable store::

    DIR/sweep.json          the resolved sweep (axes, values, count, version, fingerprint)
    DIR/batches/*.json      one file per finished batch of scenarios (atomic)
    DIR/results.csv         one row per scenario, written when every batch is done
    DIR/results.parquet     the same table (pyarrow)
    DIR/sweep.png           the default figure

Batches are fixed by the scenario count alone (not by the number of workers), so a
sweep killed at any point (Ctrl-C, SIGKILL, a lost Dask worker) and run again skips the
batches on disk and completes the rest: no index is lost or duplicated, and the results
files only ever appear complete (written to a temporary name and renamed).  A different
sweep in an existing directory is an error (``--force`` replaces it).

Same sweep, same bits: a scenario depends only on the sweep and its index
(:mod:`rdc.exec.sweep_spec`), so local, Dask, resumed and one-by-one ``rdc-emu run`` give
identical metrics (``wall_s`` aside).
"""

import csv
import json
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

from rdc import __version__
from rdc import scenario as scn
from rdc.exec.pool import run_jobs
from rdc.exec.sweep_spec import MAX_SCENARIOS, SweepError, loads_sweep

MARKER = ".rdc-emu-sweep"
INSTALL_CLUSTER = "pip install 'rdc-emu[cluster]' (dask[distributed])"


def batch_size(count):
    """Scenarios per batch: about 64 batches, 1..256 scenarios each (a function of the
    count alone, so that a resumed run finds the same batches)."""
    return max(1, min(256, math.ceil(count / 64)))


def batches(count):
    """``[(start, stop), ...]`` covering ``range(count)``."""
    b = batch_size(count)
    return [(s, min(count, s + b)) for s in range(0, count, b)]


def _batch_path(out, start, stop):
    return Path(out) / "batches" / f"{start:09d}-{stop:09d}.json"


def _write_atomic(path, write):
    """Write ``path`` through a temporary file in the same directory and rename it."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _write_json(path, obj):
    _write_atomic(path, lambda f: (json.dump(obj, f, indent=1, allow_nan=False), f.write("\n")))


def code_hash():
    """The hash of the project's sources (``firmware_model._jit_cache.source_hash``): the
    batches of a sweep resume only under the code that computed them."""
    from firmware_model._jit_cache import source_hash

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
    """Create ``out`` for ``sweep`` or check that it holds this same sweep (resume)."""
    from rdc.io.output import check_out_dir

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
    _write_json(meta, _describe(sweep))
    return True


def finished(out, count):
    """The batches of ``range(count)`` already on disk (readable, complete)."""
    done = {}
    for start, stop in batches(count):
        p = _batch_path(out, start, stop)
        if p.exists():
            try:
                rows = json.loads(p.read_text())
            except (OSError, ValueError):
                continue  # never happens with atomic writes; recomputed if it does
            if [r["index"] for r in rows] == list(range(start, stop)):
                done[(start, stop)] = rows
    return done


# --------------------------------------------------------------------------------------
# Executors: each runs batches and calls ``on_done((start, stop), rows)`` as they finish
# --------------------------------------------------------------------------------------


def _run_batch(sweep, start, stop):
    from rdc.exec.sweep_run import sweep_rows

    return sweep_rows(sweep, range(start, stop))


def _require_distributed(flag, value):
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise SweepError(
            flag,
            value,
            f"installed dask: {INSTALL_CLUSTER}",
            f"needs dask[distributed], which is not installed: {INSTALL_CLUSTER}",
        ) from None


def _dask_client(scheduler, workers):
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as e:
            raise SweepError(
                "--scheduler",
                scheduler,
                "the address of a running Dask scheduler (tcp://HOST:PORT)",
                f"cannot connect ({e}); must be the address of a running Dask scheduler",
            ) from None
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    return Client(cluster), cluster


def _run_dask(sweep, todo, on_done, scheduler=None, workers=None, client=None):
    from distributed import as_completed

    own = client is None
    cluster = None
    if own:
        client, cluster = _dask_client(scheduler, workers)
    try:
        futs = {
            client.submit(_run_batch, sweep, s, e, pure=False, retries=3, key=f"batch-{s}-{e}"): (
                s,
                e,
            )
            for s, e in todo
        }
        for fut in as_completed(futs):
            on_done(futs[fut], fut.result())
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------


def columns(sweep):
    """The results table's columns, in order."""
    from rdc.exec.sweep_run import selected_columns

    axes = [a.key for a in sweep.axes]
    seed = [] if "run.seed" in axes else ["run.seed"]
    return ["index", *axes, *seed, *selected_columns(sweep.metrics), "wall_s"]


def write_results(out, sweep, rows):
    """``results.csv`` and ``results.parquet`` (atomic), rows sorted by index."""
    from rdc.exec.sweep_run import csv_cell

    cols = columns(sweep)
    rows = sorted(rows, key=lambda r: r["index"])

    def write_csv(f):
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([csv_cell(r.get(c)) for c in cols])

    _write_atomic(Path(out) / "results.csv", write_csv)
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist([{c: r.get(c) for c in cols} for r in rows])
    tmp = Path(out) / ".results.parquet.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, Path(out) / "results.parquet")
    return table


def read_results(out):
    """The results table of a finished sweep directory (a pyarrow Table)."""
    import pyarrow.parquet as pq

    p = Path(out) / "results.parquet"
    if not p.exists():
        raise SweepError(
            "DIR", str(out), "a finished sweep directory (results.parquet)", "holds no results"
        )
    return pq.read_table(p)


def sweep_from_dir(out):
    """Rebuild the Sweep of a sweep directory from its sweep.json."""
    meta = Path(out) / "sweep.json"
    try:
        d = json.loads(meta.read_text())
    except (OSError, ValueError):
        raise SweepError(
            "DIR", str(out), "a sweep directory (with sweep.json)", "holds no sweep.json"
        ) from None
    return loads_sweep(d["file_text"], source=d["source"], base_text=d["base_text"])


# --------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------


class _Progress:
    """A progress bar on a terminal (tqdm), a line per batch otherwise."""

    def __init__(self, total, initial, stream):
        self.total, self.done, self.stream = total, initial, stream
        self.t0 = time.perf_counter()
        self.bar = None
        if stream is not None and stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="scenario", file=stream)

    def update(self, n, label):
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.stream is not None:
            el = time.perf_counter() - self.t0
            self.stream.write(f"sweep: {label} done, {self.done}/{self.total} ({el:.1f} s)\n")
            self.stream.flush()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def run_sweep(
    sweep,
    out,
    workers=None,
    scheduler=None,
    yes=False,
    force=False,
    progress=None,
    client=None,
    processes=None,
):
    """Run (or resume) ``sweep`` into ``out``; returns the results as a pyarrow Table.

    ``processes``: local worker processes (default: all cores); ``workers`` / ``scheduler``
    / ``client``: run on Dask instead (a LocalCluster of ``workers`` processes, an existing
    scheduler's address, or a connected ``distributed.Client``).
    """
    if sweep.count > MAX_SCENARIOS and not yes:
        raise SweepError(
            "sweep",
            sweep.count,
            f"at most {MAX_SCENARIOS} scenarios without --yes",
            f"has {sweep.count} scenarios; more than {MAX_SCENARIOS} need --yes",
        )
    if workers is not None and not (isinstance(workers, int) and 1 <= workers <= 1024):
        raise SweepError("--workers", workers, "an integer in 1..1024")
    if client is None and (scheduler or workers):
        _require_distributed("--scheduler" if scheduler else "--workers", scheduler or workers)
    from rdc.exec.sweep_spec import validate_all

    validate_all(sweep)
    open_store(out, sweep, force=force)
    done = finished(out, sweep.count)
    todo = [b for b in batches(sweep.count) if b not in done]
    rows = [r for rs in done.values() for r in rs]
    bar = _Progress(sweep.count, len(rows), progress)

    def on_done(b, batch_rows):
        _write_json(_batch_path(out, *b), batch_rows)
        rows.extend(batch_rows)
        bar.update(len(batch_rows), f"scenarios {b[0]}..{b[1] - 1}")

    try:
        if todo:
            if client is not None or scheduler or workers:
                _run_dask(sweep, todo, on_done, scheduler, workers, client)
            else:
                run_jobs(
                    _run_batch,
                    [(sweep, *b) for b in todo],
                    lambda job, r: on_done(job[1:], r),
                    processes,
                )
    finally:
        bar.close()
    table = write_results(out, sweep, rows)
    try:
        from rdc.exec.sweep_plot import default_figure

        default_figure(out, sweep, table)
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        pass
    return table


def print_scenario(out, index):
    """The complete scenario TOML of row ``index`` of a sweep directory."""
    sweep = sweep_from_dir(out)
    if not (isinstance(index, int) and 0 <= index < sweep.count):
        raise SweepError("--scenario", index, f"a scenario index in 0..{sweep.count - 1}")
    return scenario_toml(sweep.scenario(index))


def scenario_toml(sc):
    """A resolved scenario as a complete TOML file (loading it gives ``sc`` back)."""
    return scn.dumps(sc, header="rdc-emu scenario (complete: every key resolved)")
