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
files only ever appear complete (written to a temporary name and renamed, under the
store's lock: two runs finishing together write them one after the other).  A different
sweep in an existing directory is an error (``--force`` replaces it: the old store is moved
aside and deleted only once the new sweep has finished; an error or an interrupt before
puts it back).  Everything that can be refused (the settings, the scenarios, the store, the
scheduler's connection) is checked before the directory is touched; an interrupted sweep
keeps its finished batches (the same command resumes it).  A local Dask cluster keeps its
scratch (worker directories) in a temporary directory of ours beside the store.

Same sweep, same bits: a scenario depends only on the sweep and its index
(:mod:`rdc.exec.sweep_spec`), so local, Dask, resumed and one-by-one ``rdc-emu run`` give
identical metrics (``wall_s`` aside).
"""

import os
import shutil
import signal
import tempfile
import threading
from contextlib import ExitStack, contextmanager

from rdc import scenario as scn
from rdc.errors import Interrupted
from rdc.exec import dask_worker
from rdc.exec.batch_build import validate_all
from rdc.exec.sweep_plot import default_figure
from rdc.exec.sweep_run import sweep_rows
from rdc.exec.sweep_spec import MAX_SCENARIOS, SweepError
from rdc.exec.sweep_store import (
    batch_path,
    batches,
    finished,
    locked,
    open_store,
    plan_store,
    sweep_from_dir,
    write_results,
)
from rdc.io.output import OLD_PREFIX, TMP_PREFIX, remove_stale, write_json
from rdc.progress import Progress
from rdc.sim.pool import cores, run_jobs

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


def _dask_client(scheduler, workers, scratch=None):
    # distributed is optional (rdc-emu[cluster]) and slow to import
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError, TypeError) as e:
            raise SweepError(
                "--scheduler",
                scheduler,
                "the address of a running Dask scheduler (tcp://HOST:PORT)",
                f"cannot connect ({e}); must be the address of a running Dask scheduler",
            ) from None
    # the workers die with this process, even killed outright (rdc.exec.dask_worker)
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        local_directory=scratch,
        preload=[dask_worker.__name__],
        env={dask_worker.PARENT_ENV: str(os.getpid())},
    )
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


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


def _run_dask(sweep, todo, on_done, client):
    """The batches ``todo`` on the connected Dask ``client``: grouped into tasks
    (:func:`dask_tasks`), a bounded number in flight, each retried up to 3 times."""
    # distributed is optional (rdc-emu[cluster]) and slow to import
    from distributed import as_completed

    threads = max(1, sum(client.nthreads().values()))
    tasks = iter(dask_tasks(todo, threads))
    running = as_completed()

    def submit_next():
        group = next(tasks, None)
        if group is not None:
            key = f"batches-{group[0][0]}-{group[-1][1]}"
            running.add(client.submit(_run_batches, sweep, group, pure=False, retries=3, key=key))

    for _ in range(TASKS_PER_THREAD * threads):
        submit_next()
    for fut in running:
        for b, rows in fut.result():
            on_done(b, rows)
        fut.release()  # the scheduler forgets the result
        submit_next()


# --------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------


def check_run(sweep, workers=None, scheduler=None, yes=False, client=None):
    """Refuse (SweepError, exit 2) the settings ``run_sweep`` cannot honour, before
    anything is started or written: too many scenarios without ``yes``, ``workers``
    outside 1..this machine's cores for a local cluster (1..1024 with a scheduler), an
    empty or ``tls://`` scheduler address, Dask not installed.

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    workers : int in 1..cores, optional
        Dask LocalCluster processes.
    scheduler : str, optional
        A Dask scheduler's address (``tcp://HOST:PORT``).
    yes : bool
        Allow more than ``MAX_SCENARIOS`` scenarios.
    client : distributed.Client, optional
        A connected Dask client (then ``workers`` and ``scheduler`` are not used).
    """
    if sweep.count > MAX_SCENARIOS and not yes:
        raise SweepError(
            "sweep",
            sweep.count,
            f"at most {MAX_SCENARIOS} scenarios without --yes",
            f"has {sweep.count} scenarios; more than {MAX_SCENARIOS} need --yes",
        )
    if scheduler is not None:
        allowed = "the address of a running Dask scheduler (tcp://HOST:PORT)"
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise SweepError("--scheduler", scheduler, allowed)
        if scheduler.strip().lower().startswith("tls://"):
            raise SweepError(
                "--scheduler",
                scheduler,
                allowed,
                "is a tls:// address, which needs TLS certificates that rdc-emu sweep does "
                "not take; give a tcp:// address, or pass a connected distributed.Client "
                "to rdc.exec.sweep.run_sweep",
            )
    if workers is not None:
        top = 1024 if scheduler else cores()
        if not (isinstance(workers, int) and not isinstance(workers, bool) and 1 <= workers):
            raise SweepError("--workers", workers, f"an integer in 1..{top}")
        if workers > top:
            raise SweepError(
                "--workers",
                workers,
                f"an integer in 1..{top}",
                f"must be an integer in 1..{top}: a local cluster runs on this machine's "
                f"{top} cores (more workers only wait for them); use --scheduler for more",
            )
    if client is None and (scheduler or workers):
        _require_distributed("--scheduler" if scheduler else "--workers", scheduler or workers)


def _where(client, scheduler, workers, processes):
    """What runs the sweep, for the start-up line."""
    if scheduler:
        return f"Dask scheduler {scheduler}"
    if workers:
        return f"a local Dask cluster of {workers} workers"
    if client is not None:
        return "a connected Dask client"
    return f"{processes or cores()} local processes"


def _stopped_note(out, done, count):
    """What an interrupted sweep leaves in ``out`` (the command line's one line)."""
    return (
        f"{out} keeps the {done} of {count} scenarios finished so far: the same command "
        "resumes the sweep"
    )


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
    started=None,
):
    """Run (or resume) ``sweep`` into ``out``; returns the results as a pyarrow Table.

    ``processes``: local worker processes (default: all cores); ``workers`` / ``scheduler``
    / ``client``: run on Dask instead (a LocalCluster of ``workers`` processes, an existing
    scheduler's address, or a connected ``distributed.Client``).  Everything that can be
    refused (``check_run``, the scenarios, the store, the scheduler's connection) is
    checked before ``out`` is touched; a store replaced with ``force`` is only deleted once
    the new sweep has finished (on an error or an interrupt before, it is put back).

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    out : str or pathlib.Path
        The sweep directory (``rdc.exec.sweep_store``).
    workers : int in 1..cores, optional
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
    started : callable, optional
        ``started(where)`` once everything has been checked and the executor is ready
        (the Dask scheduler connected), before the first scenario runs: ``where`` says
        what runs the sweep (``"4 local processes"``, ``"Dask scheduler tcp://..."``).
    """
    check_run(sweep, workers, scheduler, yes, client)
    validate_all(sweep, processes=processes)
    plan = plan_store(out, sweep, force=force)
    dest = os.path.abspath(os.fspath(out))
    parent = os.path.dirname(dest)
    os.makedirs(parent, exist_ok=True)
    remove_stale(parent)
    with ExitStack() as stack:
        dask = client is not None or bool(scheduler or workers)
        if dask and client is None:
            # the local cluster's scratch (worker directories) in a temporary of ours
            scratch = None
            if not scheduler:
                scratch = tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{os.getpid()}-", dir=parent)
                stack.callback(shutil.rmtree, scratch, ignore_errors=True)
            client, cluster = _dask_client(scheduler, workers, scratch)
            if cluster is not None:
                stack.callback(cluster.close)
            stack.callback(client.close)
        aside = stack.enter_context(_replacing(dest, parent)) if plan == "replace" else None
        open_store(out, sweep, plan="new" if aside is not None else plan)
        done = finished(out, sweep.count)
        todo = [b for b in batches(sweep.count) if b not in done]
        rows = [r for rs in done.values() for r in rs]
        try:
            if started is not None:
                started(_where(client, scheduler, workers, processes))
            with Progress(
                sweep.count, "scenario", progress, initial=len(rows), desc="sweep"
            ) as bar:

                def on_done(b, batch_rows):
                    write_json(batch_path(out, *b), batch_rows, indent=1)
                    rows.extend(batch_rows)
                    bar.update(len(batch_rows))

                if todo and dask:
                    _run_dask(sweep, todo, on_done, client)
                elif todo:
                    run_jobs(
                        _run_batch,
                        [(sweep, *b) for b in todo],
                        lambda job, r: on_done(job[1:], r),
                        processes,
                    )
            with locked(out):
                table = write_results(out, sweep, rows)
                default_figure(out, sweep, table)
        except Interrupted as e:
            if aside is None:
                e.note = _stopped_note(out, len(rows), sweep.count)
            raise
    return table


@contextmanager
def _replacing(dest, parent):
    """Move the old store ``dest`` aside for the duration; deleted when the body
    succeeds, put back (the new one removed) when it fails or is interrupted."""
    old_root = tempfile.mkdtemp(prefix=f"{OLD_PREFIX}{os.getpid()}-", dir=parent)
    aside = os.path.join(old_root, "old")
    with _signals_held():
        os.rename(dest, aside)
    try:
        yield aside
    except BaseException:
        with _signals_held():  # a second Ctrl-C must not leave the old store aside
            shutil.rmtree(dest, ignore_errors=True)
            os.rename(aside, dest)
        shutil.rmtree(old_root, ignore_errors=True)
        raise
    shutil.rmtree(old_root, ignore_errors=True)


@contextmanager
def _signals_held():
    """SIGINT and SIGTERM held back for the duration (main thread; delivered after)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    main = threading.current_thread() is threading.main_thread()
    if main:
        signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        if main:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, sigs)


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
