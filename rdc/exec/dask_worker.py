"""The preload of a local Dask cluster's workers (``rdc.exec.sweep``): each worker dies
with the process that started the cluster, even when that process is killed outright.

``distributed`` already ends an orphaned worker from a thread that waits on a pipe to
its parent, but that thread needs the interpreter: a worker busy in a compiled loop that
holds it, or stuck, would outlive the sweep.  Here the kernel does it (Linux's
``PR_SET_PDEATHSIG``, as ``rdc.sim.pool`` does for the process pool and ``rdc.sil.child``
for the firmware's child): SIGKILL when the parent's thread that started the worker ends.
A worker whose parent died before the setting took effect exits at once.

The parent's pid travels in the worker's environment (:data:`PARENT_ENV`, set by the
cluster's nannies).
"""

import ctypes
import os
import signal
import sys

#: The environment variable holding the pid of the process the worker must die with.
PARENT_ENV = "RDC_DASK_PARENT_PID"
PR_SET_PDEATHSIG = 1  # <sys/prctl.h>
PR_GET_PDEATHSIG = 2


def die_with_parent(parent):
    """Have the kernel kill this process (SIGKILL) when its parent dies; exit now if the
    parent ``parent`` is already gone.

    Parameters
    ----------
    parent : int
        The pid the process must die with (its parent's).
    """
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def death_signal():
    """The signal this process gets when its parent dies (0: none; Linux only).

    Returns
    -------
    int
    """
    sig = ctypes.c_int(0)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(PR_GET_PDEATHSIG, ctypes.byref(sig))
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    return sig.value


def dask_setup(worker):
    """Dask's preload hook, run in each worker process as it starts.

    Parameters
    ----------
    worker : distributed.Worker
        The starting worker (not used).
    """
    parent = os.environ.get(PARENT_ENV)
    if parent and parent.isdigit():
        die_with_parent(int(parent))
