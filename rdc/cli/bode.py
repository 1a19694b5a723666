"""``rdc-emu bode``: a frequency response measured through the emulator (sine dwell), with
the analytic overlays, into ``bode.csv``, ``bode.json`` and ``bode.png``."""

import csv
import math
import os

RESPONSE_HELP = (
    "what to measure (output / input): sensor-position p_est/theta and sensor-velocity "
    "v_est/omega under prescribed sine motion (dynamometer); velocity-closed omega/v_cmd "
    "and velocity-open (the open velocity loop L, with crossover and margins) under a sine "
    "velocity command; stiffness T_D/omega [Nm s/rad] under a sine load torque; "
    "velocity-estimate v_est/omega in closed loop (the velocity feedback's lag in operation)"
)


def add_parser(sub, parents):
    """Add the ``bode`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "bode",
        help="measure a frequency response through the emulator",
        parents=[parents.scenario, parents.out("out/bode"), parents.firmware_c],
    )
    p.add_argument("--response", required=True, metavar="R", help=RESPONSE_HELP)
    p.add_argument(
        "--from",
        dest="f_from",
        type=float,
        default=10.0,
        metavar="HZ",
        help="lowest frequency [Hz] (10)",
    )
    p.add_argument(
        "--to",
        dest="f_to",
        type=float,
        default=2000.0,
        metavar="HZ",
        help="highest frequency [Hz] (2000)",
    )
    p.add_argument(
        "--points", type=int, default=30, metavar="N", help="frequencies, log spaced (30; 2..500)"
    )
    p.add_argument(
        "--yes", action="store_true", help="run even if the estimated time exceeds the limit"
    )
    p.set_defaults(func=run)


def progress_bar(stream):
    """A ``progress(done, total)`` callback drawing ``rdc.progress.Progress`` (a bar of
    measured frequencies) on ``stream``.

    Parameters
    ----------
    stream : file-like
        Where the bar is drawn (a terminal: redrawn in place).
    """
    from rdc.progress import Progress

    state = {}

    def show(done, total):
        bar = state.get("bar")
        if bar is None:
            bar = state["bar"] = Progress(total, "frequency", stream)
        bar.update(done - state.get("done", 0))
        state["done"] = done
        if done >= total:
            bar.close()
            state.clear()

    return show


def fmt_or(v, spec=".4g", none="-"):
    """``v`` formatted with ``spec``, or ``none`` when it is None.

    Parameters
    ----------
    v : float or None
        The value.
    spec : str
        A format specification.
    none : str
        The text for None.
    """
    return none if v is None else format(v, spec)


def _why_absent(key, value, marks):
    """Why a margin is absent (``-``): no 0 dB or no -180 deg crossing below the highest
    reliable frequency; empty when it is there."""
    if value is not None or marks is None or marks["measured_to_hz"] is None:
        return ""
    top = f"{marks['measured_to_hz']:.4g} Hz"
    if key == "gain_margin_db":
        return f"  (no phase crossover, -180 deg, in the measured range: up to {top})"
    if key in ("crossover_hz", "phase_margin_deg"):
        return f"  (no 0 dB crossing in the measured range: up to {top})"
    return ""


def _check(args):
    """The refusals of ``rdc-emu bode`` on the loaded scenario; the frequencies and the
    model's gains."""
    import numpy as np  # imported when the command runs, not for --help

    from rdc.analysis import bode as bd
    from rdc.analysis import freqresp as fr
    from rdc.errors import ScenarioError
    from rdc.sim.driver import build

    def check(s):
        sc = s.scenario
        if args.response not in fr.RESPONSES:
            raise ScenarioError("--response", args.response, f"one of {', '.join(fr.RESPONSES)}")
        if not (2 <= args.points <= bd.POINTS_MAX):
            raise ScenarioError("--points", args.points, f"an integer in 2..{bd.POINTS_MAX}")
        f_from, f_to = args.f_from, args.f_to
        nyquist = sc["run"]["isr_hz"] / 2
        f_min = bd.lowest_from_hz()
        if not (math.isfinite(f_from) and f_min <= f_from < nyquist):
            raise ScenarioError(
                "--from",
                f_from,
                f"a frequency in {f_min:.3g}..{nyquist:g} Hz (isr_hz/2, exclusive); below "
                f"{f_min:.3g} Hz one dwell would last more than {bd.MAX_DWELL_S:g} s",
            )
        if not (math.isfinite(f_to) and f_from < f_to < nyquist):
            raise ScenarioError(
                "--to", f_to, f"a frequency above --from = {f_from:g} Hz and below {nyquist:g} Hz"
            )
        bd.refuse_ignored_settings(sc, args.response, "bode")
        f = np.geomspace(f_from, f_to, args.points)
        bd.check_estimate(f, sc["run"]["isr_hz"], args.yes)
        return f, build(sc).compiled.gains  # validates before measuring

    return check


def run(args):
    """``rdc-emu bode [SCENARIO] --response R``: measure, write, print the margins.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from rdc.analysis import freqresp as fr
    from rdc.analysis import margins as mg
    from rdc.analysis.bode import analytic_overlays
    from rdc.cli import options
    from rdc.io.output import output_dir, write_json
    from rdc.io.plots import bode_plot

    s = options.setup(args, _check(args))
    sc, firmware, response, out_dir = s.scenario, s.firmware, args.response, args.out
    f, gains = s.checked
    progress = progress_bar(options.progress_stream())
    r = fr.measure(sc, response, f, progress=progress, check=True, firmware=firmware)
    h, ok = r["h"], r["reliable"]
    info = {
        "response": response,
        "estimator": "sine dwell, least-squares fit per frequency; each point measured "
        "again at half the excitation: reliable if the response changes by <= 25 % and the "
        "rotor's oscillation spans >= 1 ADC code",
        "f_hz": f.tolist(),
        "mag_db": mg.db(h).tolist(),
        "phase_deg": mg.phase_deg(h).tolist(),
        "rel_change_at_half_excitation": r["rel_err"].tolist(),
        "rotor_motion_adc_codes": r["motion_codes"].tolist(),
        "reliable": ok.tolist(),
    }
    name = {"stiffness": "T_D / omega (dB re 1 Nm s/rad)"}.get(response, "measured (emulator)")
    curves = [(name, f, h, "o-", ok)]
    for label, ha in analytic_overlays(sc, response, f, gains):
        curves.append((label, ha, "--"))
        info.setdefault("analytic", {})[label] = {
            "mag_db": mg.db(ha).tolist(),
            "phase_deg": mg.phase_deg(ha).tolist(),
        }
    marks = None
    if response == "velocity-open":
        fc, pm, gm = mg.margins(f, h, ok)
        info.update(crossover_hz=fc, phase_margin_deg=pm, gain_margin_db=gm)
        marks = mg.margin_marks(f, h, ok)
    if "h2" in r:
        info["td_est_over_td_mag_db"] = mg.db(r["h2"]).tolist()
        info["td_est_over_td_phase_deg"] = mg.phase_deg(r["h2"]).tolist()
        curves.append(("td_est / td (dB re 1)", f, r["h2"], "s-", ok))
    if response.startswith("sensor") or response in ("velocity-closed", "velocity-estimate"):
        info["minus_3db_hz"] = mg.minus_3db_hz(f[ok], h[ok]) if ok.sum() >= 2 else None
    info["gains"] = gains
    title = (
        f"{response}: {sc['firmware']['rdc']} RDC, bandwidth {sc['firmware']['bandwidth_hz']:g} Hz"
    )
    if firmware is not None:
        info["firmware_c"] = firmware.summary()
        names = ", ".join(os.path.basename(p) for p in firmware.sources)
        title = f"{response}: C firmware {names} (analytic overlays: the model's gains)"
    with output_dir(out_dir, "bode", args.force) as tmp:
        with open(os.path.join(tmp, "bode.csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(
                ["f_hz", "mag_db", "phase_deg", "reliable"]
                + (["h2_mag_db", "h2_phase_deg"] if "h2" in r else [])
            )
            for i in range(len(f)):
                row = [
                    f"{f[i]:.6g}",
                    f"{info['mag_db'][i]:.6g}",
                    f"{info['phase_deg'][i]:.6g}",
                    int(ok[i]),
                ]
                if "h2" in r:
                    row += [
                        f"{info['td_est_over_td_mag_db'][i]:.6g}",
                        f"{info['td_est_over_td_phase_deg'][i]:.6g}",
                    ]
                w.writerow(row)
        write_json(os.path.join(tmp, "bode.json"), info)
        ylabel = "magnitude [dB]" if response != "stiffness" else "magnitude [dB] (see legend)"
        bode_plot(f, curves, title, os.path.join(tmp, "bode.png"), ylabel=ylabel, marks=marks)
    print(f"rdc-emu bode {response} -> {out_dir}/")
    for k in ("minus_3db_hz", "crossover_hz", "phase_margin_deg", "gain_margin_db"):
        if k in info:
            print(f"  {k:<18} {fmt_or(info[k])}{_why_absent(k, info[k], marks)}")
    n_bad = int((~ok).sum())
    if n_bad:
        print(
            f"  {n_bad} of {len(f)} points unreliable (quantisation-limited; hollow in the "
            "plot, excluded from the margins)"
        )
    return 0
