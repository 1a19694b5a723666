"""``rdc-emu capture``: the firmware run on a capture of a resolver's SIN and COS signals
(``rdc.analysis.capture``), into ``trace.npz``, ``summary.json`` and ``plot.png``."""

import os
import sys

MAP_HELP = "the capture's column names (CSV, NPZ) where not t, sin, cos, excitation, angle"
SCALE_HELP = "volts per unit of the capture's SIN, COS and excitation values (1)"


def add_parser(sub, parents):
    """Add the ``capture`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "capture",
        help="run the firmware on a captured SIN/COS (CSV, NPZ, WAV)",
        parents=[parents.settings, parents.out("out/capture")],
    )
    p.add_argument("file", nargs="?", metavar="FILE", help="the capture (CSV, NPZ or WAV)")
    p.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    p.add_argument(
        "--map",
        default="",
        metavar="sin=NAME,cos=NAME,excitation=NAME,angle=NAME,t=NAME",
        help=MAP_HELP,
    )
    p.add_argument("--scale", type=float, default=1.0, metavar="V_PER_UNIT", help=SCALE_HELP)
    p.add_argument("--write-example", metavar="DIR", help="write example captures into DIR")
    p.set_defaults(func=run)


def _check(args):
    """Read the capture; the capture."""
    from rdc.analysis.capture_io import parse_map, read_capture, refuse_input_inside

    def check(s):
        cap = read_capture(args.file, parse_map(args.map), args.scale)
        refuse_input_inside(args.file, args.out)
        return cap

    return check


def run(args):
    """``rdc-emu capture FILE [SCENARIO] --out DIR`` (or ``--write-example DIR``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    import numpy as np  # imported when the command runs, not for --help

    from firmware_model.registers import STATE_NAMES
    from rdc.analysis.capture import run_capture_checked, settle_s
    from rdc.analysis.capture_io import COLUMNS, write_examples
    from rdc.analysis.signals import angle_error_stats, harmonics_text
    from rdc.cli import options
    from rdc.errors import ScenarioError
    from rdc.io.output import output_dir, write_json
    from rdc.io.plots import capture_plot
    from rdc.scenario.firmware_map import compile_firmware

    path, out_dir = args.file, args.out
    if args.write_example is not None:
        options.refuse_inputs_inside_out(args)
        options.overrides(args)  # the overlays are read (and refused) as for a capture
        return write_examples(args.write_example, args.force)
    if path is None:
        raise ScenarioError("capture", "", "a capture file (CSV, NPZ or WAV) or --write-example")
    s = options.setup(args, _check(args))
    sc, cap = s.scenario, s.checked
    compiled = compile_firmware(sc)
    trace, regs, clip = run_capture_checked(cap, sc, compiled)
    pp = sc["resolver"]["pole_pairs"]
    stats = angle_error_stats(trace, pp, settle_s(trace)) if "angle" in cap else None
    summary = {
        "scenario": sc,
        "capture": {
            "file": str(path),
            "samples": int(cap["t"].size),
            "rate_hz": float((cap["t"].size - 1) / (cap["t"][-1] - cap["t"][0])),
            "columns": [c for c in COLUMNS if c in cap],
        },
        "gains": compiled.gains,
        "isr_count": int(regs.size),
        "angle_error": stats,
        "faults": int(regs["faults"][-1]),
        "clipping": {k: v for k, v in clip.items() if k != "text"},
    }
    with output_dir(out_dir, "capture", args.force) as tmp:
        arrays = dict(trace)
        for name in STATE_NAMES:
            arrays["reg_" + name] = regs[name]
        np.savez(os.path.join(tmp, "trace.npz"), **arrays)
        write_json(os.path.join(tmp, "summary.json"), summary)
        capture_plot(
            trace,
            regs,
            f"capture {os.path.basename(str(path))}: firmware {sc['firmware']['rdc']} RDC, "
            "open loop (no plant)",
            os.path.join(tmp, "plot.png"),
            settle_s(trace) if "angle" in cap else 0.0,
            pp,
        )
    print(f"rdc-emu capture -> {out_dir}/  ({regs.size} ISRs from {cap['t'].size} samples)")
    if stats is not None:
        print(
            f"  angle error (elec): rms {stats['rms_arcmin']:.3g} arcmin, "
            + harmonics_text(stats, "the capture after start-up")
        )
    if clip["clipped"]:  # the rule calibrate --capture refuses by
        print(
            f"rdc-emu capture: warning: {path} {clip['text']}; the estimates and the angle "
            "error are not the resolver's (summary.json: clipping)",
            file=sys.stderr,
        )
    return 0
