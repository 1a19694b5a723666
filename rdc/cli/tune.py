"""``rdc-emu tune``: the velocity gain for the highest crossover at a phase margin, measured
through the emulator, into ``tune.json`` and ``tune.png``."""

import os

NO_FIRMWARE_C = (
    "tune does not run C firmware (no --firmware-c): it rescales the model's "
    "firmware.velocity_kvp and re-measures, but a C firmware keeps its own gains; measure its "
    "open loop with bode --response velocity-open --firmware-c and scale its gain by 1/|L| "
    "at the crossover you want."
)


def add_parser(sub, parents):
    """Add the ``tune`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "tune",
        help="velocity gain for the highest crossover at a phase margin",
        epilog=NO_FIRMWARE_C,
        parents=[parents.scenario, parents.out("out/tune")],
    )
    p.add_argument(
        "--phase-margin",
        type=float,
        required=True,
        metavar="DEG",
        help="phase margin of the velocity loop to tune for [deg], 0 < DEG < 90",
    )
    p.set_defaults(func=run)


def _check(args):
    from rdc.analysis.bode import refuse_ignored_settings
    from rdc.errors import ScenarioError

    def check(s):
        if not (0 < args.phase_margin < 90):
            raise ScenarioError("--phase-margin", args.phase_margin, "0 < degrees < 90")
        refuse_ignored_settings(s.scenario, "velocity-open", "tune")

    return check


def run(args):
    """``rdc-emu tune [SCENARIO] --phase-margin DEG``: tune, write, print the result.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.analysis import loop_models as lm
    from rdc.analysis import margins as mg
    from rdc.analysis import tuning
    from rdc.cli import options
    from rdc.cli.bode import fmt_or as _f
    from rdc.cli.bode import progress_bar
    from rdc.io.output import output_dir, write_json
    from rdc.io.plots import bode_plot
    from rdc.sim.driver import build

    s = options.setup(args, _check(args))
    sc, phase_margin = s.scenario, args.phase_margin
    gains = build(sc).compiled.gains  # validates before measuring
    r = tuning.tune_velocity_gain(
        sc, phase_margin, progress=progress_bar(options.progress_stream())
    )
    keys = ("kvp", "crossover_hz", "phase_margin_deg", "measured", "analytic", "at_rest")
    res = {k: r[k] for k in keys}
    res["rdc"] = sc["firmware"]["rdc"]
    res["velocity_kvi"] = sc["firmware"]["velocity_kvi"]
    g = dict(gains)
    g["velocity_kvp"] = r["kvp"]
    la, _, _ = lm.velocity_loop_model(sc, r["f"], g)
    with output_dir(args.out, "tune", args.force) as tmp:
        write_json(os.path.join(tmp, "tune.json"), res)
        bode_plot(
            r["f"],
            [
                ("open loop at the scenario's KVP", r["f"], r["L0"], "o-", r["reliable0"]),
                (f"open loop at KVP = {r['kvp']:.4g} A s/rad", r["f"], r["L"], "s-", r["reliable"]),
                ("analytic model at the tuned KVP", la, "--"),
            ],
            f"velocity open loop, {sc['firmware']['rdc']} RDC: tuned for "
            f"{phase_margin:g} deg phase margin",
            os.path.join(tmp, "tune.png"),
            marks=mg.margin_marks(r["f"], r["L"], r["reliable"]),
        )
    m, a, q = r["measured"], r["analytic"], r["at_rest"]
    print(
        f"rdc-emu tune ({sc['firmware']['rdc']} RDC, phase margin {phase_margin:g} deg) "
        f"-> {args.out}/"
    )
    print(
        f"  velocity_kvp        {r['kvp']:.4g} A s/rad  (velocity_kvi {res['velocity_kvi']:g} 1/s)"
    )
    print(
        f"  crossover           {r['crossover_hz']:.4g} Hz predicted, "
        f"{_f(m['crossover_hz'])} Hz measured, {_f(a['crossover_hz'])} Hz analytic"
    )
    print(
        f"  phase margin        {_f(m['phase_margin_deg'], '.3g')} deg measured, "
        f"{_f(a['phase_margin_deg'], '.3g')} deg analytic"
    )
    gm_m = _f(m["gain_margin_db"], ".3g", f"not reached below {m['reliable_up_to_hz']:.4g} Hz")
    print(f"  gain margin         {gm_m} (measured), {_f(a['gain_margin_db'], '.3g')} dB analytic")
    print(
        f"  at rest             speed noise {q['speed_noise_rpm_rms']:.3g} rpm rms, "
        f"{q['current_limit_events']} ISRs at the current limit in 0.1 s"
    )
    return 0
