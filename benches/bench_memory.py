"""Peak memory of long full-rate runs: ``rdc-emu run --set run.duration_s=D`` (run.decimate
= 1: every ISR recorded, ~330 B a row written to trace.npz) as a child process, its peak
resident set read with ``resource.getrusage(RUSAGE_CHILDREN)`` (ru_maxrss, KiB on Linux).
The recording is streamed to disk (rdc.io.stream), so the peak should not grow with D.

    PYTHONPATH=$PWD .venv/bin/python benches/bench_memory.py [60 600 ...]

Each duration runs in a fresh ``python -c`` parent so that RUSAGE_CHILDREN holds that one
run only.  No assertions: the figures are printed (seconds, MiB, bytes written).
"""

import json
import os
import subprocess
import sys
import tempfile

PROBE = r"""
import json, os, resource, subprocess, sys, time
out, dur = sys.argv[1], sys.argv[2]
t0 = time.perf_counter()
r = subprocess.run([sys.executable, "-m", "rdc.cli", "run", "--set", f"run.duration_s={dur}",
                    "--out", out], capture_output=True, text=True)
wall = time.perf_counter() - t0
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
size = os.path.getsize(os.path.join(out, "trace.npz")) if r.returncode == 0 else None
print(json.dumps({"rc": r.returncode, "wall_s": wall, "maxrss_mib": ru.ru_maxrss / 1024,
                  "trace_bytes": size, "stderr": r.stderr[-400:]}))
"""


def measure(duration_s):
    """``{rc, wall_s, maxrss_mib, trace_bytes}`` of one run of ``duration_s`` [s]."""
    with tempfile.TemporaryDirectory(prefix="rdc-mem-") as d:
        out = os.path.join(d, "out")
        r = subprocess.run(
            [sys.executable, "-c", PROBE, out, str(duration_s)],
            capture_output=True,
            text=True,
            check=True,
        )
        return json.loads(r.stdout)


def main(argv):
    for d in [float(a) for a in argv] or [60.0, 600.0]:
        m = measure(d)
        tb = m["trace_bytes"]
        print(
            f"run.duration_s={d:g}: rc {m['rc']}, wall {m['wall_s']:.1f} s, peak RSS "
            f"{m['maxrss_mib']:.0f} MiB, trace.npz {tb / 2**30 if tb else 0:.2f} GiB"
            + (f"\n  {m['stderr']}" if m["rc"] else "")
        )


if __name__ == "__main__":
    main(sys.argv[1:])
