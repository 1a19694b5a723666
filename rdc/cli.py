"""``rdc-emu``: the command-line interface (thin over the modules of ``rdc``).

Exit codes: 0 success, 2 bad input (the message names the key, the value and
what is allowed; nothing is written).
"""

import argparse
import sys

from rdc import __version__
from rdc.scenario import ScenarioError


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser():
    p = _Parser(
        prog="rdc-emu",
        description="Bit-accurate emulator of a servo drive's software RDC and observer.",
    )
    p.add_argument("--version", action="version", version=f"rdc-emu {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    r = sub.add_parser("run", help="run a scenario (default: 200 rpm velocity step, observer)")
    r.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    r.add_argument("--out", default="out", help="output directory (default: out)")
    r.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a scenario value (TOML syntax; bare words are strings)",
    )
    r.add_argument("--reference", choices=["float"], help="run the float twin of the firmware")
    sub.add_parser("defaults", help="print the default scenario as commented TOML")
    sub.add_parser("cordic-table", help="print the measured CORDIC accuracy per iteration count")
    return p


def main(argv=None):
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        if args.command == "run":
            from rdc.run import run_command

            return run_command(args.scenario, args.out, args.set, args.reference)
        if args.command == "defaults":
            from rdc.scenario import DEFAULT_SCENARIO_TEXT

            sys.stdout.write(DEFAULT_SCENARIO_TEXT)
            return 0
        if args.command == "cordic-table":
            from rdc.demo import cordic_table

            print(cordic_table())
            return 0
    except ScenarioError as e:
        print(f"rdc-emu: error: {e}", file=sys.stderr)
        return 2
    return 2


if __name__ == "__main__":
    sys.exit(main())
