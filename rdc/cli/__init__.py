"""``rdc-emu``: the command-line interface (thin over the modules of ``rdc``).

Exit codes: 0 success, 1 ``paper``: a claim failed, 2 bad input (the message names the key,
the value and what is allowed; nothing is written), 3 the C firmware of ``--firmware-c``
crashed or hung (the message names the ISR; nothing is written), 130 interrupted by SIGINT
(Ctrl-C), 143 terminated by SIGTERM (``128 + signal``, the shell's convention).  Interrupted or
terminated, a command removes its temporary output and leaves ``--out`` as it was.

Output directories follow one rule for every command: ``rdc.io.output`` (the whole set is
replaced atomically; a foreign non-empty directory needs ``--force``).
"""

import argparse
import os
import sys

from rdc import __version__
from rdc.io.output import Interrupted, signals_raise
from rdc.scenario import ScenarioError
from rdc.sil import FirmwareCrash

_FORCE_HELP = "replace --out even if it holds files not written by rdc-emu (they are deleted)"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser():
    p = _Parser(
        prog="rdc-emu",
        description="Bit-accurate emulator of a servo drive's software RDC and observer.",
    )
    p.add_argument("--version", action="version", version=f"rdc-emu {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    r = sub.add_parser("run", help="run a scenario (default: 200 rpm velocity step, observer)")
    r.add_argument(
        "scenario",
        nargs="*",
        help="scenario TOML file (default: built-in); several files or directories of "
        "*.toml: each to DIR/<stem>/, plus DIR/summary.csv",
    )
    r.add_argument("--out", default="out", help="output directory (default: out)")
    r.add_argument(
        "--keep-going", action="store_true", help="several files: run the good ones, list the bad"
    )
    r.add_argument("--force", action="store_true", help=_FORCE_HELP)
    r.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a scenario value (TOML syntax; bare words are strings)",
    )
    r.add_argument("--reference", choices=["float"], help="run the float twin of the firmware")
    _add_firmware_c(r)
    r.add_argument(
        "--export",
        action="append",
        default=[],
        choices=["mf4", "vcd", "csv", "parquet"],
        help="also write trace.npz as this format beside it (repeatable; rdc-emu export)",
    )
    b = sub.add_parser("bode", help="measure a frequency response through the emulator")
    b.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    b.add_argument(
        "--response",
        required=True,
        metavar="R",
        help="sensor-position | sensor-velocity | velocity-closed | velocity-open | stiffness "
        "| velocity-estimate",
    )
    b.add_argument("--from", dest="f_from", type=float, default=10.0, help="[Hz] (10)")
    b.add_argument("--to", dest="f_to", type=float, default=2000.0, help="[Hz] (2000)")
    b.add_argument("--points", type=int, default=30, help="frequencies, log spaced (30; 2..500)")
    b.add_argument(
        "--yes", action="store_true", help="run even if the estimated time exceeds the limit"
    )
    b.add_argument("--out", default="out/bode", help="output directory (out/bode)")
    b.add_argument("--force", action="store_true", help=_FORCE_HELP)
    b.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    _add_firmware_c(b)
    t = sub.add_parser("tune", help="velocity gain for the highest crossover at a phase margin")
    t.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    t.add_argument("--phase-margin", type=float, required=True, metavar="DEG")
    t.add_argument("--out", default="out/tune", help="output directory (out/tune)")
    t.add_argument("--force", action="store_true", help=_FORCE_HELP)
    t.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    _add_firmware_c(t)
    v = sub.add_parser(
        "vectors",
        help="golden vectors: a closed-loop run's firmware inputs "
        "and every register after every ISR, for replay against a C build",
    )
    v.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    v.add_argument("--out", default="out/vectors", help="output directory (out/vectors)")
    v.add_argument("--force", action="store_true", help=_FORCE_HELP)
    v.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    _add_firmware_c(v)
    c = sub.add_parser("calibrate", help="estimate the resolver compensation (envelope ellipse)")
    c.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    c.add_argument("--out", default="out/calibrate", help="output directory (out/calibrate)")
    c.add_argument("--apply", action="store_true", help="re-run compensated; error before/after")
    c.add_argument("--capture", metavar="FILE", help="calibrate from a capture (rdc-emu capture)")
    c.add_argument("--map", default="", metavar="sin=NAME,...", help="capture column names")
    c.add_argument("--scale", type=float, default=1.0, metavar="V_PER_UNIT")
    c.add_argument("--force", action="store_true", help=_FORCE_HELP)
    c.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    cp = sub.add_parser("capture", help="run the firmware on a captured SIN/COS (CSV, NPZ, WAV)")
    cp.add_argument("file", nargs="?", metavar="FILE", help="the capture")
    cp.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    cp.add_argument("--out", default="out/capture", help="output directory (out/capture)")
    cp.add_argument(
        "--map", default="", metavar="sin=NAME,cos=NAME,excitation=NAME,angle=NAME,t=NAME"
    )
    cp.add_argument("--scale", type=float, default=1.0, metavar="V_PER_UNIT")
    cp.add_argument("--write-example", metavar="DIR", help="write example captures into DIR")
    cp.add_argument("--force", action="store_true", help=_FORCE_HELP)
    cp.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    pa = sub.add_parser("paper", help="measure the paper's claims C1-C7; write a report")
    pa.add_argument("--out", default="out/paper", help="output directory (out/paper)")
    pa.add_argument("--force", action="store_true", help=_FORCE_HELP)
    _add_firmware_c(pa)
    ds = sub.add_parser(
        "datasheet",
        help="measure the converter's data-sheet figures (accuracy, Ka, tracking "
        "rate, settling, bandwidth, velocity noise), optionally beside a hardware RDC",
    )
    ds.add_argument("scenario", nargs="?", help="scenario TOML file (default: built-in)")
    ds.add_argument("--out", default="out/datasheet", help="output directory (out/datasheet)")
    ds.add_argument("--compare", metavar="PART", help="add a hardware RDC's column: ad2s1210")
    ds.add_argument(
        "--match", metavar="PART", help="also measure the traditional RDC tuned to PART's loop"
    )
    ds.add_argument("--force", action="store_true", help=_FORCE_HELP)
    ds.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    from rdc.cli.sweep import add_parsers

    add_parsers(sub)
    from rdc.cli import export

    export.add_parser(sub)
    h = sub.add_parser("sil-header", help="write the C ISR ABI rdc_sil.h and example_isr.c")
    h.add_argument("scenario", nargs="?", help="scenario whose parameters example_isr.c holds")
    h.add_argument("--out", default="out/sil", help="output directory (out/sil)")
    h.add_argument("--force", action="store_true", help=_FORCE_HELP)
    h.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    for cmd in (r, b, t, v, c, cp, ds, h):  # every command that takes a scenario
        cmd.add_argument(
            "--overlay",
            action="append",
            default=[],
            metavar="FILE",
            help="TOML applied on top of the scenario (repeatable, later wins; --set wins)",
        )
    be = sub.add_parser("bench", help="ISRs/s and real-time factor of the default scenario here")
    be.add_argument("--json", action="store_true", help="print JSON")
    sub.add_parser("defaults", help="print the default scenario as commented TOML")
    sub.add_parser("cordic-table", help="print the measured CORDIC accuracy per iteration count")
    return p


def _add_firmware_c(p):
    """--firmware-c, --cflags, --isr-timeout: a C ISR (rdc_sil.h) instead of the model."""
    p.add_argument(
        "--firmware-c",
        nargs="+",
        metavar="FILE",
        help="C sources (or one prebuilt .so) of an ISR written against rdc_sil.h "
        "(rdc-emu sil-header), run in the closed loop instead of the model",
    )
    p.add_argument("--cflags", default="", help='extra compiler flags, e.g. --cflags="-O3"')
    p.add_argument(
        "--isr-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="kill the firmware when one ISR takes longer than S seconds (10)",
    )


def _firmware_c(args):
    files = getattr(args, "firmware_c", None)
    return None if files is None else (files, args.isr_timeout)


# Commands that take --firmware-c only to refuse it, and why: what they compute belongs
# to the built-in model (its registers, its gain keys, its claims).
_NO_FIRMWARE_C = {
    "tune": "it rescales the model's firmware.velocity_kvp and re-measures, but a C "
    "firmware keeps its own gains; measure its open loop with bode --response "
    "velocity-open --firmware-c and scale its gain by 1/|L| at the crossover you want",
    "vectors": "it records the model's registers as the reference a C build is "
    "replayed against (build/replay); run your ISR in the loop with run --firmware-c",
    "paper": "it measures the built-in model's claims C1-C7; compare your ISR with "
    "the model with run --firmware-c and bode --firmware-c on the same scenario",
}


def _refuse_firmware_c(args):
    if getattr(args, "firmware_c", None) is not None and args.command in _NO_FIRMWARE_C:
        raise ScenarioError(
            "--firmware-c",
            " ".join(args.firmware_c),
            "absent for " + args.command,
            f"{args.command} does not run C firmware: {_NO_FIRMWARE_C[args.command]}",
        )


def _stream():
    return sys.stderr if sys.stderr.isatty() else None


def main(argv=None):
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        with signals_raise():
            return _dispatch(args)
    except ScenarioError as e:
        print(f"rdc-emu: error: {e}", file=sys.stderr)
        return 2
    except FirmwareCrash as e:
        print(f"rdc-emu: error: {e}; nothing written", file=sys.stderr)
        return e.exit_code
    except BrokenPipeError:  # stdout closed early (``| head``): not an error of ours
        sys.stderr.close()
        return 0
    except Interrupted as e:
        out = getattr(args, "out", None)
        kept = f"; {out} left as it was" if out else ""
        print(f"rdc-emu: {e.args[0]}: stopped, temporary output removed{kept}", file=sys.stderr)
        return 128 + e.signum


def _inputs(args):
    """The input files a command reads (scenarios, overlays, captures)."""
    out = []
    for name in ("scenario", "overlay", "file", "capture"):
        v = getattr(args, name, None)
        out += v if isinstance(v, list) else [v] if isinstance(v, str) else []
    files = []
    for p in out:
        if os.path.isdir(p):  # a directory of scenarios (rdc-emu run DIR/)
            files += [os.path.join(p, f) for f in os.listdir(p) if f.endswith(".toml")]
        else:
            files.append(p)
    return files


def _dispatch(args):
    _refuse_firmware_c(args)
    out = getattr(args, "out", None)
    if out and args.command != "sweep":  # a sweep's --out is its own resumable store
        from rdc.io.output import refuse_inputs_inside

        refuse_inputs_inside(out, _inputs(args))
    if getattr(args, "overlay", None):
        from rdc.scenario import overlay_overrides

        args.set = [*overlay_overrides(args.overlay), *args.set]
    if args.command == "calibrate":
        from rdc.analysis.calibrate import calibrate_command

        return calibrate_command(
            args.scenario,
            args.out,
            args.set,
            args.apply,
            args.capture,
            args.map,
            args.scale,
            args.force,
        )
    if args.command == "capture":
        from rdc.analysis.capture import capture_command

        return capture_command(
            args.file,
            args.scenario,
            args.out,
            args.map,
            args.scale,
            args.set,
            args.force,
            args.write_example,
        )
    if args.command == "run":
        from rdc.cli.run import run_command

        return run_command(
            args.scenario,
            args.out,
            args.set,
            args.reference,
            args.force,
            args.keep_going,
            _firmware_c(args),
            args.cflags,
            args.export,
        )
    if args.command == "bode":
        from rdc.analysis.bode import bode_command

        return bode_command(
            args.scenario,
            args.response,
            args.f_from,
            args.f_to,
            args.points,
            args.out,
            args.set,
            progress=_stream(),
            force=args.force,
            yes=args.yes,
            firmware_c=_firmware_c(args),
            cflags=args.cflags,
        )
    if args.command == "tune":
        from rdc.analysis.bode import tune_command

        return tune_command(
            args.scenario,
            args.phase_margin,
            args.out,
            args.set,
            progress=_stream(),
            force=args.force,
        )
    if args.command == "vectors":
        from rdc.io.vectors import vectors_command

        return vectors_command(args.scenario, args.out, args.set, force=args.force)
    if args.command == "paper":
        from rdc.analysis.paper import run_paper

        return run_paper(args.out, force=args.force)
    if args.command == "datasheet":
        from rdc.analysis.datasheet_report import datasheet_command

        return datasheet_command(
            args.scenario, args.out, args.set, args.compare, args.match, force=args.force
        )
    if args.command in ("sweep", "plot"):
        from rdc.cli.sweep import dispatch

        return dispatch(args)
    if args.command == "sil-header":
        from rdc.sil.header import header_command

        return header_command(args.scenario, args.out, args.set, force=args.force)
    if args.command == "export":
        from rdc.cli.export import run

        return run(args)
    if args.command == "bench":
        from rdc.analysis.bench import bench_command

        return bench_command(args.json)
    if args.command == "defaults":
        from rdc.scenario import DEFAULT_SCENARIO_TEXT

        sys.stdout.write(DEFAULT_SCENARIO_TEXT)
        return 0
    if args.command == "cordic-table":
        from rdc.analysis.cordic_table import cordic_table

        print(cordic_table())
        return 0
    return 2
