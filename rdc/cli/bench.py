"""``rdc-emu bench [--json]``: this machine's throughput for the default scenario
(``rdc.analysis.bench``)."""

import json
import platform


def add_parser(sub, parents):
    """Add the ``bench`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser("bench", help="ISRs/s and real-time factor of the default scenario here")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args):
    """Measure and print a table (or with ``--json`` a JSON object).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.analysis import bench

    rows = bench.measure()
    if args.json:
        print(
            json.dumps(
                {"machine": platform.processor() or platform.machine(), "results": rows}, indent=1
            )
        )
        return 0
    print(f"rdc-emu bench: default scenario, {bench.SECONDS:g} s simulated, best of {bench.ROUNDS}")
    print(f"  {'':40} {'ISRs/s':>10} {'ns/ISR':>8} {'real time':>10}")
    for r in rows:
        print(
            f"  {r['name']:40} {r['isr_per_s']:>10.3g} {r['ns_per_isr']:>8.0f} "
            f"{r['realtime_factor']:>9.0f}x"
        )
    return 0
