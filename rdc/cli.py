"""``rdc-emu``: the command-line interface (thin over the modules of ``rdc``)."""

import argparse
import sys

from rdc import __version__


def _build_parser():
    p = argparse.ArgumentParser(
        prog="rdc-emu",
        description="Bit-accurate emulator of a servo drive's software RDC and observer.",
    )
    p.add_argument("--version", action="version", version=f"rdc-emu {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.add_parser("run", help="run a scenario (for now: the CORDIC accuracy demo)")
    return p


def main(argv=None):
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if args.command == "run":
        from rdc.demo import cordic_table

        print(cordic_table())
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
