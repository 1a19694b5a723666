"""The ``sweep`` and ``plot`` subcommands (argument parsing; ``rdc.cli`` adds them)."""


def add_parsers(sub):
    s = sub.add_parser(
        "sweep",
        help="run a sweep file (grids x Monte Carlo) on all cores or a Dask cluster",
        description="Run every scenario of SWEEP.toml into --out DIR (resumable), or print "
        "one row's scenario: rdc-emu sweep DIR --scenario INDEX.",
    )
    s.add_argument("target", metavar="SWEEP.toml|DIR", help="sweep file (or DIR with --scenario)")
    s.add_argument("--out", help="output directory (resumable store)")
    s.add_argument("--workers", type=int, help="a local Dask cluster of N worker processes")
    s.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler tcp://..")
    s.add_argument("--yes", action="store_true", help="allow more than 100,000 scenarios")
    s.add_argument("--force", action="store_true", help="replace a different sweep in --out")
    s.add_argument("--scenario", type=int, metavar="INDEX", help="print row INDEX's scenario")
    from rdc.cli import _add_firmware_c

    _add_firmware_c(s)
    p = sub.add_parser("plot", help="plot a metric of a finished sweep (PNG)")
    p.add_argument("dir", metavar="DIR", help="a sweep's output directory")
    p.add_argument("--metric", required=True, metavar="M")
    p.add_argument("--x", metavar="AXIS")
    p.add_argument("--y", metavar="AXIS")
    p.add_argument("--where", action="append", default=[], metavar="AXIS=VALUE")
    p.add_argument("--agg", default="mean", choices=("mean", "max", "p95"))
    p.add_argument("--bins", type=int, help="two random axes: heat map of N x N bins")
    p.add_argument("--png", metavar="FILE", help="output file (default DIR/plot-<metric>...png)")


def dispatch(args):
    """Run the parsed ``sweep``/``plot`` command; None if it is neither."""
    if args.command == "sweep":
        from rdc.exec.sweep import sweep_command

        return sweep_command(
            args.target,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            yes=args.yes,
            force=args.force,
            index=args.scenario,
            firmware_c=None if args.firmware_c is None else (args.firmware_c, args.isr_timeout),
            cflags=args.cflags,
        )
    if args.command == "plot":
        from rdc.exec.sweep_plot import plot_command

        return plot_command(
            args.dir, args.metric, args.x, args.y, args.where, args.agg, args.png, args.bins
        )
    return None
