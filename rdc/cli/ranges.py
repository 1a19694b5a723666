"""``rdc-emu ranges``: fixed-point range analysis of a scenario or of a finished sweep.

A scenario is run with ``run.ranges = true`` (``rdc.sim.ranges``); a sweep directory
(``rdc-emu sweep`` with ``[sweep] ranges = true``) is read back and its worst case over
every scenario taken (``rdc.analysis.ranges.worst_case``).  Writes ranges.md, ranges.json,
ranges.csv and bits.png (``rdc.io.ranges_report``) and prints the rows with the least
headroom.
"""

import json
import os
from pathlib import Path

from rdc.errors import ScenarioError

HELP = "fixed-point range of every register: min/max, headroom, bit histogram, proposal"


def add_parser(subparsers, parents):
    """The ``ranges`` sub-command's arguments (``rdc.cli.parser``).

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers.
    """
    p = subparsers.add_parser(
        "ranges", help=HELP, parents=[parents.settings, parents.out("out/ranges")]
    )
    p.add_argument(
        "scenario",
        nargs="?",
        metavar="SCENARIO | SWEEP_DIR",
        help="scenario TOML file (default: built-in) or a finished sweep directory",
    )
    p.add_argument(
        "--margin-bits",
        type=int,
        default=1,
        metavar="B",
        help="bits of headroom the proposal keeps above the observed range (1; 0..16)",
    )
    p.add_argument(
        "--word-length",
        type=int,
        metavar="W",
        help="also propose the fraction length that fits the range in W bits (8..64)",
    )
    p.add_argument(
        "--against",
        choices=["float"],
        help="run the float twin on the same ISR inputs (open loop) and report the "
        "differences per register and their cost in arcmin, rpm and A",
    )
    p.add_argument(
        "--budget",
        action="store_true",
        help="angle error and velocity noise by source (ADC, CORDIC, arithmetic)",
    )
    p.set_defaults(func=run)
    return p


def _is_sweep_dir(path):
    return path is not None and os.path.isdir(path)


def sweep_ranges(path):
    """``[(index, ranges)]`` of every scenario of the finished sweep in ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The sweep's output directory.
    """
    from rdc.exec.sweep_store import finished, sweep_from_dir  # imported on use (lazy command)

    d = Path(path)
    if not (d / "sweep.json").exists():
        raise ScenarioError("SWEEP_DIR", path, "a finished sweep directory (sweep.json)")
    count = json.loads((d / "sweep.json").read_text())["count"]
    rows = [r for rs in finished(d, count).values() for r in rs]
    if len(rows) != count or not (d / "results.csv").exists():
        raise ScenarioError(
            "SWEEP_DIR", path, "a finished sweep directory", f"holds {len(rows)} of {count} rows"
        )
    rows.sort(key=lambda r: r["index"])
    if any("ranges" not in r for r in rows):
        raise ScenarioError(
            "SWEEP_DIR",
            path,
            "a sweep recorded with ranges",
            "was recorded without ranges: run it again with [sweep] ranges = true",
        )
    sweep = sweep_from_dir(d)
    return [(r["index"], r["ranges"]) for r in rows], sweep


def run(args):
    """The command; returns the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    # the command's modules (numba, matplotlib behind them) imported on use
    from rdc import scenario as scn
    from rdc.analysis import ranges as ra
    from rdc.cli import options
    from rdc.io import ranges_report as rr
    from rdc.io.output import check_out_dir, output_dir
    from rdc.sim.driver import build, simulate

    ra.check_options(args.margin_bits, args.word_length)
    options.refuse_inputs_inside_out(args)
    settings = options.overrides(args)
    path = args.scenario
    if _is_sweep_dir(path):
        if settings:
            raise ScenarioError("--set", " ".join(args.set), "absent with a sweep directory")
        if args.against or args.budget:
            flag = "--against" if args.against else "--budget"
            raise ScenarioError(flag, args.against or True, "absent with a sweep directory")
        per, sweep = sweep_ranges(path)
        sc = sweep.scenario(0)
        compiled = build(sc).compiled
        data = ra.worst_case(per)
        title = f"Register ranges: worst case over the {len(per)} scenarios of {path}"
        notes = [
            f"ISRs: {data['isr_count']} over {len(per)} scenarios; min/max scenario: "
            f"`rdc-emu sweep {path} --scenario I` reproduces it. Clamps of scenario 0."
        ]
        against = None
        budget = None
    else:
        sc = scn.load(path, [*settings, "run.ranges=true"])
        if args.against:
            sc = scn.load(path, [*settings, "run.ranges=true", "run.decimate=1"])
        check_out_dir(args.out, args.force)
        model = build(sc)
        result = simulate(model, record_regs=bool(args.against), record_inputs=bool(args.against))
        compiled = model.compiled
        data = result.extra["ranges"]
        title = f"Register ranges: {path or 'default scenario'}"
        notes = [f"ISRs: {data['isr_count']} (full ISR rate)."]
        against = ra.against_float(result, compiled.scales) if args.against else None
        budget = None
        if args.budget:
            from rdc.io.summary import simulate_scenario

            budget = ra.budget(
                lambda ov: scn.load(path, [*settings, *ov]),
                lambda s, ref, gains="ideal": simulate_scenario(s, ref, path, gains=gains)[2][
                    "metrics"
                ],
            )
    check_out_dir(args.out, args.force)
    data = ra.with_clamps(data, compiled.params)
    rows = ra.table(data, compiled.scales, args.margin_bits, args.word_length)
    notes.append(
        f"Proposal: margin {args.margin_bits} bit(s)"
        + (f", word length {args.word_length} bits." if args.word_length else ".")
    )
    meta = {
        "source": path,
        "isr_count": data["isr_count"],
        "margin_bits": args.margin_bits,
        "word_length": args.word_length,
    }
    with output_dir(args.out, "ranges", args.force) as tmp:
        t = Path(tmp)
        (t / "ranges.md").write_text(rr.markdown(rows, title, notes, against))
        rr.write_json_file(t / "ranges.json", rows, meta, against)
        rr.write_csv(t / "ranges.csv", rows)
        rr.bits_plot(rows, title, t / "bits.png")
        if budget is not None:
            with open(t / "ranges.md", "a") as f:
                f.write(rr.budget_markdown(budget))
            data_json = json.loads((t / "ranges.json").read_text())
            data_json["budget"] = budget
            (t / "ranges.json").write_text(json.dumps(data_json, indent=1) + "\n")
            rr.budget_plot(budget, title, t / "budget.png")
    print(f"rdc-emu ranges -> {args.out}/  (least headroom first)")
    for r in ra.telling(rows):
        print(rr.fmt_row(r))
    if against:
        c = against["consequences"]
        print(
            f"  against float: angle {c['angle_error_arcmin_rms']:.3g} arcmin rms "
            f"({c['angle_error_arcmin_max']:.3g} max), velocity "
            f"{c['velocity_error_rpm_rms']:.3g} rpm rms, "
            f"current {c['current_error_a_rms']:.3g} A rms"
        )
    for r in budget or []:
        share = "-" if r["angle_share"] is None else f"{100 * r['angle_share']:.3g} %"
        print(f"  budget: {r['source']:<17} {r['setting']:<32} angle share {share}")
    return 0
