"""``simulate(model, firmware=...)``: a scenario's closed loop with the model or a C ISR.

``simulate`` picks the backend: the numba kernel (``rdc.sim.driver.simulate``) without
``firmware``, else ``simulate_c``.  For a C ISR the scenario becomes kernel inputs exactly
as for the model (``rdc.sim.model.kernel_inputs``; the firmware record is simply not
used), the same driver (``rdc.sim.driver.run_chunks``) draws the noise per chunk from the
same generator and reports progress, and the loop runs in a child process
(``rdc.sil.child``) that loads the library, checks its symbols and ABI version, resets
the state and calls ``rdc.sil.kernel.closed_loop_kernel_c`` chunk by chunk.  The trace
and the metrics are written into shared memory the parent reads afterwards.

The ISR's own cost: the inputs of the first ``BENCH_ISRS`` ISRs are kept, and after the
run the ISR is called on them again from a fresh reset, ``BENCH_REPEAT`` times; the
fastest pass over the number of ISRs is ``ns_per_isr`` (the ISR and ~2 ns of call and
input setup; no plant).  A rough proxy of its cost on a target, nothing more.
"""

import ctypes
import math
import time

import numpy as np

from rdc.scenario import ScenarioError
from rdc.sil import kernel as kn
from rdc.sil.build import ABI_VERSION, KEY, SYMBOLS
from rdc.sil.child import run_isolated, shared_zeros
from rdc.sim import driver as sim
from rdc.sim.metrics import METRICS_DTYPE, finish
from rdc.sim.model import kernel_inputs
from rdc.sim.ranges import collector_for

BENCH_ISRS = 16384
BENCH_REPEAT = 3
STATE_ALIGN = 64
MAX_STATE_BYTES = 2**30


def _sil_record(counter, lstate, n_s):
    inp = np.zeros(1, kn.SIL_IN_DTYPE)
    out = np.zeros(1, kn.SIL_OUT_DTYPE)
    return kn.Sil(0, 0, inp, out, counter, lstate, np.zeros((2, n_s), np.int32))


def _bench(n, n_s):
    return kn.Bench(
        np.zeros((n, 2, n_s), np.int32),
        np.zeros(n, np.int32),
        np.zeros(n, np.int64),
        np.zeros(n, np.float64),
    )


def _load(firmware):
    """The library and the addresses of its functions; ScenarioError (exit 2) for a
    library that does not load, lacks a symbol or was built for another ABI."""
    try:
        lib = ctypes.CDLL(firmware.library)
    except OSError as e:
        raise ScenarioError(KEY, firmware.library, "a loadable library", str(e)) from None
    missing = [s for s in SYMBOLS if not hasattr(lib, s)]
    if missing:
        hint = " (include rdc_sil.h, which defines it)" if missing[0] == SYMBOLS[-1] else ""
        raise ScenarioError(
            KEY,
            " ".join(firmware.sources),
            "firmware defining " + ", ".join(SYMBOLS),
            f"missing symbol {missing[0]}{hint}",
        )
    abi = ctypes.c_int32.in_dll(lib, "rdc_sil_abi_version").value
    if abi != ABI_VERSION:
        raise ScenarioError(
            KEY,
            " ".join(firmware.sources),
            f"firmware built against rdc_sil.h ABI {ABI_VERSION}",
            f"wrong ABI version {abi}: this rdc-emu implements RDC_SIL_ABI {ABI_VERSION}; "
            "regenerate the header with rdc-emu sil-header and rebuild",
        )
    lib.rdc_sil_state_size.restype = ctypes.c_size_t
    lib.rdc_sil_state_size.argtypes = []
    lib.rdc_sil_reset.restype = None
    lib.rdc_sil_reset.argtypes = [ctypes.c_void_p]
    isr = ctypes.cast(lib.rdc_sil_isr, ctypes.c_void_p).value
    return lib, isr


def _new_state(lib, counter):
    counter[kn.PHASE] = kn.PHASE_RESET
    size = int(lib.rdc_sil_state_size())
    if size > MAX_STATE_BYTES:
        raise ScenarioError(KEY, size, f"rdc_sil_state_size() <= {MAX_STATE_BYTES} bytes")
    buf = np.zeros(size + STATE_ALIGN, np.uint8)
    addr = -(-buf.ctypes.data // STATE_ALIGN) * STATE_ALIGN
    lib.rdc_sil_reset(ctypes.c_void_p(addr))
    return buf, addr


def simulate(model, record_regs=True, progress=None, record_inputs=False, firmware=None):
    """Run the model, or a C ISR in its place; a ``rdc.sim.driver.Result``.

    Parameters
    ----------
    model : rdc.sim.model.Model
    record_regs : bool
        Record the firmware's registers (the model only).
    progress : file or None
        A stream for a progress bar, or None.
    record_inputs : bool
        Keep the firmware's inputs of every ISR (the model only; ``rdc.sim.driver``).
    firmware : rdc.sil.build.FirmwareC or None
        A C ISR run in a child process by ``simulate_c`` (no registers, no inputs
        recorded); None runs the model.
    """
    if firmware is None:
        return sim.simulate(model, record_regs, progress, record_inputs)
    collector_for(model, None, firmware)  # run.ranges refused with a C ISR
    return simulate_c(model, firmware, progress)


def simulate_c(model, firmware, progress=None):
    """Run ``model``'s scenario with the C ISR ``firmware``; a ``rdc.sim.driver.Result``
    whose trace holds ``kernel.SIL_COLUMNS`` (``p_est`` and ``v_est`` only when the
    firmware reported estimates), ``regs`` and ``fw_state`` None, ``extra["firmware_c"]``
    what summary.json records of the firmware.

    Parameters
    ----------
    model : rdc.sim.model.Model
    firmware : rdc.sil.build.FirmwareC
        The built C ISR.
    progress : file or None
        A stream for a progress bar, or None.
    """
    sc = model.scenario
    run = sc["run"]
    n = model.n_isr
    dec, n_rec = sim.recorded_rows(model)
    sim.check_memory(model, n_rec, False, False)
    args, rec0 = kernel_inputs(model, 0, dec, False, False)
    _, plant, sched, cfg, loop, scales, motion, cmd, dist, _ = args
    n_s = model.compiled.config.samples_per_isr
    trace = shared_zeros((len(kn.SIL_COLUMNS), n_rec), np.float64)
    metrics = shared_zeros(1, METRICS_DTYPE)
    metrics[0] = rec0.metrics
    rec = kn.SilRecording(trace, metrics[0])
    counter = shared_zeros(2, np.int64)  # replaced by the child's; for the compile call
    lstate = shared_zeros(1, kn.SIL_LOOP_DTYPE)
    rest = (plant, sched, cfg, loop, scales, motion, cmd, dist, rec)
    # Compile (or load from the cache) here, before the fork: every child inherits it.
    tc = time.perf_counter()
    kn.closed_loop_kernel_c(
        0, 0, np.zeros((0, n_s, 2)), _sil_record(counter, lstate, n_s), *rest, _bench(0, n_s)
    )
    kn.replay_isrs(_sil_record(counter, lstate, n_s), _bench(0, n_s), 0)
    compile_s = time.perf_counter() - tc
    n_bench = min(n, BENCH_ISRS)

    def work(counter):
        lib, isr = _load(firmware)
        _buf, state = _new_state(lib, counter)
        sil = _sil_record(counter, lstate, n_s)._replace(fn=isr, state=state)
        bench = _bench(n_bench, n_s)
        counter[kn.PHASE] = kn.PHASE_LOOP

        def step(k0, m, noise):
            kn.closed_loop_kernel_c(k0, m, noise, sil, *rest, bench)

        wall = sim.run_chunks(model, step, progress)
        best = math.inf
        for _ in range(BENCH_REPEAT):
            _b, st = _new_state(lib, counter)
            counter[kn.PHASE] = kn.PHASE_BENCH
            tb = time.perf_counter()
            kn.replay_isrs(sil._replace(state=st), bench, n_bench)
            best = min(best, time.perf_counter() - tb)
        counter[kn.PHASE] = kn.PHASE_DONE
        return {"wall_s": wall, "ns_per_isr": best / n_bench * 1e9 if n_bench else None}

    T = 1.0 / run["isr_hz"]
    src = ", ".join(firmware.sources)

    def where(index, phase):
        if phase == kn.PHASE_LOOP:
            return f"ISR {index} (isr_count {index}, t = {index * T:.6g} s) of {src}"
        if phase == kn.PHASE_BENCH:
            return f"ISR {index} of the timing replay (the run itself completed) of {src}"
        if phase == kn.PHASE_RESET:
            return f"rdc_sil_state_size/rdc_sil_reset, before ISR 0, of {src}"
        return f"loading {firmware.library} (before ISR 0)"

    out = run_isolated(work, firmware.timeout_s, where)
    ls = lstate[0]
    cols = dict(zip(kn.SIL_COLUMNS, trace, strict=True))
    if ls["n_estimates"] == 0:
        del cols["p_est"], cols["v_est"]
    m = finish(metrics[0])
    m["err_rms"] = None  # the ABI has no tracking-error register
    if ls["n_estimates"] < n:
        m["v_ripple_rms"] = None  # not every ISR reported a velocity estimate
    extra = {
        "compile_s": compile_s,
        "firmware_c": {
            **firmware.summary(),
            "ns_per_isr": out["ns_per_isr"],
            "timed_isrs": n_bench,
            "isrs_with_estimates": int(ls["n_estimates"]),
            "faults": int(ls["faults"]),
            "faults_any": int(ls["faults_or"]),
            # output faults: i_cmd outside Q15 (rdc.sil.kernel.I_CMD_MIN..I_CMD_MAX)
            "i_cmd_out_of_range": int(ls["i_cmd_out_of_range"]),
            "first_i_cmd_out_of_range_isr": (
                int(ls["first_out_of_range"]) if ls["i_cmd_out_of_range"] else None
            ),
        },
    }
    return sim.Result(model, cols, None, None, out["wall_s"], extra, m)
