"""Collects benchmark figures into ``build/bench/results.json`` and one table (``make bench``).

The results of a run go to an untracked file (``$RDC_BENCH_RESULTS``, default
``build/bench/results.json``), so ``make bench`` changes no tracked file; ``make
bench-record`` copies them to ``benches/reference.json``, the figures benches/README.md
quotes.

A benchmark calls ``record(benchmark, name, n_isr, ...)`` after ``benchmark(...)`` ran;
``benches/conftest.py`` writes the results and prints the table at the end of the session.
Per ISR figures come from pytest-benchmark's *minimum* round (the machine is shared: the
minimum is the least disturbed run; the median is kept in the JSON too).  Ratios are to the
entry named by ``ref`` (default ``"firmware: C twin -O2"``) measured in the same run.
"""

import json
import os
import platform
import subprocess
from pathlib import Path

RESULTS = []
C_REF = "firmware: C twin -O2"
RESULTS_PATH = Path(
    os.environ.get("RDC_BENCH_RESULTS")
    or Path(__file__).resolve().parent.parent / "build" / "bench" / "results.json"
)


def record(benchmark, name, n_isr, sim_seconds=None, ref=C_REF, **extra):
    """Add one result: ``n_isr`` ISRs per round of ``benchmark`` (which has run)."""
    st = benchmark.stats.stats
    row = {
        "name": name,
        "n_isr": int(n_isr),
        "min_s": st.min,
        "median_s": st.median,
        "rounds": st.rounds,
        "ns_per_isr": st.min / n_isr * 1e9,
        "isr_per_s": n_isr / st.min,
        "ref": ref,
        **extra,
    }
    if sim_seconds is not None:
        row["realtime_factor"] = sim_seconds / st.min
    benchmark.extra_info.update({k: v for k, v in row.items() if k != "name"})
    RESULTS.append(row)
    return row


def machine():
    """What the figures were measured on."""
    info = {"python": platform.python_version(), "cpus": os.cpu_count()}
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        for line in out.splitlines():
            key, _, val = line.partition(":")
            if key.strip() in ("Model name", "CPU max MHz", "BogoMIPS", "Hypervisor vendor"):
                info[key.strip()] = val.strip()
    except OSError:
        pass
    import numba
    import numpy

    info["numba"], info["numpy"] = numba.__version__, numpy.__version__
    return info


def with_ratios(rows):
    """Each row with ``ratio_to_ref`` = ref's ns per ISR / this row's (> 1: faster)."""
    by_name = {r["name"]: r for r in rows}
    for r in rows:
        ref = by_name.get(r["ref"])
        r["ratio_to_ref"] = ref["ns_per_isr"] / r["ns_per_isr"] if ref else None
    return rows


def table(rows):
    """The results as a Markdown table."""
    lines = [
        "| benchmark | ISRs/s | ns/ISR | vs ref (x faster) | ref | real time | wall [s] |",
        "|---|---:|---:|---:|---|---:|---:|",
    ]
    for r in rows:
        ratio = f"{r['ratio_to_ref']:.3g}" if r.get("ratio_to_ref") else "-"
        rtf = f"{r['realtime_factor']:.0f}x" if "realtime_factor" in r else "-"
        lines.append(
            f"| {r['name']} | {r['isr_per_s']:.3g} | {r['ns_per_isr']:.4g} | {ratio} | "
            f"{r['ref'] if r.get('ratio_to_ref') else '-'} | {rtf} | {r['min_s']:.3g} |"
        )
    return "\n".join(lines)


def write(rows, path=RESULTS_PATH):
    """Merge ``rows`` into ``path`` (results of other bench files run earlier are kept)."""
    old = {}
    if path.exists():
        try:
            old = {r["name"]: r for r in json.loads(path.read_text())["results"]}
        except (ValueError, KeyError):
            old = {}
    old.update({r["name"]: r for r in rows})
    merged = with_ratios(list(old.values()))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"machine": machine(), "results": merged}, indent=1) + "\n")
    return merged
