"""Instructions per ISR, counted by valgrind's callgrind (``benches/callgrind.sh`` runs it).

Counts are exact and independent of the machine's load, unlike times.  Under
``valgrind --tool=callgrind --instr-atstart=no`` this module turns the instrumentation on
only around each run (client requests from a tiny C helper, built here) and dumps one
profile per run; every run is done for N and 2N ISRs of ``bench_firmware``'s inputs, so
that ``(count(2N) - count(N)) / N`` is the cost of one ISR without the call overhead.

* numba runner, without and with the trace (the jitted code has no symbols: totals only);
* the C twin at -O2 through ``fw_run`` (same inputs, trace buffer allocated outside the
  count), with each firmware function's inclusive count per ISR from the 2N profile;
* each numba stage alone (``_stage_kernel``): the stage inlined in a loop that first sets
  its input registers from the recorded trace, so its count includes those few loads and
  stores (the ``none`` row: the loop with no stage).

``python benches/callgrind.py --report DIR`` prints the table from the profiles in DIR.
"""

import ctypes
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
from numba import njit

from firmware_model.demod import demodulate
from firmware_model.monitors import monitor
from firmware_model.tracking import measure_angle, rdc_update, tracking_error
from firmware_model.velocity import velocity_loop

HELPER_C = """
#include <valgrind/callgrind.h>
void cg_start(void) { CALLGRIND_START_INSTRUMENTATION; CALLGRIND_ZERO_STATS; }
void cg_stop(const char *s) { CALLGRIND_DUMP_STATS_AT(s); CALLGRIND_STOP_INSTRUMENTATION; }
"""
C_FUNCS = ("fw_isr", "fw_demodulate", "fw_measure_angle", "fw_atan2_cordic")
C_FUNCS += ("fw_tracking_error", "fw_rdc_update", "fw_velocity_loop", "fw_monitor")


STAGES = ("none", "demodulate", "measure_angle", "tracking_error", "rdc_update")
STAGES += ("velocity_loop", "monitor")


@njit(cache=True, _nrt=False, forceinline=True)  # forceinline: passed on to the stage
def _stage_kernel(which, st, p, adc_sin, adc_cos, tables, tr, prev_phase, prev_prd):
    """Stage ``STAGES[which]`` alone over the ISRs of trace ``tr`` (as in ``runner``)."""
    s = st[0]
    for k in range(tr.shape[0]):
        r = tr[k]
        if which == 1:
            s.phase = prev_phase[k]
            demodulate(s, p, adc_sin[k], adc_cos[k], tables[0])
        elif which == 2:
            s.sin_res = r.sin_res
            s.cos_res = r.cos_res
            measure_angle(s, p, tables[1], tables[3], tables[4])
        elif which == 3:
            s.pres = r.pres
            s.prd = prev_prd[k]
            tracking_error(s, p, tables[2])
        elif which == 4:
            s.err = r.err
            s.i_fb = r.i_fb
            rdc_update(s, p)
        elif which == 5:
            s.v_cmd = r.v_cmd
            s.v_o = r.v_o
            s.a_dist = r.a_dist
            velocity_loop(s, p)
        elif which == 6:
            s.amp2 = r.amp2
            s.err = r.err
            monitor(s, p, 0)
        else:
            s.err = r.err


def helper(build):
    """Build (once) and load the client-request helper."""
    so = Path(build) / "libcgtoggle.so"
    if not so.exists():
        src = so.with_suffix(".c")
        src.write_text(HELPER_C)
        subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(so), str(src)], check=True)
    return ctypes.CDLL(str(so))


def measure(n, noise, build):
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_firmware import inputs

    from firmware_model import ctwin
    from firmware_model.params import compile_params
    from firmware_model.registers import STATE_DTYPE, new_state
    from firmware_model.runner import _run_kernel, _run_kernel_last
    from rdc.scenario import loads
    from rdc.scenario.firmware_map import firmware_config

    cg = helper(build)
    c = compile_params(firmware_config(loads("")))
    lib = ctwin.load("O2")
    tabs = ctwin.c_tables(c)
    ct = ctwin._Tables(*(t.ctypes.data for t in tabs))
    params = np.zeros(1, c.params.dtype)
    params[0] = c.params
    for m in (n, 2 * n):
        a, b, i, v = inputs(noise, n=m)
        a, b = a.reshape(-1, 1), b.reshape(-1, 1)
        i = i.astype(np.int32)
        out = np.zeros(m, STATE_DTYPE)
        _run_kernel(np.zeros(1, STATE_DTYPE), c.params, a, b, i, v, c.tables, out)
        prev_phase = np.concatenate([[0], out["phase"][:-1]]).astype(np.int32)
        prev_prd = np.concatenate([[0], out["prd"][:-1]]).astype(np.int32)
        for w, name in enumerate(STAGES):
            args = (c.params, a, b, c.tables)
            _stage_kernel(w, np.zeros(1, STATE_DTYPE), *args, out[:1], prev_phase, prev_prd)
            st = np.zeros(1, STATE_DTYPE)
            cg.cg_start()
            _stage_kernel(w, st, *args, out, prev_phase, prev_prd)
            cg.cg_stop(f"stage_{name}_{m}".encode())
        for rec in (False, True):
            st = np.zeros(1, STATE_DTYPE)
            args = (st, c.params, a[:1], b[:1], i[:1], v[:1], c.tables)
            (_run_kernel if rec else _run_kernel_last)(*args, *((out[:1],) if rec else ()))
            st = np.zeros(1, STATE_DTYPE)
            args = (st, c.params, a, b, i, v, c.tables) + ((out,) if rec else ())
            kern = _run_kernel if rec else _run_kernel_last
            cg.cg_start()
            kern(*args)
            cg.cg_stop(f"numba_{'rec' if rec else 'last'}_{m}".encode())
            st = np.zeros(1, STATE_DTYPE)
            st[0] = new_state()
            ptrs = [x.ctypes.data for x in (a, b, i, v)]
            o = out.ctypes.data if rec else None
            cg.cg_start()
            lib.fw_run(st.ctypes.data, params.ctypes.data, ctypes.addressof(ct), m, *ptrs, o)
            cg.cg_stop(f"c_{'rec' if rec else 'last'}_{m}".encode())


def report(d):
    runs = {}
    for f in Path(d).glob("callgrind.out.*"):
        t = f.read_text()
        m = re.search(r"Client Request: (\w+)_(\d+)\n", t)
        if m:
            runs.setdefault(m.group(1), {})[int(m.group(2))] = (f, t)
    print("| what | instructions per ISR |\n|---|---:|")
    for key in ("numba_last", "numba_rec", "c_last", "c_rec") + tuple(f"stage_{s}" for s in STAGES):
        (n1, (_, t1)), (n2, (f2, t2)) = sorted(runs[key].items())
        tot = [int(re.search(r"summary: (\d+)", t).group(1)) for t in (t1, t2)]
        print(f"| {key} | {(tot[1] - tot[0]) / (n2 - n1):.0f} |")
        if key == "c_last":
            ann = subprocess.run(
                ["callgrind_annotate", "--inclusive=yes", str(f2)], capture_output=True, text=True
            ).stdout
            for fn in C_FUNCS:
                hit = re.search(r"^\s*([\d,]+) .*:" + fn + r" ", ann, re.M)
                if hit:
                    per = int(hit.group(1).replace(",", "")) / n2
                    print(f"| C {fn} (inclusive) | {per:.0f} |")


if __name__ == "__main__":
    if sys.argv[1] == "--report":
        report(sys.argv[2])
    else:
        measure(int(sys.argv[1]), float(sys.argv[2]), sys.argv[3])
