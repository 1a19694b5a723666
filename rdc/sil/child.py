"""Run the user's firmware in a child process, so that its crash is not ours.

``run_isolated(work, timeout_s, where)`` forks; the child runs ``work(counter)`` and
sends its (small, picklable) result back through a pipe; bulk results travel in memory
the caller allocated with ``shared_zeros`` (anonymous shared mappings survive the fork).
``counter`` (int64[2], shared) is where the child publishes what it is doing: the ISR
index it is in (``kernel.INDEX``, written before every call) and the phase
(``kernel.PHASE``).  The parent polls it every ``POLL_S``:

* the child killed by a signal (segfault, abort, ...) or exiting without a result:
  ``FirmwareCrash`` naming the signal and ``where(index, phase)`` (the ISR);
* the counter unchanged for ``timeout_s`` (an ISR that does not return, e.g. an
  infinite loop): the child is killed (SIGKILL) and ``FirmwareCrash`` says so;
* a ``ScenarioError`` raised in the child (a missing symbol, a wrong ABI version) is
  raised again in the parent (exit 2); any other exception as a RuntimeError carrying
  the child's traceback.

The CLI turns ``FirmwareCrash`` into exit code 3; nothing is written, because the
output directory is only created after the run succeeded.  Interrupted (Ctrl-C,
SIGTERM) the parent kills the child before it re-raises.  Fork, not spawn: the child
inherits the compiled loop and the scenario's arrays, so it starts in milliseconds.
"""

import ctypes
import faulthandler
import mmap
import os
import pickle
import select
import signal
import sys
import time
import traceback

import numpy as np

from rdc.scenario import ScenarioError
from rdc.sil import FirmwareCrash
from rdc.sil.kernel import INDEX, PHASE, PHASE_DONE

__all__ = ["FirmwareCrash", "run_isolated", "shared_zeros"]

POLL_S = 0.02
PR_SET_PDEATHSIG = 1  # <sys/prctl.h>


def shared_zeros(shape, dtype):
    """A zeroed array in an anonymous shared mapping: what a forked child writes into it
    the parent sees.

    Parameters
    ----------
    shape : int or tuple of int
        The array's shape.
    dtype : numpy.dtype
        Its dtype.
    """
    dtype = np.dtype(dtype)
    count = int(np.prod(shape, dtype=np.int64))
    size = max(1, count * dtype.itemsize)
    buf = mmap.mmap(-1, size)
    return np.frombuffer(buf, dtype, count).reshape(shape)


def _die_with_parent():
    """Linux: the kernel kills the child when the parent dies (even by SIGKILL)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass


def _child(work, counter, w, parent):
    try:
        os.setpgid(0, 0)  # its own process group: whatever the firmware forks dies with it
        _die_with_parent()
        if os.getppid() != parent:  # the parent died before prctl took effect
            os._exit(1)
        faulthandler.disable()  # the parent reports a crash; no Python dump of the child
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        res = ("ok", work(counter))
    except ScenarioError as e:
        res = ("scenario", (e.key, e.value, e.allowed, e.reason))
    except BaseException:  # noqa: BLE001 - everything goes back to the parent
        res = ("error", traceback.format_exc())
    try:
        data = pickle.dumps(res)
        view = memoryview(data)
        while view:
            view = view[os.write(w, view) :]
    finally:
        os._exit(0)


def _kill_group(pid):
    """SIGKILL to the child's process group (the child and anything its firmware forked)."""
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _kill(pid):
    _kill_group(pid)
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    os.waitpid(pid, 0)


def _drain(r, data):
    """Read what is left in the pipe without blocking (a process the firmware forked may
    hold its write end open, so end of file may never come)."""
    os.set_blocking(r, False)
    while True:
        try:
            chunk = os.read(r, 1 << 16)
        except BlockingIOError:
            return
        if not chunk:
            return
        data += chunk


def run_isolated(work, timeout_s, where):
    """``work(counter)`` in a forked child; its result (see the module docstring).

    Parameters
    ----------
    work : callable
        ``work(counter)``, run in the child.
    timeout_s : float > 0
        Longest time one ISR may take [s].
    where : str
        What runs, for the messages.
    """
    counter = shared_zeros(2, np.int64)
    counter[INDEX] = -1
    r, w = os.pipe()
    parent = os.getpid()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - runs in the child, which ends with os._exit
        os.close(r)
        _child(work, counter, w, parent)
    try:
        os.setpgid(pid, pid)  # also here: no race with the child's own call
    except OSError:
        pass
    os.close(w)
    data = bytearray()
    status = None
    try:
        seen = (int(counter[INDEX]), int(counter[PHASE]))
        t_seen = time.monotonic()
        while True:
            ready, _, _ = select.select([r], [], [], POLL_S)
            if ready:
                chunk = os.read(r, 1 << 16)
                if chunk:
                    data += chunk
                    continue
                _, status = os.waitpid(pid, 0)  # end of file: the child has exited
                _kill_group(pid)
                break
            done, st = os.waitpid(pid, os.WNOHANG)
            if done == pid:  # exited, but something it forked keeps the pipe open
                status = st
                _drain(r, data)
                _kill_group(pid)
                break
            now = (int(counter[INDEX]), int(counter[PHASE]))
            if now != seen:
                seen, t_seen = now, time.monotonic()
            elif now[1] != PHASE_DONE and time.monotonic() - t_seen > timeout_s:
                _kill(pid)
                pid = None
                raise FirmwareCrash(
                    f"the firmware did not return within {timeout_s:g} s in "
                    f"{where(*now)} (an infinite loop?); the child process was killed"
                )
    except BaseException:
        if pid is not None and status is None:
            _kill(pid)
        raise
    finally:
        os.close(r)
    index, phase = int(counter[INDEX]), int(counter[PHASE])
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = f"signal {sig}"
        raise FirmwareCrash(f"the firmware crashed ({name}) in {where(index, phase)}")
    if not data:
        code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else status
        raise FirmwareCrash(
            f"the firmware ended the process (exit status {code}) in {where(index, phase)}"
        )
    kind, payload = pickle.loads(bytes(data))
    if kind == "scenario":
        raise ScenarioError(*payload)
    if kind == "error":
        raise RuntimeError(f"the firmware's child process failed:\n{payload}")
    return payload
