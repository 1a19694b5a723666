"""``rdc-emu defaults``: the default scenario as commented TOML on stdout."""

import sys


def add_parser(sub, parents):
    """Add the ``defaults`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser("defaults", help="print the default scenario as commented TOML")
    p.set_defaults(func=run)


def run(args):
    """Print ``rdc.scenario.DEFAULT_SCENARIO_TEXT``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.scenario import DEFAULT_SCENARIO_TEXT

    sys.stdout.write(DEFAULT_SCENARIO_TEXT)
    return 0
