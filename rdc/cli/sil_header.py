"""``rdc-emu sil-header``: the C ISR ABI ``rdc_sil.h`` and the scenario's ``example_isr.c``
(``rdc.sil.header``), for ``--firmware-c``."""


def add_parser(sub, parents):
    """Add the ``sil-header`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "sil-header",
        help="write the C ISR ABI rdc_sil.h and example_isr.c",
        parents=[parents.settings, parents.out("out/sil")],
    )
    p.add_argument("scenario", nargs="?", help="scenario whose parameters example_isr.c holds")
    p.set_defaults(func=run)


def run(args):
    """``rdc-emu sil-header [SCENARIO] --out DIR``: rdc_sil.h and the scenario's
    example_isr.c into DIR (the output rule of ``rdc.io.output``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.cli import options
    from rdc.io.output import output_dir
    from rdc.sil.header import write_header
    from rdc.sim.driver import build

    path, out_dir = args.scenario, args.out
    s = options.setup(args)
    model = build(s.scenario)
    with output_dir(out_dir, "sil-header", args.force) as tmp:
        write_header(tmp, model.compiled, path or "<default>")
    print(f"rdc-emu sil-header -> {out_dir}/rdc_sil.h, {out_dir}/example_isr.c")
    print(f"  rdc-emu run {path or ''} --firmware-c {out_dir}/example_isr.c".replace("  --", " --"))
    return 0
