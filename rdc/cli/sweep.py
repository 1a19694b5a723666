"""``rdc-emu sweep``: every scenario of a sweep file (``rdc.exec.sweep``) into a resumable
store, on all cores or a Dask cluster; or one row's complete scenario."""

import os
import sys
import time

OUT_HELP = (
    "output directory (resumable store); required, except with --scenario INDEX "
    "(then the positional is the sweep's DIR)"
)


def add_parser(sub, parents):
    """Add the ``sweep`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "sweep",
        help="run a sweep file (grids x Monte Carlo) on all cores or a Dask cluster",
        description="Run every scenario of SWEEP.toml into --out DIR (resumable; --out is "
        "required), or print one row's scenario: rdc-emu sweep DIR --scenario INDEX.",
        parents=[
            parents.out(None, help=OUT_HELP, force_help="replace a different sweep in --out"),
            parents.firmware_c,
        ],
    )
    p.add_argument("target", metavar="SWEEP.toml|DIR", help="sweep file (or DIR with --scenario)")
    p.add_argument(
        "--workers", type=int, metavar="N", help="a local Dask cluster of N worker processes"
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler tcp://..")
    p.add_argument("--yes", action="store_true", help="allow more than 100,000 scenarios")
    p.add_argument(
        "--scenario", dest="index", type=int, metavar="INDEX", help="print row INDEX's scenario"
    )
    p.set_defaults(func=run)


def _check(args):
    """Load the sweep file; refuse a Dask cluster with --firmware-c.  The sweep."""
    from rdc.errors import SweepError
    from rdc.exec.sweep_parse import load_sweep

    def check(s):
        sweep = load_sweep(args.target)
        if args.firmware_c is not None and (args.workers is not None or args.scheduler is not None):
            raise SweepError(
                "--workers" if args.workers is not None else "--scheduler",
                args.workers if args.workers is not None else args.scheduler,
                "absent with --firmware-c",
                "--firmware-c runs on the local process pool only (the library is in this "
                "machine's cache and each run forks its own child process)",
            )
        return sweep

    return check


def run(args):
    """``rdc-emu sweep SWEEP.toml --out DIR`` or ``rdc-emu sweep DIR --scenario INDEX``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.cli import options
    from rdc.errors import SweepError
    from rdc.exec.sweep import print_scenario, run_sweep
    from rdc.io.output import refuse_inputs_inside

    if args.index is not None:
        sys.stdout.write(print_scenario(args.target, args.index))
        return 0
    out, workers, scheduler = args.out, args.workers, args.scheduler
    if args.cflags and args.firmware_c is None:
        raise SweepError(
            "--cflags",
            args.cflags,
            "absent without --firmware-c (the flags are for compiling its C sources)",
        )
    if out is None:
        raise SweepError("--out", None, "an output directory for the sweep")
    # --out is the sweep's own resumable store (rdc.exec.sweep.open_store), not an output set
    # the sweep file, its base scenario and the C sources: the store's --force deletes it
    refuse_inputs_inside(out, [args.target, *(args.firmware_c or [])])
    s = options.setup(args, _check(args), load=False, out=False)
    sweep = s.checked
    if sweep.base_path:  # relative to the sweep file
        refuse_inputs_inside(out, [os.path.join(os.path.dirname(args.target), sweep.base_path)])
    if s.firmware is not None:
        sweep.firmware = s.firmware

    def started(where):
        # run_sweep calls it once every refusal is behind (the settings, the scenarios, the
        # store, the scheduler's connection): a refused sweep prints its error alone
        print(
            f"rdc-emu sweep: {sweep.count} scenarios ({sweep.grid_size} grid points x "
            f"{sweep.samples} samples) on {where} -> {out}/",
            file=sys.stderr,
        )

    t0 = time.perf_counter()
    table = run_sweep(
        sweep,
        out,
        workers=workers,
        scheduler=scheduler,
        yes=args.yes,
        force=args.force,
        progress=sys.stderr,
        started=started,
    )
    wall = time.perf_counter() - t0
    print_table(table, sweep, out, wall)
    return 0


def print_table(table, sweep, out, wall):
    """The finished sweep's metrics: min, mean, max and missing count per column.

    Parameters
    ----------
    table : pyarrow.Table or list of dict
        The sweep's results.
    sweep : rdc.exec.sweep_spec.Sweep
        The sweep.
    out : pathlib.Path
        Its output directory.
    wall : float >= 0
        Wall time of the run [s].
    """
    from rdc.exec.sweep_run import selected_columns

    cols = [c for c in selected_columns(sweep.metrics) if c != "faults"]
    print(f"rdc-emu sweep -> {out}/  ({table.num_rows} scenarios, {wall:.1f} s)")
    w = max([len(c) for c in cols] + [6])
    print(f"  {'metric':<{w}}  {'min':>11} {'mean':>11} {'max':>11}  missing")
    for c in cols:
        vals = [v for v in table.column(c).to_pylist() if v is not None]
        miss = table.num_rows - len(vals)
        if vals:
            mean = sum(vals) / len(vals)
            print(f"  {c:<{w}}  {min(vals):>11.4g} {mean:>11.4g} {max(vals):>11.4g}  {miss}")
        else:
            print(f"  {c:<{w}}  {'-':>11} {'-':>11} {'-':>11}  {miss}")
    if "faults" in table.column_names:
        n_f = sum(1 for v in table.column("faults").to_pylist() if v)
        print(f"  scenarios with faults: {n_f}")
