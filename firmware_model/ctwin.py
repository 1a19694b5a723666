"""The C twin of the firmware: build ``firmware_model/c`` with the system C compiler, load it
with ctypes, and run it with exactly the interface of ``runner.run_firmware``.

``firmware_model/c`` is a portable C99 implementation of the ISR, file for file with the
Python modules (see ``firmware_model/c/qmath.h`` for how it avoids undefined and
implementation-defined behaviour).  The numba model and the C twin must give identical
registers after every ISR; ``tests/test_ctwin.py`` checks that over hypothesis-generated
configurations and inputs.

Build products (in ``build/`` at the repository root, or ``$FW_BUILD_DIR``):

* ``libfw_O0.so``, ``libfw_O2.so`` -- the ISR, the runner and the register tables as shared
  libraries at -O0 and -O2 (``make cfw`` builds them; ``load`` builds a missing or stale one);
* ``replay`` -- replays a golden-vector set (``make replay``; ``rdc.io.vectors``);
* ``replay_san`` -- the same program built with ``-fsanitize=undefined,address
  -fno-sanitize-recover=all``.  The sanitizer build is an executable rather than a library
  because an ASan-instrumented ``.so`` can only be loaded into a Python that was started with
  libasan preloaded.

The compiler is ``$CC`` if set (split like a shell word list), else ``cc`` on ``PATH``.  A
missing compiler raises RuntimeError naming what was looked for.
"""

import ctypes
import os
import shlex
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np

from firmware_model.checks import ALLOWED
from firmware_model.registers import (
    PARAM_DTYPE,
    PARAM_FIELDS,
    STATE_DTYPE,
    STATE_FIELDS,
    new_state,
)
from firmware_model.runner import firmware_inputs

C_DIR = Path(__file__).resolve().parent / "c"

# The ISR proper (no libc, no float): what a drive team would flash.
ISR_SOURCES = (
    "cordic.c",
    "trig.c",
    "cmsis_atan2.c",
    "demod.c",
    "compensation.c",
    "tracking.c",
    "velocity.c",
    "monitors.c",
    "isr.c",
    "runner.c",
)
# The shared library adds the register tables (name, offset, size) for the layout check.
LIB_SOURCES = ISR_SOURCES + ("layout.c",)
REPLAY_SOURCES = LIB_SOURCES + ("replay.c",)

# Keep in step with CFW_CFLAGS / CFW_SANFLAGS in the top-level Makefile
# (tests/test_ctwin.py checks that they agree).
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic")
SANITIZE_FLAGS = (
    "-O1",
    "-g",
    "-fno-omit-frame-pointer",
    "-fsanitize=undefined,address",
    "-fno-sanitize-recover=all",
)
OPT_LEVELS = ("O0", "O2")

# Sizes of the fixed tables the C code reads (fw_types.h).
CORDIC_MAX_ITER = 30
SIN_TABLE_SIZE = 1024
ATAN2_Q31_NCOEF = 13
ATAN2_Q15_NCOEF = 10

FW_OK, FW_ERR_PARAMS, FW_ERR_STATE, FW_ERR_ARG = 0, -1, -2, -3

_lock = threading.Lock()
_libs = {}


def build_dir():
    """Directory of the build products: ``$FW_BUILD_DIR``, else ``build/`` at the repo root."""
    env = os.environ.get("FW_BUILD_DIR")
    if env:
        return Path(env)
    return C_DIR.parent.parent / "build"


def find_compiler():
    """The C compiler command as an argument list: ``$CC`` if set, else ``cc`` on PATH.

    Raises
    ------
    RuntimeError
        If ``$CC`` names a program that is not found, or ``$CC`` is unset and there is no
        ``cc`` on PATH.
    """
    env = os.environ.get("CC", "").strip()
    if env:
        cmd = shlex.split(env)
        if shutil.which(cmd[0]) is None:
            raise RuntimeError(
                f"C twin: the C compiler $CC={env!r} was not found on PATH; "
                "set CC to an installed C99 compiler (e.g. gcc or clang) or unset it to use cc"
            )
        return cmd
    cc = shutil.which("cc")
    if cc is None:
        raise RuntimeError(
            "C twin: no C compiler found: 'cc' is not on PATH and $CC is not set; "
            "install a C99 compiler (e.g. apt-get install gcc) or set CC"
        )
    return [cc]


def _sources_mtime():
    return max(p.stat().st_mtime for p in list(C_DIR.glob("*.c")) + list(C_DIR.glob("*.h")))


def _compile(out, args, force):
    """Compile to ``out`` (atomically: a temporary file renamed into place) unless it is
    newer than every source file."""
    out = Path(out)
    if not force and out.exists() and out.stat().st_mtime >= _sources_mtime():
        return out
    cmd = find_compiler()
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.name + ".", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        full = [*cmd, *args, "-o", tmp]
        res = subprocess.run(full, cwd=C_DIR, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            raise RuntimeError(
                f"C twin: compiling {out.name} failed ({shlex.join(full)}):\n{res.stderr}"
            )
        os.chmod(tmp, 0o755)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def _check_opt(opt):
    if opt not in OPT_LEVELS:
        raise ValueError(f"opt = {opt!r}: must be one of {', '.join(OPT_LEVELS)}")


def library_path(opt="O2"):
    """Path of the shared library built at optimisation level ``opt`` ("O0" or "O2")."""
    _check_opt(opt)
    return build_dir() / f"libfw_{opt}.so"


def build_library(opt="O2", force=False):
    """Build ``libfw_<opt>.so`` if it is missing or older than a source; return its path."""
    _check_opt(opt)
    args = [*CFLAGS, f"-{opt}", "-fPIC", "-shared", *LIB_SOURCES]
    return _compile(library_path(opt), args, force)


def build_replay(sanitize=False, force=False):
    """Build ``build/replay`` (or ``build/replay_san`` with the sanitizers); return its path.

    Raises RuntimeError if the compiler is missing or fails (e.g. lacks the sanitizer
    runtime; see ``sanitizer_supported``).
    """
    if sanitize:
        args = [*CFLAGS, *SANITIZE_FLAGS, *REPLAY_SOURCES]
        return _compile(build_dir() / "replay_san", args, force)
    args = [*CFLAGS, "-O2", *REPLAY_SOURCES]
    return _compile(build_dir() / "replay", args, force)


def sanitizer_supported():
    """``(ok, reason)``: whether the compiler builds and runs a program with
    ``-fsanitize=undefined,address``; ``reason`` says why not."""
    try:
        cmd = find_compiler()
    except RuntimeError as exc:
        return False, str(exc)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "t.c"
        src.write_text("int main(void) { return 0; }\n")
        exe = Path(tmp) / "t"
        res = subprocess.run(
            [*cmd, *SANITIZE_FLAGS, str(src), "-o", str(exe)],
            capture_output=True,
            text=True,
            check=False,
        )
        if res.returncode != 0:
            return False, f"{cmd[0]} cannot build with {' '.join(SANITIZE_FLAGS)}: {res.stderr}"
        res = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
        if res.returncode != 0:
            return False, f"a sanitizer-built program does not run here: {res.stderr}"
    return True, ""


class _Tables(ctypes.Structure):
    _fields_ = [
        ("demod_ref", ctypes.c_void_p),
        ("atan_table", ctypes.c_void_p),
        ("sin_table", ctypes.c_void_p),
        ("atan2_coefs_q31", ctypes.c_void_p),
        ("atan2_coefs_q15", ctypes.c_void_p),
    ]


def load(opt="O2"):
    """The loaded C twin (``ctypes.CDLL``) at optimisation level ``opt``, built if needed."""
    _check_opt(opt)
    with _lock:
        lib = _libs.get(opt)
        if lib is not None:
            return lib
        path = build_library(opt)
        lib = ctypes.CDLL(str(path))
        vp = ctypes.c_void_p
        lib.fw_run.argtypes = [vp, vp, vp, ctypes.c_int64, vp, vp, vp, vp, vp]
        lib.fw_run.restype = ctypes.c_int32
        lib.fw_check_params.argtypes = [vp]
        lib.fw_check_params.restype = ctypes.c_int32
        lib.fw_check_state.argtypes = [vp, vp]
        lib.fw_check_state.restype = ctypes.c_int32
        for which in ("state", "params"):
            f = getattr(lib, f"fw_{which}_field")
            f.argtypes = [
                ctypes.c_int32,
                ctypes.POINTER(ctypes.c_char_p),
                ctypes.POINTER(ctypes.c_uint32),
                ctypes.POINTER(ctypes.c_uint32),
            ]
            f.restype = ctypes.c_int32
            getattr(lib, f"fw_{which}_sizeof").restype = ctypes.c_uint32
        _libs[opt] = lib
        return lib


def c_layout(opt="O2"):
    """The C structs' layout as the compiler made it (offsetof / sizeof, from layout.c).

    Returns
    -------
    dict
        ``{"state": (sizeof, [(name, offset, size), ...]), "params": (...)}`` in
        declaration order.
    """
    lib = load(opt)
    out = {}
    for which in ("state", "params"):
        fields = []
        i = 0
        name = ctypes.c_char_p()
        off = ctypes.c_uint32()
        size = ctypes.c_uint32()
        get = getattr(lib, f"fw_{which}_field")
        while get(i, ctypes.byref(name), ctypes.byref(off), ctypes.byref(size)) == 0:
            fields.append((name.value.decode(), off.value, size.value))
            i += 1
        out[which] = (int(getattr(lib, f"fw_{which}_sizeof")()), fields)
    return out


def _table(arr, dtype, shape, name):
    a = np.asarray(arr)
    if a.shape != shape:
        raise ValueError(f"tables.{name}: shape {a.shape}, the C twin needs {shape}")
    info = np.iinfo(dtype)
    if a.size and (a.min() < info.min or a.max() > info.max):
        raise ValueError(f"tables.{name}: values outside the {np.dtype(dtype).name} range")
    return np.ascontiguousarray(a, dtype=dtype)


def c_tables(compiled):
    """``compiled.tables`` converted to the C twin's contiguous arrays, in fw_tables_t order.

    Raises ValueError if a table does not have the size the C code reads.
    """
    p = compiled.params
    ref, atan_table, sin_table, coefs_q31, coefs_q15 = compiled.tables
    return (
        _table(ref, np.int16, (int(p["n_phases"]), int(p["n_samples"])), "demod_ref"),
        _table(atan_table, np.int32, (CORDIC_MAX_ITER,), "atan_table"),
        _table(sin_table, np.int32, (SIN_TABLE_SIZE,), "sin_table"),
        _table(coefs_q31, np.int32, (ATAN2_Q31_NCOEF,), "atan2_coefs_q31"),
        _table(coefs_q15, np.int16, (ATAN2_Q15_NCOEF,), "atan2_coefs_q15"),
    )


def _record_array(rec, dtype, what):
    if not isinstance(rec, np.void) or rec.dtype != dtype:
        got = getattr(rec, "dtype", type(rec).__name__)
        raise ValueError(
            f"{what}: must be a {what.split('.')[-1]} record of the register dtype, got {got}"
        )
    a = np.zeros(1, dtype)
    a[0] = rec
    return a


# Where fw_check_params allows less than the register map's range (c/runner.h).
_PARAM_ALLOWED = ALLOWED


def _field_at(dtype, offset):
    """The name of the field of ``dtype`` at byte ``offset`` (fw_check_* report offsets)."""
    for name in dtype.names:
        if dtype.fields[name][1] == offset:
            return name
    raise RuntimeError(f"C twin: no register at offset {offset} of {dtype}")


def run_c(compiled, adc_sin, adc_cos, i_fb, v_cmd, state=None, opt="O2", record=True):
    """Run ``len(adc_sin)`` ISRs in the C twin; same semantics as ``runner.run_firmware``.

    Parameters
    ----------
    compiled : firmware_model.params.Compiled
    adc_sin, adc_cos : array of int, shape (n_isr, N)
        Unsigned ADC codes, N samples per ISR.
    i_fb : array of int, shape (n_isr,)
        Torque-current feedback, Q15 of the current scale.
    v_cmd : array of int, shape (n_isr,)
        Velocity command, vel Q16.
    state : STATE_DTYPE record, optional
        Initial state (modified in place); reset state if omitted.
    opt : {"O2", "O0"}
        Which build of the C twin to run.
    record : bool
        Return every register after every ISR (else only the final state).

    Returns
    -------
    (trace, state) : structured array of STATE_DTYPE (n_isr,) or None, record

    Raises
    ------
    ValueError
        Input lengths differ; a parameter or state register is outside the range the ISR
        supports (named, with its value and the allowed range; see ``fw_check_params`` and
        ``fw_check_state`` in ``c/runner.h`` -- the numba model does not check these); a
        table has the wrong size.
    RuntimeError
        No C compiler, or the build failed.
    """
    adc_sin, adc_cos, i_fb, v_cmd = firmware_inputs(
        compiled, adc_sin, adc_cos, i_fb, v_cmd, "run_c"
    )
    n = adc_sin.shape[0]
    if state is None:
        state = new_state()
    lib = load(opt)
    params = _record_array(compiled.params, PARAM_DTYPE, "compiled.params")
    st = _record_array(state, STATE_DTYPE, "state")
    bad = lib.fw_check_params(params.ctypes.data)
    if bad:
        name = _field_at(PARAM_DTYPE, bad - 1)
        allowed = _PARAM_ALLOWED.get(name) or dict((f[0], f[4]) for f in PARAM_FIELDS)[name]
        raise ValueError(
            f"compiled.params.{name} = {params[0][name]}: outside the range the firmware "
            f"supports ({allowed})"
        )
    bad = lib.fw_check_state(st.ctypes.data, params.ctypes.data)
    if bad:
        name = _field_at(STATE_DTYPE, bad - 1)
        allowed = {
            "phase": f"0..{int(params[0]['n_phases']) - 1}",
            "vel_phase": f"0..{int(params[0]['vel_div']) - 1}",
            "kpe_prev": "+-2^48",
        }.get(name, "+-2^62")
        raise ValueError(
            f"state.{name} = {st[0][name]}: outside the range the firmware supports ({allowed})"
        )
    tabs = c_tables(compiled)
    ct = _Tables(*(t.ctypes.data for t in tabs))
    out = np.zeros(n, STATE_DTYPE) if record else None
    rc = lib.fw_run(
        st.ctypes.data,
        params.ctypes.data,
        ctypes.addressof(ct),
        n,
        adc_sin.ctypes.data,
        adc_cos.ctypes.data,
        i_fb.ctypes.data,
        v_cmd.ctypes.data,
        out.ctypes.data if record else None,
    )
    if rc != FW_OK:  # the checks above make this unreachable
        raise RuntimeError(f"C twin: fw_run returned {rc}")
    for name in STATE_DTYPE.names:
        state[name] = st[0][name]
    return out, state


# --- register structs generated from registers.py ------------------------------------------

_BEGIN = "/* BEGIN GENERATED by `python -m firmware_model.ctwin regen` from registers.py */\n"
_END = "/* END GENERATED */\n"
_C_TYPES = {np.dtype(np.int64): "int64_t", np.dtype(np.int32): "int32_t"}


def _c_struct(title, c_name, fields):
    lines = [f"/* {title} */", "typedef struct {"]
    for name, t, fmt, unit, rng, meaning in fields:
        lines.append(f"    {_C_TYPES[np.dtype(t)]} {name}; /* {fmt} {unit}, {rng}: {meaning} */")
    lines.append(f"}} {c_name};")
    return "\n".join(lines) + "\n"


def generated_sections():
    """The generated parts of ``c/fw_types.h`` (the two structs) and ``c/layout.c`` (the
    register tables), from ``registers.STATE_FIELDS`` / ``PARAM_FIELDS``.

    Returns ``{file name: text between the BEGIN/END GENERATED markers}``.
    """
    structs = (
        _c_struct("The registers the ISR updates (STATE_DTYPE).", "fw_state_t", STATE_FIELDS)
        + "\n"
        + _c_struct(
            "The parameter registers (PARAM_DTYPE), written by the parameter compiler.",
            "fw_params_t",
            PARAM_FIELDS,
        )
    )
    tables = []
    for c_name, table, fields in (
        ("fw_state_t", "fw_state_fields", STATE_FIELDS),
        ("fw_params_t", "fw_params_fields", PARAM_FIELDS),
    ):
        tables.append(f"const fw_field_t {table}[] = {{")
        tables += [f"    FW_FIELD({c_name}, {f[0]})," for f in fields]
        tables.append("};")
        tables.append("")
    return {"fw_types.h": structs, "layout.c": "\n".join(tables[:-1]) + "\n"}


def _split_generated(text, name):
    a = text.find(_BEGIN)
    b = text.find(_END)
    if a < 0 or b < a:
        raise RuntimeError(f"C twin: c/{name} has no BEGIN/END GENERATED markers")
    return text[: a + len(_BEGIN)], text[a + len(_BEGIN) : b], text[b:]


def stale_generated():
    """Names of the files in ``c/`` whose generated sections differ from registers.py."""
    out = []
    for name, body in generated_sections().items():
        _, cur, _ = _split_generated((C_DIR / name).read_text(), name)
        if cur != body:
            out.append(name)
    return out


def regenerate():
    """Rewrite the generated sections of ``c/fw_types.h`` and ``c/layout.c`` from
    registers.py (after a register is added: the ISR code itself is edited by hand).
    Returns the names of the files changed."""
    changed = []
    for name, body in generated_sections().items():
        path = C_DIR / name
        head, cur, tail = _split_generated(path.read_text(), name)
        if cur != body:
            path.write_text(head + body + tail)
            changed.append(name)
    return changed


def build_all():
    """Build both libraries, the replay program and (if supported) the sanitizer replay.

    Returns the list of paths built.
    """
    paths = [build_library(opt) for opt in OPT_LEVELS]
    paths.append(build_replay())
    ok, _ = sanitizer_supported()
    if ok:
        paths.append(build_replay(sanitize=True))
    return paths


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["regen"]:
        print("regenerated:", ", ".join(regenerate()) or "nothing (up to date)")
    elif sys.argv[1:] in ([], ["build"]):
        for p in build_all():
            print(p)
    else:
        sys.exit("usage: python -m firmware_model.ctwin [build | regen]")
