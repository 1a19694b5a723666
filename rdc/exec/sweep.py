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

from rdc import scenario as scn
from rdc.exec.batch_build import validate_all
from rdc.exec.sweep_plot import default_figure
from rdc.exec.sweep_run import sweep_rows
from rdc.exec.sweep_spec import MAX_SCENARIOS, SweepError
from rdc.exec.sweep_store import (
    batch_path,
    batches,
    finished,
    open_store,
    sweep_from_dir,
    write_results,
)
from rdc.io.output import write_json
from rdc.progress import Progress
from rdc.sim.pool import run_jobs

INSTALL_CLUSTER = "pip install 'rdc-emu[cluster]' (dask[distributed])"


# --------------------------------------------------------------------------------------
# Executors: each runs batches and calls ``on_done((start, stop), rows)`` as they finish
# --------------------------------------------------------------------------------------


def _run_batch(sweep, start, stop):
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
    # distributed is optional (rdc-emu[cluster]) and slow to import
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


#: Scenarios per Dask task at most (whole store batches; fewer when the sweep is small, so
#: that every worker gets several tasks).
TASK_SCENARIOS = 1024
#: Dask tasks in flight per worker thread (submission is bounded: a sweep of any size
#: holds at most this many futures and their results in the scheduler).
TASKS_PER_THREAD = 2


def _run_batches(sweep, group):
    """One Dask task: the rows of several store batches, ``[((start, stop), rows), ...]``."""
    return [((s, e), _run_batch(sweep, s, e)) for s, e in group]


def dask_tasks(todo, threads):
    """The store batches ``todo`` grouped into Dask tasks: consecutive batches up to
    ``TASK_SCENARIOS`` scenarios a task, and at least four tasks per worker thread when
    the sweep is small.

    Parameters
    ----------
    todo : list of (int, int)
        The batches to run, ``(start, stop)``.
    threads : int >= 1
        Worker threads of the cluster.
    """
    total = sum(e - s for s, e in todo)
    cap = max(1, min(TASK_SCENARIOS, -(-total // (4 * max(1, threads)))))
    groups, cur, n = [], [], 0
    for s, e in todo:
        if cur and n + (e - s) > cap:
            groups.append(cur)
            cur, n = [], 0
        cur.append((s, e))
        n += e - s
    if cur:
        groups.append(cur)
    return groups


def _run_dask(sweep, todo, on_done, scheduler=None, workers=None, client=None):
    # distributed is optional (rdc-emu[cluster]) and slow to import
    from distributed import as_completed

    own = client is None
    cluster = None
    if own:
        client, cluster = _dask_client(scheduler, workers)
    try:
        threads = max(1, sum(client.nthreads().values()))
        tasks = iter(dask_tasks(todo, threads))
        running = as_completed()

        def submit_next():
            group = next(tasks, None)
            if group is not None:
                key = f"batches-{group[0][0]}-{group[-1][1]}"
                running.add(
                    client.submit(_run_batches, sweep, group, pure=False, retries=3, key=key)
                )

        for _ in range(TASKS_PER_THREAD * threads):
            submit_next()
        for fut in running:
            for b, rows in fut.result():
                on_done(b, rows)
            fut.release()  # the scheduler forgets the result
            submit_next()
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


# --------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------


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

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    out : str or pathlib.Path
        The sweep directory (``rdc.exec.sweep_store``).
    workers : int in 1..1024, optional
        Dask LocalCluster processes.
    scheduler : str, optional
        A Dask scheduler's address.
    yes : bool
        Allow more than ``MAX_SCENARIOS`` scenarios.
    force : bool
        Replace a directory holding another sweep.
    progress : file or None
        Where the progress bar goes (``rdc.progress``).
    client : distributed.Client, optional
        A connected Dask client.
    processes : int >= 1, optional
        Local worker processes (default: all cores).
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
    validate_all(sweep)
    open_store(out, sweep, force=force)
    done = finished(out, sweep.count)
    todo = [b for b in batches(sweep.count) if b not in done]
    rows = [r for rs in done.values() for r in rs]
    bar = Progress(sweep.count, "scenario", progress, initial=len(rows), desc="sweep")

    def on_done(b, batch_rows):
        write_json(batch_path(out, *b), batch_rows, indent=1)
        rows.extend(batch_rows)
        bar.update(len(batch_rows))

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
    default_figure(out, sweep, table)
    return table


def print_scenario(out, index):
    """The complete scenario TOML of row ``index`` of a sweep directory.

    Parameters
    ----------
    out : str or pathlib.Path
        A sweep directory.
    index : int >= 0
        The row.
    """
    sweep = sweep_from_dir(out)
    if not (isinstance(index, int) and 0 <= index < sweep.count):
        raise SweepError("--scenario", index, f"a scenario index in 0..{sweep.count - 1}")
    return scenario_toml(sweep.scenario(index))


def scenario_toml(sc):
    """A resolved scenario as a complete TOML file (loading it gives ``sc`` back).

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    """
    return scn.dumps(sc, header="rdc-emu scenario (complete: every key resolved)")
