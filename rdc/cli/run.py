"""``rdc-emu run``: one scenario, several scenario files, or a C ISR in the loop."""

import os


def add_parser(sub, parents):
    p = sub.add_parser(
        "run",
        help="run a scenario (default: 200 rpm velocity step, observer)",
        parents=[parents.settings, parents.out("out"), parents.firmware_c],
    )
    p.add_argument(
        "scenario",
        nargs="*",
        help="scenario TOML file (default: built-in); several files or directories of "
        "*.toml: each to DIR/<stem>/, plus DIR/summary.csv",
    )
    p.add_argument(
        "--keep-going", action="store_true", help="several files: run the good ones, list the bad"
    )
    p.add_argument("--reference", choices=["float"], help="run the float twin of the firmware")
    p.add_argument(
        "--export",
        action="append",
        default=[],
        choices=["mf4", "vcd", "csv", "parquet"],
        help="also write trace.npz as this format beside it (repeatable; rdc-emu export)",
    )
    p.set_defaults(func=run)


def _check_export(sc, export):
    """``--export`` needs a recorded trace."""
    from rdc.errors import ScenarioError

    if export and not sc["run"]["record"]:
        raise ScenarioError(
            "--export", export[0], "absent with run.record = false (no trace is written)"
        )


def run(args):
    """``rdc-emu run [SCENARIO ...]``: one scenario into ``--out``, or several (files or
    directories of ``*.toml``) into ``--out/<stem>/`` plus ``summary.csv``; with
    ``--firmware-c`` a C ISR (``rdc.sil``) instead of the model, one scenario only."""
    from rdc.cli import options
    from rdc.errors import ScenarioError
    from rdc.io.output import output_dir
    from rdc.io.summary import print_table, simulate_scenario, write_run

    paths = args.scenario
    several = len(paths) > 1 or (len(paths) == 1 and os.path.isdir(paths[0]))
    if args.firmware_c is not None:
        if several:
            raise ScenarioError(
                "--firmware-c", " ".join(args.firmware_c), "one scenario file per run"
            )
        if args.reference:
            raise ScenarioError("--reference", args.reference, "absent with --firmware-c")
    elif several:
        from rdc.exec.batch import run_files

        options.refuse_inputs_inside_out(args)
        rc = run_files(
            paths, args.out, options.overrides(args), args.reference, args.force, args.keep_going
        )
        if args.export:  # each member that has a trace (a failed one has none)
            from rdc.io.export import export_into

            for name in sorted(os.listdir(args.out)):
                if os.path.isfile(os.path.join(args.out, name, "trace.npz")):
                    export_into(os.path.join(args.out, name), args.export)
        return rc
    path = paths[0] if paths else None
    s = options.setup(args, lambda s: _check_export(s.scenario, args.export), path=path)
    model, result, summary = simulate_scenario(
        s.scenario, args.reference == "float", path, s.firmware
    )
    with output_dir(args.out, "run", args.force) as tmp:
        write_run(tmp, model, result, summary)
        if args.export:
            from rdc.io.export import export_into

            export_into(tmp, args.export)
    print_table(summary, args.out)
    return 0

