"""``rdc-emu plot``: a figure (PNG) of a metric of a finished sweep (``rdc.exec.sweep_plot``)."""

import os
from pathlib import Path

# rdc.exec.sweep_plot.AGGREGATIONS (that module loads numpy: not imported for --help)
AGGREGATIONS = ("mean", "max", "p95")


def add_parser(sub, parents):
    """Add the ``plot`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser("plot", help="plot a metric of a finished sweep (PNG)")
    p.add_argument("dir", metavar="DIR", help="a sweep's output directory")
    p.add_argument(
        "--metric", required=True, metavar="M", help="the metric to plot (a results.csv column)"
    )
    p.add_argument(
        "--x",
        metavar="AXIS",
        help="the horizontal axis: a sweep axis (default: the first grid axis with more than "
        "one value, else the first axis)",
    )
    p.add_argument(
        "--y",
        metavar="AXIS",
        help="a second axis: a heat map (two grid axes), one line per value (a grid axis) or "
        "the colour (a random axis against a random --x)",
    )
    p.add_argument(
        "--where",
        action="append",
        default=[],
        metavar="AXIS=VALUE",
        help="fix another axis at one of its values instead of aggregating over it (repeatable)",
    )
    p.add_argument(
        "--agg",
        default="mean",
        choices=AGGREGATIONS,
        help="how the scenarios not on the plotted axes are aggregated (default: mean)",
    )
    p.add_argument("--bins", type=int, metavar="N", help="two random axes: heat map of N x N bins")
    p.add_argument("--png", metavar="FILE", help="output file (default DIR/plot-<metric>...png)")
    p.set_defaults(func=run)


def run(args):
    """``rdc-emu plot DIR --metric M [--x AXIS] [--y AXIS] [--where AXIS=VALUE ...]``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.errors import SweepError
    from rdc.exec.sweep_plot import plot_results
    from rdc.exec.sweep_store import read_results, sweep_from_dir

    out, metric, x, y, where, agg, png, bins = (
        args.dir,
        args.metric,
        args.x,
        args.y,
        args.where,
        args.agg,
        args.png,
        args.bins,
    )
    sweep = sweep_from_dir(out)
    table = read_results(out)
    if png is not None:
        parent = Path(png).resolve().parent
        if Path(png).suffix.lower() != ".png" or not parent.is_dir():
            state = "exists" if parent.is_dir() else "does not exist"
            raise SweepError(
                "--png",
                png,
                "a .png file name in an existing directory",
                f"must be a .png file in an existing directory ({parent} {state})",
            )
    parts = [metric, x, y, *where, agg if agg != "mean" else None, f"bins{bins}" if bins else None]
    tag = "-".join(str(k) for k in parts if k).replace(".", "_").replace("=", "_").replace("/", "_")
    path = Path(png) if png else Path(out) / f"plot-{tag}.png"
    if not os.access(path.resolve().parent, os.W_OK) or (
        path.exists() and not os.access(path, os.W_OK)
    ):
        raise SweepError(
            "--png",
            str(path),
            "a .png file in a directory this user may write",
            f"cannot be written ({path.resolve().parent} or the file is read-only); give "
            "--png a file in a writable directory",
        )
    try:
        p = plot_results(sweep, table, metric, x, y, where, agg, path, bins=bins)
    except OSError as e:  # the check above cannot see everything (root, read-only mounts)
        raise SweepError(
            "--png",
            str(path),
            "a .png file in a directory this user may write",
            f"cannot be written ({e.strerror or e}); give --png a file in a writable directory",
        ) from None
    print(f"rdc-emu plot -> {p}")
    return 0
