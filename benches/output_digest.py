"""SHA-256 of every output file of the commands users run, for before/after checks.

``benches/trace_digest.py`` digests the firmware alone; this digests what the commands
write: every array of ``trace.npz`` and vectors, every value of ``summary.json``,
``results.csv``/``results.parquet`` rows of a sweep, the bode/tune/datasheet/calibrate/
capture/paper tables, over scenarios of every mode.  Values that measure the machine
(wall and compile times, real-time factors, the tool's version and source hash) are left
out; everything else must stay bit for bit.

    PYTHONPATH=$PWD .venv/bin/python benches/output_digest.py > before.txt
    ... change ...
    PYTHONPATH=$PWD .venv/bin/python benches/output_digest.py | diff before.txt -

Figures (PNG) are listed by name only: their pixels depend on the plotting library.
"""

import csv
import hashlib
import io
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXE = [sys.executable, "-m", "rdc.cli"]

# Keys whose values measure the machine or the checkout, not the emulation.
VOLATILE_KEYS = {
    "wall_s",
    "compile_s",
    "realtime_factor",
    "elapsed_s",
    "version",
    "sources",
    "source_hash",
    "code",
    "created",
    "seconds",
    "wall_time_s",
    "isr_per_s",
    "ns_per_isr",
}
VOLATILE_LINE = re.compile(
    r"wall|real-time|realtime|compile|elapsed|ISRs/s|ns/ISR|ns per ISR|\bseconds\b|took|cache"
    r"|[\d.]+ s\)|^sweep: scenarios|runs, [\d.]+ s\.|run time",
    re.IGNORECASE,
)

SIL_C = ROOT / "examples" / "sil" / "atan2f_isr.c"

# name -> argv after the command's output directory is appended as --out DIR.
COMMANDS = {
    "run_default": ["run"],
    "run_traditional": ["run", "--set", "firmware.rdc=traditional"],
    "run_float": ["run", "--reference", "float"],
    "run_fault": [
        "run",
        "--set",
        "resolver.fault=cos_open",
        "--set",
        "resolver.fault_start_s=0.05",
    ],
    "run_modes": [
        "run",
        "--set",
        "firmware.angle=cmsis_q31",
        "--set",
        "firmware.decoupling=true",
        "--set",
        "firmware.velocity_divider=4",
        "--set",
        "run.decimate=3",
        "--set",
        "resolver.pole_pairs=3",
        "--set",
        "disturbance.kind=step",
        "--set",
        "disturbance.amplitude_nm=-0.1",
        "--set",
        "disturbance.start_s=0.05",
    ],
    "run_correlate": [
        "run",
        "--set",
        "adc.samples_per_isr=4",
        "--set",
        "resolver.excitation_hz=8000",
        "--set",
        "firmware.angle=cmsis_q15",
        "--set",
        "resolver.amplitude_imbalance=0.03",
        "--set",
        "resolver.noise_v_rms=0.002",
    ],
    "run_motion": [
        "run",
        "--set",
        "motion.kind=ramp",
        "--set",
        "motion.acceleration_rps2=200",
        "--set",
        "firmware.kii_fraction=0.5",
        "--set",
        "run.duration_s=0.05",
    ],
    "run_norecord": ["run", "--set", "run.record=false", "--set", "run.duration_s=0.3"],
    "run_sil": ["run", "--firmware-c", str(SIL_C)],
    "vectors": ["vectors", "--set", "run.duration_s=0.02"],
    "bode": [
        "bode",
        "--response",
        "sensor-position",
        "--points",
        "4",
        "--from",
        "50",
        "--to",
        "800",
    ],
    "bode_vopen": [
        "bode",
        "--response",
        "velocity-open",
        "--points",
        "3",
        "--from",
        "50",
        "--to",
        "400",
    ],
    "tune": ["tune", "--phase-margin", "45", "--set", "firmware.rdc=traditional"],
    "calibrate": [
        "calibrate",
        "--apply",
        "--set",
        "resolver.quadrature_deg=5",
        "--set",
        "resolver.amplitude_imbalance=0.03",
    ],
    "datasheet": ["datasheet"],
    "sweep": [
        "sweep",
        str(ROOT / "examples" / "robustness.toml"),
    ],
    "paper": ["paper"],
}


def _h(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


# Scenario keys added after a baseline, at their default (the resolved scenario echoes
# every key): left out so a digest compares with one taken before the key existed.
NEW_DEFAULT_KEYS = {"ranges": False}


def _strip(obj):
    if isinstance(obj, dict):
        return {
            k: _strip(v)
            for k, v in sorted(obj.items())
            if k not in VOLATILE_KEYS and not (k in NEW_DEFAULT_KEYS and v is NEW_DEFAULT_KEYS[k])
        }
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _digest_file(path: Path):
    suffix = path.suffix
    if suffix == ".npz":
        with np.load(path) as z:
            for key in sorted(z.files):
                arr = z[key]
                # Field by field: a structured array's padding bytes are not data.
                fields = arr.dtype.names or (None,)
                data = b"".join(
                    np.ascontiguousarray(arr if f is None else arr[f]).tobytes() for f in fields
                )
                yield (
                    f"{key}:{arr.dtype.str if fields == (None,) else 'record'}{arr.shape}",
                    _h(data),
                )
        return
    if suffix == ".json":
        data = json.loads(path.read_text())
        yield "", _h(json.dumps(_strip(data), sort_keys=True).encode())
        return
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        keep = [c for c in table.column_names if c not in VOLATILE_KEYS]
        yield "", _h(repr(table.select(keep).to_pylist()).encode())
        return
    if suffix == ".csv":
        text = path.read_text()
        rows = list(csv.reader(io.StringIO(text)))
        if rows:
            keep = [i for i, c in enumerate(rows[0]) if c not in VOLATILE_KEYS]
            rows = [[r[i] for i in keep if i < len(r)] for r in rows]
        yield "", _h(repr(rows).encode())
        return
    if suffix == ".png":
        yield "", "png"
        return
    if suffix in (".md", ".txt", ".toml", ".c", ".h", ".gtkw", ".vcd"):
        lines = [ln for ln in path.read_text().splitlines() if not VOLATILE_LINE.search(ln)]
        yield "", _h("\n".join(lines).encode())
        return
    yield "", _h(path.read_bytes())


def main(names=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="100")
    with tempfile.TemporaryDirectory(prefix="rdc-digest-") as tmp:
        for name, argv in COMMANDS.items():
            if names and name not in names:
                continue
            out = Path(tmp) / name
            proc = subprocess.run(
                [*EXE, *argv, "--out", str(out)],
                capture_output=True,
                text=True,
                env=env,
                cwd=tmp,
            )
            stdout = [ln for ln in proc.stdout.splitlines() if not VOLATILE_LINE.search(ln)]
            stdout = [ln.replace(str(out), "OUT") for ln in stdout]
            print(f"{name:18} rc={proc.returncode} stdout={_h(chr(10).join(stdout).encode())}")
            if proc.returncode not in (0, 1):
                print(proc.stderr, file=sys.stderr)
            for path in sorted(p for p in out.rglob("*") if p.is_file()):
                rel = path.relative_to(out)
                if rel.name.startswith("."):
                    continue
                for part, digest in _digest_file(path):
                    print(f"{name:18} {rel}{'[' + part + ']' if part else ''} {digest}")


if __name__ == "__main__":
    main(sys.argv[1:])
