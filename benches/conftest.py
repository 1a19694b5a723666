"""Writes ``build/bench/results.json`` and prints the table of ``benches/report.py``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import report  # noqa: E402


def pytest_terminal_summary(terminalreporter):
    if not report.RESULTS:
        return
    rows = report.write(report.RESULTS)
    names = {r["name"] for r in report.RESULTS}
    terminalreporter.write_sep("=", f"rdc-emu benchmarks (written to {report.RESULTS_PATH})")
    terminalreporter.write_line(report.table([r for r in rows if r["name"] in names]))
