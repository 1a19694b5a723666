"""The whole datasheet of the default scenario: ``rdc-emu datasheet --compare ad2s1210``
(and ``--match``), end to end with its files, on all cores.  Target: under a minute on a
2-core machine.  No assertions on speed.
"""

from rdc.cli import datasheet
from rdc.cli.parser import parse_args


def _sheet(out, compare=None, match=None):
    argv = ["datasheet", "--out", str(out)]
    argv += ["--compare", compare] if compare else []
    argv += ["--match", match] if match else []
    return datasheet.run(parse_args(argv))


def _bench(benchmark, tmp_path, **kw):
    _sheet(tmp_path / "warm", **kw)  # compile / load the caches
    n = [0]

    def go():
        n[0] += 1
        return _sheet(tmp_path / f"d{n[0]}", **kw)

    benchmark.pedantic(go, rounds=2, iterations=1)
    benchmark.extra_info["wall_s"] = benchmark.stats.stats.mean


def test_datasheet_compare(benchmark, tmp_path):
    _bench(benchmark, tmp_path, compare="ad2s1210")


def test_datasheet_match(benchmark, tmp_path):
    _bench(benchmark, tmp_path, match="ad2s1210")
