"""Output directories, one rule for every command (``run``, ``bode``, ``tune``, ``paper``,
``vectors``): **the whole output set is replaced atomically**.

After a successful command, ``DIR`` (``--out``) holds exactly the files of this run and
nothing of an earlier one.  Only output sets nested in ``DIR`` (another command's, such as
the default ``out/bode`` inside ``out``) are kept: they are not part of ``DIR``'s set.

The command writes everything into a temporary directory beside
``DIR`` (same filesystem), then swaps it in: the old ``DIR`` is renamed aside, the new one
renamed to ``DIR``, the old one deleted; on any failure the old ``DIR`` is put back.  A crash
therefore never leaves a half-written or mixed set.

Every output directory carries a marker file ``.rdc-emu`` (the command's name).  So that a
user's own directory is never deleted, an existing non-empty ``DIR`` without the marker is
refused with exit 2 unless ``--force`` is given.  Refused as well, whatever ``--force``: an
empty ``--out`` (it would mean the current directory), the current directory, ``/``, the home
directory or any directory containing one of them, and an existing path that is not a
directory.

Temporaries are named ``.rdc-tmp-<pid>-*`` (new set) and ``.rdc-old-<pid>-*`` (old set during
the swap).  SIGINT and SIGTERM raise :class:`Interrupted` (``signals_raise``), so the same
cleanup runs as for any error; a process killed outright (SIGKILL) leaves its temporary behind,
and the next command writing beside it removes it (``remove_stale``: our prefixes, and the
process named in it no longer exists or the directory is older than ``STALE_AGE_S``).
"""

import json
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from rdc.errors import Interrupted, ScenarioError

MARKER = ".rdc-emu"
TMP_PREFIX = ".rdc-tmp-"
OLD_PREFIX = ".rdc-old-"
STALE_AGE_S = 24 * 3600
_STALE_RE = re.compile(r"^\.rdc-(?:tmp|old)-(\d+)-")


@contextmanager
def signals_raise():
    """Turn SIGINT and SIGTERM into :class:`Interrupted` for the duration.

    Only the first signal raises; later ones are ignored, so the cleanup that the exception
    triggers (removing a temporary output directory) is not itself interrupted.  The
    interrupt wins wherever it lands: when it raised inside code whose own cleanup then
    failed with another exception (``zipfile`` refuses to close an archive whose member
    was being written: a ValueError), that exception is replaced by the
    :class:`Interrupted`, so the command still exits ``128 + signum`` with one line; when it
    raised inside a finalizer, where Python ignores exceptions (``Exception ignored in``),
    the signal is delivered again, to raise where the command runs.  A child forked in the
    meantime (a pool worker before its own set-up) dies of the signal instead.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired = []
    owner = os.getpid()

    def handler(signum, frame):
        if os.getpid() != owner:
            # a child forked from here (a pool worker) before its own signal set-up: it
            # dies of the signal, as it would have without us (no traceback of a child)
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        if frame is not None and frame.f_code is unraisable.__code__:
            redeliver(signum)  # delivered again from the hook but handled in it: later
            return
        if fired:
            return
        fired.append(signum)
        raise Interrupted(signum)

    previous_hook = sys.unraisablehook
    in_hook = []

    def redeliver(signum):
        def later():
            while in_hook:
                time.sleep(0.001)
            os.kill(owner, signum)

        threading.Thread(target=later, name="rdc-emu signal", daemon=True).start()

    def unraisable(u):
        # the signal raised inside a finalizer or a __del__ (a closing pipe of a process
        # pool), where Python ignores exceptions: sent again once the hook has returned,
        # to be handled at the main thread's next check (inside another finalizer: again)
        if isinstance(u.exc_value, Interrupted) and os.getpid() == owner:
            in_hook.append(1)
            try:
                fired.clear()
                redeliver(u.exc_value.signum)
            finally:
                in_hook.clear()
            return
        previous_hook(u)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    sys.unraisablehook = unraisable
    try:
        yield
    except Interrupted:
        raise
    except BaseException as e:
        if fired:  # the signal's Interrupted was masked by a failing cleanup
            raise Interrupted(fired[0]) from e
        raise
    finally:
        sys.unraisablehook = previous_hook
        for s, h in old.items():
            signal.signal(s, h)


def _refuse(out_dir, allowed):
    raise ScenarioError("--out", out_dir, allowed)


def _contains(outer, inner):
    """True if path ``inner`` is ``outer`` or inside it (both real paths)."""
    return inner == outer or inner.startswith(outer.rstrip(os.sep) + os.sep)


def _is_set(names):
    return MARKER in names


def nested_sets(path):
    """Subdirectories of ``path`` that are output sets of their own (``out/bode`` inside
    ``out``, the default places): kept when ``path`` is replaced.

    Parameters
    ----------
    path : str
        An existing directory.
    """
    found = []
    for name in sorted(os.listdir(path)):
        sub = os.path.join(path, name)
        if os.path.islink(sub) or not os.path.isdir(sub):
            continue
        try:
            if _is_set(set(os.listdir(sub))):
                found.append(name)
        except OSError:
            continue
    return found


def is_ours(path):
    """True if directory ``path`` is empty or an rdc-emu output set (module docstring),
    apart from the output sets nested in it.

    Parameters
    ----------
    path : str
        An existing directory.
    """
    names = set(os.listdir(path)) - set(nested_sets(path))
    return not names or _is_set(names)


def check_out_dir(out_dir, force=False):
    """Raise ScenarioError (exit 2) before any work if ``out_dir`` may not be replaced by an
    output set (module docstring: the rule).

    Parameters
    ----------
    out_dir : str or os.PathLike
        The ``--out`` directory.
    force : bool
        Replace a non-empty directory without the marker.
    """
    if not isinstance(out_dir, str | os.PathLike) or not os.fspath(out_dir).strip():
        _refuse(out_dir, "a directory path (an empty --out would mean the current directory)")
    if os.path.islink(os.fspath(out_dir).rstrip(os.sep) or os.fspath(out_dir)):
        # the swap renames the path itself: a link would be replaced, its target kept stale
        _refuse(out_dir, "a directory, not a symbolic link (give the directory it points to)")
    p = os.path.realpath(out_dir)
    protected = {os.path.realpath(os.getcwd()): "the current directory"}
    protected[os.path.realpath(os.path.expanduser("~"))] = "the home directory"
    for q, what in protected.items():
        if _contains(p, q):
            _refuse(out_dir, f"a directory that is not {what} and does not contain it")
    if os.path.dirname(p) == p:
        _refuse(out_dir, "a directory other than the filesystem root")
    if os.path.lexists(p) and not os.path.isdir(p):
        _refuse(out_dir, "a directory (this path exists and is not one)")
    parent = os.path.dirname(p)
    while parent and not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if parent and not os.path.isdir(parent):
        _refuse(out_dir, f"a path whose parent {parent} is a directory")
    if parent and not os.access(parent, os.W_OK):
        _refuse(out_dir, f"a writable location ({parent} is not)")
    if os.path.isdir(p) and not force and not is_ours(p):
        _refuse(
            out_dir,
            f"an empty or new directory, or one written by rdc-emu (marker file {MARKER}); "
            "this one holds other files, which would be deleted: pass --force to replace it",
        )


def umask():
    """This process's umask (the mode bits new files do not get)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(parent):
    """Remove temporaries of killed rdc-emu processes in ``parent`` (module docstring).

    Parameters
    ----------
    parent : str
        The directory the temporaries lie in.
    """
    try:
        names = os.listdir(parent)
    except OSError:
        return
    now = time.time()
    for name in names:
        m = _STALE_RE.match(name)
        if not m:
            continue
        path = os.path.join(parent, name)
        try:
            if not os.path.isdir(path) or os.path.islink(path):
                continue
            old = now - os.lstat(path).st_mtime > STALE_AGE_S
        except OSError:
            continue
        dead = int(m.group(1)) != os.getpid() and not _pid_alive(int(m.group(1)))
        if dead or old:
            shutil.rmtree(path, ignore_errors=True)


@contextmanager
def output_dir(out_dir, command, force=False, keep_nested=True):
    """Yield a temporary directory beside ``out_dir`` to write the output set into; on
    success it replaces ``out_dir`` as a whole (module docstring), else it is removed and
    ``out_dir`` is left as it was.  ``keep_nested=False``: the output sets nested in the old
    ``out_dir`` go with it (a batch of runs, whose subdirectories are its own).

    Parameters
    ----------
    out_dir : str or os.PathLike
        The ``--out`` directory.
    command : str
        The marker's text (the command's name).
    force : bool
        As ``check_out_dir``.
    keep_nested : bool
        Keep the output sets nested in the old ``out_dir``.
    """
    check_out_dir(out_dir, force)
    dest = os.path.abspath(os.fspath(out_dir))
    parent = os.path.dirname(dest)
    os.makedirs(parent, exist_ok=True)
    remove_stale(parent)
    tmp = tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{os.getpid()}-", dir=parent)
    try:
        yield tmp
        with open(os.path.join(tmp, MARKER), "w") as f:
            f.write(f"{command}\n")
        os.chmod(tmp, 0o777 & ~umask())  # mkdtemp makes it 0700; a normal directory's mode
        _swap_in(tmp, dest, parent, keep_nested)
    finally:
        if os.path.lexists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)


# The marker text of a batch of runs (rdc.exec.batch): its subdirectories are its own runs, so a
# later set in its place keeps none of them.
BATCH_MARKER = "run-batch"


def _marker(path):
    try:
        with open(os.path.join(path, MARKER)) as f:
            return f.read().strip()
    except OSError:
        return None


def refuse_inputs_inside(out_dir, paths):
    """Exit 2 if an input file (scenario, overlay, capture) lies inside ``out_dir``: the
    output set replaces ``out_dir`` whole and would delete it.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The ``--out`` directory.
    paths : iterable of str or None
        The input files (None entries ignored).
    """
    d = os.path.realpath(os.fspath(out_dir)).rstrip(os.sep) + os.sep
    for p in paths:
        if p and os.path.realpath(os.fspath(p)).startswith(d):
            _refuse(
                out_dir,
                f"a directory that does not hold the input {p} (the output replaces the "
                "directory whole and would delete it)",
            )


def _swap_in(tmp, dest, parent, keep_nested=True):
    """Rename ``tmp`` to ``dest``, replacing an existing ``dest`` whole (but for the output
    sets nested in it, moved across); SIGINT/SIGTERM are held back for the renames so the
    old set is never left aside."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    masked = threading.current_thread() is threading.main_thread()
    if masked:
        signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    old_root = None
    moved = []
    try:
        if os.path.lexists(dest):
            try:
                keep = keep_nested and _marker(dest) != BATCH_MARKER
                for name in nested_sets(dest) if keep else ():
                    if not os.path.lexists(os.path.join(tmp, name)):
                        os.rename(os.path.join(dest, name), os.path.join(tmp, name))
                        moved.append(name)
                old_root = tempfile.mkdtemp(prefix=f"{OLD_PREFIX}{os.getpid()}-", dir=parent)
                aside = os.path.join(old_root, "old")
                os.rename(dest, aside)
            except BaseException:
                for name in moved:
                    os.rename(os.path.join(tmp, name), os.path.join(dest, name))
                raise
            try:
                os.rename(tmp, dest)
            except BaseException:
                os.rename(aside, dest)
                for name in moved:
                    os.rename(os.path.join(tmp, name), os.path.join(dest, name))
                raise
        else:
            os.rename(tmp, dest)
    finally:
        if masked:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, sigs)
        if old_root is not None:
            shutil.rmtree(old_root, ignore_errors=True)


def _default(o):
    # numpy values exist only once numpy is loaded: looked up, not imported, so that
    # importing this module (every command's start-up) does not load numpy
    np = sys.modules.get("numpy")
    if np is None:
        raise TypeError(f"not JSON serialisable: {type(o).__name__}")
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_atomic(path, write):
    """Write ``path`` through a temporary file in the same directory and rename it: the
    file only ever appears complete.

    Parameters
    ----------
    path : str or pathlib.Path
    write : callable
        ``write(f)`` writes the contents to the text file ``f``.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~umask())  # as open() would create it (mkstemp's is 0600)
        with os.fdopen(fd, "w", newline="") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path, obj, indent=2):
    """Write ``obj`` as JSON (atomic, ``write_atomic``); numpy scalars and arrays as
    numbers and lists; a non-finite float is an error (``rdc.fmt.finite_or_none`` first).

    Parameters
    ----------
    path : str or pathlib.Path
    obj : dict or list
    indent : int >= 0
        Spaces an indentation level.
    """

    def write(f):
        json.dump(obj, f, indent=indent, default=_default, allow_nan=False)
        f.write("\n")

    write_atomic(path, write)


# Single output files (``rdc-emu export --out FILE``): each written to a temporary beside
# it and renamed; an existing FILE is refused unless --force.


def check_out_file(path, force=False):
    """Raise ScenarioError (exit 2) before any work if ``path`` may not be written as a
    single output file: an existing file needs ``force``; a directory, a symbolic link or
    a missing or unwritable parent directory are refused.

    Parameters
    ----------
    path : pathlib.Path
        The output file.
    force : bool
        Replace an existing file.
    """
    p = os.fspath(path) if isinstance(path, str | os.PathLike) else None
    if not p or not p.strip():
        _refuse(path, "a file path")
    if os.path.islink(p):
        _refuse(p, "a file, not a symbolic link (the rename would replace the link)")
    if os.path.isdir(p):
        _refuse(p, "a file (this path is a directory)")
    if os.path.lexists(p) and not force:
        _refuse(p, "a file that does not exist yet; pass --force to replace it")
    parent = os.path.dirname(os.path.abspath(p))
    if not os.path.isdir(parent):
        _refuse(p, f"a file in an existing directory ({parent} is not one)")
    if not os.access(parent, os.W_OK):
        _refuse(p, f"a file in a writable directory ({parent} is not)")


@contextmanager
def output_files(paths, force=False):
    """Yield one temporary path beside each of ``paths`` to write; on success each is
    renamed onto its path (with SIGINT/SIGTERM held back for the renames), on any failure
    the temporaries are removed and the paths are left as they were.

    Parameters
    ----------
    paths : sequence of pathlib.Path
        The files to write.
    force : bool
        Replace existing files.
    """
    for p in paths:
        check_out_file(p, force)
    tmps = []
    try:
        for p in paths:
            parent = os.path.dirname(os.path.abspath(p))
            fd, tmp = tempfile.mkstemp(prefix=f"{TMP_PREFIX}{os.getpid()}-", dir=parent)
            os.close(fd)
            tmps.append(tmp)
        yield list(tmps)
        umask = os.umask(0)
        os.umask(umask)
        sigs = {signal.SIGINT, signal.SIGTERM}
        masked = threading.current_thread() is threading.main_thread()
        if masked:
            signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
        try:
            for tmp, p in zip(tmps, paths, strict=True):
                os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; a normal file's mode
                os.replace(tmp, p)
        finally:
            if masked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, sigs)
    finally:
        for tmp in tmps:
            if os.path.lexists(tmp):
                os.remove(tmp)
