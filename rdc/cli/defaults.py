"""``rdc-emu defaults``: the default scenario as commented TOML on stdout."""

import sys


def add_parser(sub, parents):
    p = sub.add_parser("defaults", help="print the default scenario as commented TOML")
    p.set_defaults(func=run)


def run(args):
    """Print ``rdc.scenario.DEFAULT_SCENARIO_TEXT``."""
    from rdc.scenario import DEFAULT_SCENARIO_TEXT

    sys.stdout.write(DEFAULT_SCENARIO_TEXT)
    return 0
