"""Run independent jobs on this machine's cores: a process pool, results as they finish.

Forked workers where the platform has fork (they start at once with the parent's loaded
and compiled functions, and a caller's script needs no ``if __name__ == "__main__"``
guard); spawned otherwise.  A fresh pool per call: its workers run the code and module
state of the moment of the call (a pool kept between calls ran what had been patched or
reloaded since, and saved only ~25 ms a call).  On an error or an interrupt the workers
are terminated at once, so nothing of the call runs on after it.

The workers die with their parent, even when it is killed outright (SIGKILL: Linux's
``PR_SET_PDEATHSIG``, as ``rdc.sil.child`` does for the firmware's child), and they leave
signals to it: SIGINT (Ctrl-C reaches the whole process group) is ignored in a worker and
SIGTERM kills it at once, so an interrupted command prints its one line and no worker's
traceback.
"""

import ctypes
import multiprocessing as mp
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

PR_SET_PDEATHSIG = 1  # <sys/prctl.h>


def cores():
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _init_worker(parent):
    """A worker's set-up: killed by the kernel when the parent dies, signals as the
    module docstring says."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _terminate(pool):
    """Stop ``pool`` now: cancel what is queued and kill the workers (running jobs too)."""
    procs = list(getattr(pool, "_processes", {}).values())  # the executor's own table
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(5)


def run_jobs(fn, jobs, on_done, processes=None):
    """Call ``fn(*job)`` for every job; ``on_done(job, result)`` in the calling process as
    each finishes (any order).  Inline when one process (or one job) is enough.

    Parameters
    ----------
    fn : callable
        A picklable function.
    jobs : list of tuple
        The arguments of each call.
    on_done : callable
        ``on_done(job, result)``.
    processes : int, optional
        Worker processes (default: one per core).
    """
    jobs = list(jobs)
    n = min(processes or cores(), len(jobs))
    if n <= 1:
        for job in jobs:
            on_done(job, fn(*job))
        return
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    pool = ProcessPoolExecutor(
        max_workers=n, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
    )
    try:
        pending = {pool.submit(fn, *job): job for job in jobs}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                on_done(pending.pop(fut), fut.result())
    except BaseException:
        _terminate(pool)
        raise
    pool.shutdown(wait=True)
