"""``rdc-emu export RUN_DIR --format mf4|vcd|csv|parquet``: a run's trace for drive and
FPGA engineers' viewers (``rdc.io.export``)."""

# rdc.io.export.FORMATS (tests/test_export.py keeps them in step): the writers are
# imported only when the command runs, so that the parser stays quick to build.
FORMATS = ("mf4", "vcd", "csv", "parquet")

_FORCE_HELP = "replace --out (and a VCD's .gtkw) if it exists"


def add_parser(subparsers, parents):
    """Add the ``export`` command to the ``rdc-emu`` sub-command parsers (``rdc.cli.parser``;
    it reads no scenario: ``parents`` unused).

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers.
    """
    e = subparsers.add_parser(
        "export",
        help="write a run's trace.npz as MDF4, VCD (+ GTKWave .gtkw), CSV or Parquet",
    )
    e.add_argument("run_dir", metavar="RUN_DIR", help="output of run, capture or a batch member")
    e.add_argument("--format", required=True, choices=list(FORMATS), help="file format")
    e.add_argument("--out", metavar="FILE", help="file to write (default RUN_DIR/trace.EXT)")
    e.add_argument(
        "--columns",
        metavar="NAME,...",
        help="trace.npz columns or groups plant, estimates, registers (default all)",
    )
    e.add_argument("--from", dest="t_from", type=float, metavar="S", help="first time [s]")
    e.add_argument("--to", dest="t_to", type=float, metavar="S", help="last time [s]")
    e.add_argument("--force", action="store_true", help=_FORCE_HELP)
    e.set_defaults(func=run)
    return e


def run(args):
    """Run ``rdc-emu export``; the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.io.export import export_run

    info = export_run(
        args.run_dir, args.format, args.out, args.columns, args.t_from, args.t_to, args.force
    )
    extra = f", timescale {info['timescale']}" if "timescale" in info else ""
    print(
        f"rdc-emu export -> {', '.join(info['paths'])}  ({info['rows']} rows, "
        f"{info['channels']} channels{extra})"
    )
    return 0
