"""Compile a user's C firmware (``rdc_sil.h``) into a cached shared library.

``prepare(paths, cflags)`` takes ``.c`` files (compiled and linked together) or one
prebuilt ``.so`` and returns a ``FirmwareC``.  The compile command is::

    $CC -O2 -fPIC -shared [--cflags ...] -I<rdc/sil> SOURCES -o <cache>/<key>.so -lm

(``-Wl,-z,defs`` on Linux, so an undefined function is a link error here rather than a
crash later).  ``-I<rdc/sil>`` comes last, so ``#include "rdc_sil.h"`` finds the header
of this rdc-emu unless the firmware brings its own.  The cache key is the SHA-256 of the
compiler's identity, the command's flags, each source's bytes and each source as
preprocessed (``-E``: its headers included), so editing a header recompiles and nothing
else does.  Flags that change what the compiler writes or where (``-o``, ``-M*``, ``-E``,
``-S``, ``-c``, ``-save-temps``, ``--output``) are refused: they would leave the library
unbuilt or the preprocessed key empty.  The cache is
``$RDC_SIL_CACHE``, else ``$XDG_CACHE_HOME/rdc-emu/sil`` (``~/.cache/rdc-emu/sil``).

Bad firmware is a ``ScenarioError`` on the key ``--firmware-c`` (the CLI exits 2, nothing
is written): a missing file, a compile or link error (the compiler's message shown).  The
library is never loaded here: loading runs the firmware's code, which happens only in the
child process (``rdc.sil.child``), where a missing symbol or a wrong ABI version is found.
"""

import hashlib
import os
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from firmware_model.ctwin import find_compiler
from rdc.scenario import ScenarioError

INCLUDE_DIR = Path(__file__).resolve().parent
HEADER = INCLUDE_DIR / "rdc_sil.h"
ABI_VERSION = 1
# The symbols a firmware library must define.
SYMBOLS = ("rdc_sil_state_size", "rdc_sil_reset", "rdc_sil_isr", "rdc_sil_abi_version")
OPT = "-O2"
ISR_TIMEOUT_S = 10.0  # default: an ISR (or the reset) that does not return within this is killed
KEY = "--firmware-c"
# Flags that redirect or stop the compiler's output: the build and its cache key need both.
OUTPUT_FLAGS = ("-o", "-E", "-S", "-c", "--output", "-save-temps", "-M")
_EXACT = ("-E", "-S", "-c")


def _changes_output(flag):
    """True for a flag that redirects or stops the compiler's output (``-oFILE`` too)."""
    return flag in _EXACT or flag.startswith(tuple(f for f in OUTPUT_FLAGS if f not in _EXACT))


@dataclass(frozen=True)
class FirmwareC:
    """A compiled (or prebuilt) firmware library, ready to load in a child process."""

    library: str  # path of the .so
    sources: tuple  # the files given (absolute paths)
    source_sha256: str  # of the given files' bytes, in order
    compiler: str | None  # the compile command (None for a prebuilt .so)
    cache_hit: bool
    timeout_s: float = ISR_TIMEOUT_S  # the child is killed when an ISR takes longer

    def summary(self):
        """The ``firmware_c`` entry of summary.json."""
        return {
            "sources": list(self.sources),
            "source_sha256": self.source_sha256,
            "library": self.library,
            "compiler": self.compiler,
            "abi": ABI_VERSION,
            "isr_timeout_s": self.timeout_s,
        }


def cache_dir():
    """The directory compiled ISR libraries are cached in (created if missing)."""
    env = os.environ.get("RDC_SIL_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "rdc-emu" / "sil"


def _refuse(paths, reason):
    return ScenarioError(KEY, " ".join(str(p) for p in paths), "C sources or a .so", reason)


def _sha256_files(paths):
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
    return h.hexdigest()


def _run(cmd, paths, what):
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except OSError as e:
        raise _refuse(paths, f"the C compiler could not be started ({e})") from None
    if res.returncode != 0:
        msg = (res.stderr or res.stdout).strip()
        raise _refuse(paths, f"{what} failed ({shlex.join(cmd)}):\n{msg}")
    return res.stdout


def _link_flags():
    return ["-Wl,-z,defs"] if sys.platform.startswith("linux") else []


def prepare(paths, cflags="", timeout_s=ISR_TIMEOUT_S):
    """A ``FirmwareC`` for ``paths`` (``.c`` files, or a single ``.so``) compiled with the
    extra ``cflags`` (a shell word string); ``timeout_s``: the ISR time limit.  Raises
    ScenarioError (exit 2).

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        ``.c`` files, or a single ``.so``.
    cflags : str
        Extra compiler flags (a shell word string).
    timeout_s : float > 0
        The ISR time limit [s].
    """
    if not (isinstance(timeout_s, int | float) and 0 < timeout_s <= 3600):
        raise ScenarioError("--isr-timeout", timeout_s, "a number of seconds in (0, 3600]")
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    paths = [Path(p).resolve() for p in paths]
    if not paths:
        raise _refuse(paths, "at least one file")
    for p in paths:
        if not p.is_file():
            raise _refuse(paths, f"{p} is not a readable file")
    if any(p.suffix == ".so" for p in paths):
        if len(paths) != 1 or cflags:
            raise _refuse(paths, "a prebuilt .so is given alone and without --cflags")
        lib = str(paths[0])
        return FirmwareC(lib, (lib,), _sha256_files(paths), None, True, timeout_s)
    bad = [p for p in paths if p.suffix != ".c"]
    if bad:
        raise _refuse(paths, f"{bad[0]} is neither a .c file nor a .so")
    try:
        cc = find_compiler()
    except RuntimeError as e:
        raise _refuse(paths, str(e)) from None
    try:
        flags = shlex.split(cflags or "")
    except ValueError as e:
        raise ScenarioError("--cflags", cflags, "compiler flags as shell words", str(e)) from None
    for f in flags:
        if _changes_output(f):
            raise ScenarioError(
                "--cflags",
                cflags,
                "compiler flags that keep the output a shared library",
                f"{f} changes what the compiler writes; flags starting with "
                + ", ".join(OUTPUT_FLAGS)
                + " are not allowed",
            )
    pre = [OPT, "-fPIC", *flags, f"-I{INCLUDE_DIR}"]
    key = hashlib.sha256()
    key.update(_run([*cc, "--version"], paths, "asking the compiler its version").encode())
    key.update(repr((cc, pre, _link_flags())).encode())
    for p in paths:
        key.update(p.read_bytes())
        # preprocessed: the key changes with any header the source includes
        key.update(_run([*cc, *pre, "-E", "-P", str(p)], paths, "preprocessing").encode())
    digest = key.hexdigest()[:32]
    out = cache_dir() / f"fw-{digest}.so"

    def command(target):
        return [*cc, *pre, "-shared", *map(str, paths), "-o", str(target), *_link_flags(), "-lm"]

    cmd = command(out)
    src_hash = _sha256_files(paths)
    names = tuple(map(str, paths))
    if out.is_file():
        return FirmwareC(str(out), names, src_hash, shlex.join(cmd), True, timeout_s)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.stem + ".", suffix=".so.tmp", dir=out.parent)
    os.close(fd)
    try:
        _run(command(tmp), paths, "compiling")
        os.replace(tmp, out)  # atomic: a concurrent run sees the old state or the whole file
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return FirmwareC(str(out), names, src_hash, shlex.join(cmd), False, timeout_s)
