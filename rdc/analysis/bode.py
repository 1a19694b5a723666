"""``rdc-emu bode`` and ``rdc-emu tune``: measured frequency responses with analytic overlays."""

import csv
import math
import os

import numpy as np

from rdc import scenario as scn
from rdc.analysis import freqresp as fr
from rdc.analysis import loop_models as lm
from rdc.analysis import margins as mg
from rdc.analysis import tuning
from rdc.io.output import IGNORED_KEYS, check_out_dir, output_dir, refuse_ignored, write_json
from rdc.io.plots import bode_plot
from rdc.progress import Progress
from rdc.scenario.schema import FIELDS
from rdc.sim.driver import build


def _bar(stream):
    """A ``progress(done, total)`` callback drawing ``rdc.progress.Progress`` on ``stream``."""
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


def analytic_overlays(sc, response, f, g):
    """(label, h) curves from the quantised gains ``g``, where an analytic form exists."""
    isr = sc["run"]["isr_hz"]
    out = []
    if response == "sensor-position":
        kii = g["kii"] if sc["firmware"]["rdc"] == "observer" else 0.0
        name = "equation (1)" if not kii else "third-order observer form"
        h1 = lm.eq1_response(f, g["kp"], g["ki"], kii)
        out.append((f"{name}, continuous (python-control)", h1))
        tau = lm.eq1_delay_s(g["kp"], g["ki"], isr)
        out.append(
            (f"{name} with the timing delay {tau * 1e6:.1f} us", h1 * np.exp(-2j * np.pi * f * tau))
        )
        out.append(
            (
                "as implemented: forward Euler at the ISR rate",
                lm.discrete_tracking_response(f, g["kp"], g["ki"], kii, isr),
            )
        )
    elif response in ("velocity-open", "velocity-closed"):
        loop, closed, tau = lm.velocity_loop_model(sc, f, g)
        out.append(
            (
                f"analytic (rigid plant, current loop, {tau * 1e6:.1f} us delay)",
                loop if response == "velocity-open" else closed,
            )
        )
    elif response in ("sensor-velocity", "velocity-estimate"):
        in_op = response == "velocity-estimate"
        label = (
            "forward difference only (feed-forward carries the current)"
            if in_op and sc["firmware"]["rdc"] == "observer"
            else "implemented tracking loop x forward difference"
        )
        out.append((label, lm.velocity_estimate_model(sc, f, g, in_op)))
    return out


def _f(v, spec=".4g", none="-"):
    return none if v is None else format(v, spec)


POINTS_MAX = 500
# One dwell (settling + fit window) may last this long: it bounds --from from below.
MAX_DWELL_S = 60.0
# A measurement estimated to take longer is refused without --yes.
TIME_LIMIT_S = 600.0
# Stated cost of a measurement (measured on a 2-core machine for the default scenario,
# 30 points 10..2000 Hz: 0.8-1.0 s for 60 dwells of 144k ISRs in all), rounded up: the loop
# per simulated ISR, and the per-dwell overhead (scenario validation, build, fit).
COST_PER_ISR_S = 1.5e-6
COST_PER_DWELL_S = 0.02
_SETTLE_S = 0.02  # fr.measure's default settling time


def _dwell_s(f):
    return sum(fr._dwell_times(f, _SETTLE_S))


def lowest_from_hz():
    """The lowest frequency whose dwell lasts at most MAX_DWELL_S (bisection: the dwell
    length falls with frequency)."""
    lo, hi = 1e-9, 1e3
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _dwell_s(mid) > MAX_DWELL_S else (lo, mid)
    return hi


def estimate_s(f, isr_hz, repeats=2):
    """Estimated wall time [s] of measuring at frequencies ``f`` (``repeats`` dwells per
    frequency: the check at half the excitation doubles them)."""
    n_isr = sum(round(_dwell_s(float(x)) * isr_hz) for x in f) * repeats
    return n_isr * COST_PER_ISR_S + len(f) * repeats * COST_PER_DWELL_S, n_isr


def check_estimate(f, isr_hz, yes):
    """Refuse (exit 2) before starting a measurement estimated to exceed TIME_LIMIT_S."""
    t, n_isr = estimate_s(f, isr_hz)
    if t > TIME_LIMIT_S and not yes:
        raise scn.ScenarioError(
            "--from/--points",
            f"{f[0]:g}..{f[-1]:g} Hz, {len(f)} points",
            f"a measurement estimated at most {TIME_LIMIT_S / 60:g} min, or --yes",
            reason=f"the measurement is estimated at {t / 60:.3g} min ({n_isr} simulated ISRs "
            f"at {COST_PER_ISR_S * 1e6:g} us plus {COST_PER_DWELL_S * 1e3:g} ms per dwell), "
            f"above the limit of {TIME_LIMIT_S / 60:g} min: raise --from, lower --points, "
            "or pass --yes to run it anyway",
        )
    return t


# Keys every measurement sets itself (a value given for them would be ignored).
_RUN_IGNORED = IGNORED_KEYS["bode"]
_WHY = "bode and tune set each dwell's length and record every ISR themselves"


# The measurement drives the loop itself: a velocity command or a load torque of the
# scenario would be overridden (command) or mixed into the measured response (disturbance).
_EXCITATION_KEYS = tuple(f.name for sec in ("command", "disturbance") for f in FIELDS[sec].values())


def refuse_ignored_settings(sc, response, command):
    refuse_ignored(sc, _RUN_IGNORED, command, _WHY)
    refuse_ignored(
        sc,
        _EXCITATION_KEYS,
        command,
        "it applies its own sine excitation; a scenario command or load torque would be "
        "overridden or mixed into the measured response",
    )
    if response.startswith("sensor"):
        refuse_ignored(
            sc,
            ("motion.kind", "motion.amplitude_deg", "motion.frequency_hz"),
            command,
            "it prescribes the sine motion itself; only motion.speed_rpm is used",
        )
    elif "motion" in sc:
        raise scn.ScenarioError(
            "motion",
            "present",
            "no [motion] section",
            reason=f"does not apply to {command} --response {response}: it measures the "
            "closed loop, which a prescribed motion would switch off",
        )


def bode_command(
    path,
    response,
    f_from,
    f_to,
    points,
    out_dir,
    overrides,
    progress=None,
    force=False,
    yes=False,
    firmware_c=None,
    cflags="",
):
    sc = scn.load(path, overrides)
    if response not in fr.RESPONSES:
        raise scn.ScenarioError("--response", response, f"one of {', '.join(fr.RESPONSES)}")
    if not (2 <= points <= POINTS_MAX):
        raise scn.ScenarioError("--points", points, f"an integer in 2..{POINTS_MAX}")
    nyquist = sc["run"]["isr_hz"] / 2
    f_min = lowest_from_hz()
    if not (math.isfinite(f_from) and f_min <= f_from < nyquist):
        raise scn.ScenarioError(
            "--from",
            f_from,
            f"a frequency in {f_min:.3g}..{nyquist:g} Hz (isr_hz/2, exclusive); below "
            f"{f_min:.3g} Hz one dwell would last more than {MAX_DWELL_S:g} s",
        )
    if not (math.isfinite(f_to) and f_from < f_to < nyquist):
        raise scn.ScenarioError(
            "--to", f_to, f"a frequency above --from = {f_from:g} Hz and below {nyquist:g} Hz"
        )
    refuse_ignored_settings(sc, response, "bode")
    check_out_dir(out_dir, force)
    f = np.geomspace(f_from, f_to, points)
    check_estimate(f, sc["run"]["isr_hz"], yes)
    gains = build(sc).compiled.gains  # validates before measuring
    firmware = None
    if firmware_c is not None:  # a C ISR (rdc.sil) measured instead of the model
        from rdc.sil.build import prepare

        firmware = prepare(firmware_c[0], cflags, firmware_c[1])
    r = fr.measure(sc, response, f, progress=_bar(progress), check=True, firmware=firmware)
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
    if response == "velocity-open":
        fc, pm, gm = mg.margins(f, h, ok)
        info.update(crossover_hz=fc, phase_margin_deg=pm, gain_margin_db=gm)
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
    with output_dir(out_dir, "bode", force) as tmp:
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
        bode_plot(f, curves, title, os.path.join(tmp, "bode.png"), ylabel=ylabel)
    print(f"rdc-emu bode {response} -> {out_dir}/")
    for k in ("minus_3db_hz", "crossover_hz", "phase_margin_deg", "gain_margin_db"):
        if k in info:
            print(f"  {k:<18} {_f(info[k])}")
    n_bad = int((~ok).sum())
    if n_bad:
        print(
            f"  {n_bad} of {len(f)} points unreliable (quantisation-limited; hollow in the "
            "plot, excluded from the margins)"
        )
    return 0


def tune_command(path, phase_margin, out_dir, overrides, progress=None, force=False):
    sc = scn.load(path, overrides)
    if not (0 < phase_margin < 90):
        raise scn.ScenarioError("--phase-margin", phase_margin, "0 < degrees < 90")
    refuse_ignored_settings(sc, "velocity-open", "tune")
    check_out_dir(out_dir, force)
    gains = build(sc).compiled.gains  # validates before measuring
    r = tuning.tune_velocity_gain(sc, phase_margin, progress=_bar(progress))
    keys = ("kvp", "crossover_hz", "phase_margin_deg", "measured", "analytic", "at_rest")
    res = {k: r[k] for k in keys}
    res["rdc"] = sc["firmware"]["rdc"]
    res["velocity_kvi"] = sc["firmware"]["velocity_kvi"]
    g = dict(gains)
    g["velocity_kvp"] = r["kvp"]
    la, _, _ = lm.velocity_loop_model(sc, r["f"], g)
    with output_dir(out_dir, "tune", force) as tmp:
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
        )
    m, a, q = r["measured"], r["analytic"], r["at_rest"]
    print(f"rdc-emu tune ({sc['firmware']['rdc']} RDC, phase margin {phase_margin:g} deg)")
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
