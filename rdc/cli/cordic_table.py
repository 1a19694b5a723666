"""``rdc-emu cordic-table``: the measured CORDIC accuracy per iteration count
(``rdc.analysis.cordic_table``)."""


def add_parser(sub, parents):
    p = sub.add_parser(
        "cordic-table", help="print the measured CORDIC accuracy per iteration count"
    )
    p.set_defaults(func=run)


def run(args):
    """Print the table."""
    from rdc.analysis.cordic_table import cordic_table

    print(cordic_table())
    return 0
