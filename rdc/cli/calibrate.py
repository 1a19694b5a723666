"""``rdc-emu calibrate``: estimate the resolver compensation (``rdc.analysis.calibrate``)
from the envelope ellipse of a run or a capture, into ``calibration.toml`` (an overlay for
``--overlay``), ``calibration.json`` and with ``--apply`` ``calibration.png``."""

import os


def add_parser(sub, parents):
    """Add the ``calibrate`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "calibrate",
        help="estimate the resolver compensation (envelope ellipse)",
        parents=[parents.scenario, parents.out("out/calibrate")],
    )
    p.add_argument("--apply", action="store_true", help="re-run compensated; error before/after")
    p.add_argument("--capture", metavar="FILE", help="calibrate from a capture (rdc-emu capture)")
    p.add_argument(
        "--map",
        default="",
        metavar="sin=NAME,...",
        help="capture column names, e.g. sin=ch1,cos=ch2 (default: t, sin, cos, excitation, angle)",
    )
    p.add_argument(
        "--scale",
        type=float,
        default=1.0,
        metavar="V_PER_UNIT",
        help="volts per unit of the capture's SIN, COS and excitation values (1)",
    )
    p.set_defaults(func=run)


CAPTURE_ONLY = "a capture (--capture FILE); remove it or give the capture"


def _refuse_ignored(args, sc):
    """``--map``/``--scale`` without ``--capture``, and the settings calibrate sets itself
    (the run's length and recording, ``[motion]``, ``[command]``, ``[disturbance]``):
    ScenarioError (exit 2) naming them, not silently ignored."""
    from rdc.errors import ScenarioError
    from rdc.scenario.ignored import IGNORED_KEYS, refuse_ignored
    from rdc.scenario.schema import FIELDS

    if args.capture is None:
        if args.map:
            raise ScenarioError(
                "--map", args.map, "--capture FILE", reason=f"applies only to {CAPTURE_ONLY}"
            )
        if args.scale != 1.0:
            raise ScenarioError(
                "--scale", args.scale, "--capture FILE", reason=f"applies only to {CAPTURE_ONLY}"
            )
    why = (
        "it reads the motion from the capture"
        if args.capture is not None
        else "it runs its own slow constant-speed turns"
    )
    refuse_ignored(sc, IGNORED_KEYS["calibrate"], "calibrate", why)
    for section in ("motion", "command", "disturbance"):
        names = [f"{section}.{k}" for k in FIELDS[section]]
        refuse_ignored(sc, names, "calibrate", why)


def _check(args):
    """Read the capture (if any) and load the scenario calibrated on: ``(sc, capture)``."""
    from rdc import scenario as scn
    from rdc.analysis import calibrate as cal

    def check(s):
        path, ovr = args.scenario, s.overrides
        _refuse_ignored(args, s.scenario)
        if args.capture is not None:
            from rdc.analysis.capture_io import parse_map, read_capture, refuse_input_inside

            cap = read_capture(args.capture, parse_map(args.map), args.scale)
            sc = scn.load(path, [*ovr, *cal.neutral_overrides()])
            refuse_input_inside(args.capture, args.out)
            return sc, cap
        sc = scn.load(path, [*ovr, *cal.motion_overrides(s.scenario), *cal.neutral_overrides()])
        return sc, None

    return check


def run(args):
    """``rdc-emu calibrate [SCENARIO] --out DIR [--apply] [--capture FILE]``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    import numpy as np  # imported when the command runs, not for --help

    from rdc import scenario as scn
    from rdc.analysis import calibrate as cal
    from rdc.analysis.signals import angle_error_stats, harmonics_text
    from rdc.cli import options
    from rdc.io.output import output_dir, write_json

    path, out_dir, capture = args.scenario, args.out, args.capture
    s = options.setup(args, _check(args))
    overrides = s.overrides
    sc, cap = s.checked
    fit, settings, data = cal.estimate(sc, cap)
    pp = sc["resolver"]["pole_pairs"]
    report = {"estimates": fit, "firmware": settings, "source": capture or "scenario"}
    before = after = None
    if args.apply:
        applied = scn.load(
            path,
            [*overrides, *([] if cap else cal.motion_overrides(s.scenario))]
            + [("firmware", k, v) for k, v in settings.items()],
        )
        data2 = cal.measure(applied, cap)
        skip = data[5]
        if np.any(np.isfinite(data[1]["theta"])):
            before = angle_error_stats(data[1], pp, skip)
            after = angle_error_stats(data2[1], pp, skip)
            report["angle_error_before"] = before
            report["angle_error_after"] = after
    with output_dir(out_dir, "calibrate", args.force) as tmp:
        with open(os.path.join(tmp, "calibration.toml"), "w") as f:
            f.write(cal.settings_toml(settings))
        write_json(os.path.join(tmp, "calibration.json"), report)
        if before is not None:
            cal.figure(
                os.path.join(tmp, "calibration.png"),
                (data[2], data[1], pp),
                (data2[2], data2[1], pp),
                (before, after),
                skip,
                f"resolver calibration ({capture or 'scenario'}): angle error before and "
                "after the compensation",
            )
    print(f"rdc-emu calibrate -> {out_dir}/  calibration.toml, calibration.json")
    for k, v in settings.items():
        print(f"  firmware.{k} = {v:.6g}")
    print(f"  fit residual {fit['residual_rms']:.3g} FS over {fit['points']} ISRs")
    if before is not None and None in (before["h1_arcmin"], after["h1_arcmin"]):
        what = f"the {'capture' if cap else 'run'} after start-up"
        print("  angle error " + harmonics_text(before, what))
    elif before is not None:
        print(
            f"  angle error 1st / 2nd harmonic: {before['h1_arcmin']:.3g} / "
            f"{before['h2_arcmin']:.3g} arcmin -> {after['h1_arcmin']:.3g} / "
            f"{after['h2_arcmin']:.3g} arcmin (elec)"
        )
    return 0
