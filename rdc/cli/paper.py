"""``rdc-emu paper``: the paper's claims C1-C7 measured (``rdc.analysis.paper``), into
``paper.json``, ``report.md`` and the figures; exit 1 when a claim fails."""

import os
import sys
import time

NO_FIRMWARE_C = (
    "paper does not run C firmware (no --firmware-c): it measures the built-in model's "
    "claims C1-C7; compare your ISR with the model with run --firmware-c and bode "
    "--firmware-c on the same scenario."
)


def add_parser(sub, parents):
    """Add the ``paper`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "paper",
        help="measure the paper's claims C1-C7; write a report",
        epilog=NO_FIRMWARE_C,
        parents=[parents.out("out/paper")],
    )
    p.set_defaults(func=run)


def run(args, stream=sys.stderr):
    """``rdc-emu paper --out DIR``: every claim, the sensor-path figures and the report;
    progress on ``stream`` (None: silent).  0 if every claim passed, else 1.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    stream : file-like or None
        Where the progress goes (None: silent).
    """
    from rdc.analysis.paper import report_markdown, short
    from rdc.analysis.paper_claims import CLAIMS, sensor_bodes
    from rdc.cli import options
    from rdc.errors import EXIT_CLAIM_FAILED, EXIT_OK
    from rdc.io.output import output_dir, write_json
    from rdc.progress import Progress

    options.setup(args, load=False)
    out_dir = args.out
    results = []
    t0 = time.perf_counter()
    with (
        output_dir(out_dir, "paper", args.force) as tmp,
        Progress(len(CLAIMS) + 1, "claim", stream) as bar,
    ):
        for fn in CLAIMS:
            bar.update(0, fn.__doc__.splitlines()[0])
            r = fn(tmp)
            results.extend(r if isinstance(r, tuple) else [r])
            bar.update(1)
        bar.update(0, "sensor-path Bode plots")
        sensor_bodes(tmp)
        bar.update(1)
        wall = time.perf_counter() - t0
        write_json(os.path.join(tmp, "paper.json"), {"claims": results, "wall_s": wall})
        with open(os.path.join(tmp, "report.md"), "w") as fh:
            fh.write(report_markdown(results, wall))
    print(f"rdc-emu paper -> {out_dir}/")
    for r in results:
        print(f"  {r['id']}  {'PASS' if r['passed'] else 'FAIL'}  {short(r['measured'])}")
    return EXIT_OK if all(r["passed"] for r in results) else EXIT_CLAIM_FAILED
