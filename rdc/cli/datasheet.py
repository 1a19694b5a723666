"""``rdc-emu datasheet``: the converter's data-sheet figures measured
(``rdc.analysis.datasheet``, ``rdc.analysis.datasheet_report``), into ``datasheet.md``,
``datasheet.json`` and the figures, optionally beside a hardware RDC's column."""

import os


def add_parser(sub, parents):
    """Add the ``datasheet`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "datasheet",
        help="measure the converter's data-sheet figures (accuracy, Ka, tracking "
        "rate, settling, bandwidth, velocity noise), optionally beside a hardware RDC",
        parents=[parents.scenario, parents.out("out/datasheet")],
    )
    p.add_argument("--compare", metavar="PART", help="add a hardware RDC's column: ad2s1210")
    p.add_argument(
        "--match", metavar="PART", help="also measure the traditional RDC tuned to PART's loop"
    )
    p.set_defaults(func=run)


def _check(args):
    from rdc.analysis import ds_common
    from rdc.analysis.datasheet_report import PARTS
    from rdc.errors import ScenarioError

    def check(s):
        for option, value in (("--compare", args.compare), ("--match", args.match)):
            if value is not None and value not in PARTS:
                raise ScenarioError(option, value, "one of " + ", ".join(PARTS))
        ds_common.converter_scenario(s.scenario)  # refusals before anything is measured

    return check


def run(args, plan=None, processes=None):
    """``rdc-emu datasheet [SCENARIO] --out DIR [--compare PART] [--match PART]``;
    ``plan``, ``processes``: as :func:`rdc.analysis.datasheet.measure` (shorter runs for
    tests; default the full plan on all cores).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    plan : rdc.analysis.ds_common.Plan, optional
        The measurement plan (default: the full plan).
    processes : int, optional
        Worker processes (default: one per core).
    """
    from rdc.analysis import datasheet as ds
    from rdc.analysis.datasheet_report import build_datasheet, markdown, table, write_figures
    from rdc.cli import options
    from rdc.io.output import output_dir, write_json

    s = options.setup(args, _check(args))
    plan = ds.DEFAULT_PLAN if plan is None else plan
    obj, sheets = build_datasheet(s.scenario, args.compare, args.match, plan, processes)
    out_dir = args.out
    with output_dir(out_dir, "datasheet", args.force) as tmp:
        with open(os.path.join(tmp, "datasheet.md"), "w") as fh:
            fh.write(markdown(obj))
        write_json(os.path.join(tmp, "datasheet.json"), obj)
        write_figures(tmp, obj, sheets)
    print(f"rdc-emu datasheet ({obj['title']}) -> {out_dir}/  ({obj['runs']} runs, "
          f"{obj['wall_s']:.3g} s)\n")  # fmt: skip
    print(table(obj))
    return 0
