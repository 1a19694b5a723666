"""Where numba caches the compiled functions: a directory keyed by the jitted sources.

numba's ``cache=True`` checks only the timestamp of the file that defines a function, not
of the functions it calls and inlines: after an edit of ``firmware_model/tracking.py`` the
cached closed loop (``rdc/sim/timeline.py``, which inlines the ISR) would keep running the old
ISR.  So every process of this project points ``NUMBA_CACHE_DIR`` at
``$XDG_CACHE_HOME/rdc-emu/numba/<hash>``, the hash of every project source (constants
are frozen into compiled code too): any edit starts a fresh cache (one cold compile,
~12 s), and a stale one can never be loaded.  An explicit ``NUMBA_CACHE_DIR`` (CI,
benchmarks of a cold start) is respected.  Caches of older sources are removed after
``KEEP_DAYS`` without use.
"""

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

KEEP_DAYS = 14
# The packages whose jitted functions call each other: the firmware and the simulator
# around it (read as text here; firmware_model never imports rdc).
_PACKAGES = ("firmware_model", "rdc")


def source_hash(root):
    """SHA-256 (16 hex digits) of every ``.py`` file under ``root/<package>``, with its
    relative path.  Every file, not only those with jitted code: module constants (a
    register limit in ``registers.py``) are frozen into the compiled code of the modules
    that read them."""
    h = hashlib.sha256()
    for pkg in _PACKAGES:
        for p in sorted((root / pkg).rglob("*.py")):
            h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _prune(base, keep):
    now = time.time()
    try:
        entries = list(base.iterdir())
    except OSError:
        return
    for d in entries:
        try:
            if d.name != keep and d.is_dir() and now - d.stat().st_mtime > KEEP_DAYS * 86400:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:
            continue


def configure():
    """Set ``NUMBA_CACHE_DIR`` for this process (before numba is imported, or updating
    numba's config if it already is)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    root = Path(__file__).resolve().parent.parent
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rdc-emu" / "numba"
    try:
        d = base / source_hash(root)
        d.mkdir(parents=True, exist_ok=True)
        os.utime(d)  # marks it used, for pruning
    except OSError:
        return None  # no writable cache home: numba's default (__pycache__) applies
    _prune(base, d.name)
    os.environ["NUMBA_CACHE_DIR"] = str(d)
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = str(d)
    return str(d)


# What a cold start compiles and roughly how long it takes on a 2-core machine
# (benches/bench_startup.py): the closed loop with the ISR inlined.
COLD_SECONDS = "15-40 s"


def is_cold(index_prefix, cache_dir=None):
    """True when numba's cache holds no compiled code of the function whose index files
    start with ``index_prefix`` (``"<module>.<function>-"``, e.g.
    ``"timeline.closed_loop_kernel-"``): its first call compiles.

    Parameters
    ----------
    index_prefix : str
        The start of the function's ``.nbi`` index file name.
    cache_dir : str or None
        numba's cache directory (None: ``NUMBA_CACHE_DIR``; unset: not known, not cold).
    """
    d = cache_dir or os.environ.get("NUMBA_CACHE_DIR")
    if not d:
        return False
    try:
        return not any(Path(d).rglob(index_prefix + "*.nbi"))
    except OSError:
        return False


def announce_cold(stream, cold, what="the simulation kernels"):
    """Tell the user, in one line on ``stream`` when it is a terminal, that a cold compile
    is under way and roughly how long it takes; True when written.  Pipes and files (tests,
    scripts) see nothing.

    Parameters
    ----------
    stream : file
        Usually ``sys.stderr``.
    cold : bool
        The cache holds no compiled code of ``what`` (``is_cold``).
    what : str
        What is compiled.
    """
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    if not (cold and tty):
        return False
    stream.write(
        f"rdc-emu: compiling {what} for this source tree (once, about {COLD_SECONDS}; "
        "later runs load them from the cache)\n"
    )
    stream.flush()
    return True
