"""``rdc-emu cordic-table``: the measured CORDIC accuracy per iteration count
(``rdc.analysis.cordic_table``)."""


def add_parser(sub, parents):
    """Add the ``cordic-table`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "cordic-table", help="print the measured CORDIC accuracy per iteration count"
    )
    p.set_defaults(func=run)


def run(args):
    """Print the table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.analysis.cordic_table import cordic_table

    print(cordic_table())
    return 0
