"""The ``rdc-emu`` argument parser: the top level and one subparser per command.

Every command is a module of ``rdc.cli`` (``COMMANDS``) with ``add_parser(subparsers,
parents)``, which declares its options and registers its ``run(args) -> int`` with
``set_defaults(func=...)``.  Those modules import nothing heavy at the top (the work's
modules are imported inside ``run``), so building the parser and ``rdc-emu --help`` load
no numba, numpy or matplotlib.
"""

import argparse
import sys

from rdc import __version__
from rdc.cli import (
    bench,
    bode,
    calibrate,
    capture,
    cordic_table,
    datasheet,
    defaults,
    export,
    paper,
    plot,
    ranges,
    run,
    sil_header,
    sweep,
    tune,
    vectors,
)
from rdc.cli.options import Parents

# The command modules, in the order ``rdc-emu --help`` lists them.
COMMANDS = (
    run,
    bode,
    tune,
    vectors,
    calibrate,
    capture,
    paper,
    datasheet,
    sweep,
    plot,
    ranges,
    export,
    sil_header,
    bench,
    defaults,
    cordic_table,
)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors print the usage and exit 2 (bad input)."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser():
    """The ``rdc-emu`` parser; a command without arguments is refused with its usage (exit
    2)."""
    p = Parser(
        prog="rdc-emu",
        description="Bit-accurate emulator of a servo drive's software RDC and observer.",
    )
    p.add_argument("--version", action="version", version=f"rdc-emu {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    parents = Parents()
    for command in COMMANDS:
        command.add_parser(sub, parents)
    return p


def parse_args(argv=None):
    """``argv`` (default ``sys.argv[1:]``) parsed by :func:`build_parser`.

    Parameters
    ----------
    argv : list of str, optional
        The command line without the program name.
    """
    return build_parser().parse_args(argv)
