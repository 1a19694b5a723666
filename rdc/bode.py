"""``rdc-emu bode`` and ``rdc-emu tune``: measured frequency responses with analytic overlays."""

import csv
import math
import os

import numpy as np

from rdc import freqresp as fr
from rdc import scenario as scn
from rdc.output import atomic_dir, write_json
from rdc.plots import bode_plot
from rdc.simulate import build


def _bar(stream):
    def show(done, total):
        if stream is None:
            return
        n = int(30 * done / total)
        stream.write(f"\r  [{'#' * n:<30}] {done}/{total} frequencies")
        if done == total:
            stream.write("\n")
        stream.flush()

    return show


def analytic_overlays(sc, response, f):
    """(label, h) curves from the quantised gains, where an analytic form exists."""
    model = build(sc)
    g = model.compiled.gains
    isr = sc["run"]["isr_hz"]
    out = []
    if response == "sensor-position":
        kii = g["kii"] if sc["firmware"]["rdc"] == "observer" else 0.0
        name = "equation (1)" if not kii else "third-order observer form"
        h1 = fr.eq1_response(f, g["kp"], g["ki"], kii)
        out.append((f"{name}, continuous (python-control)", h1))
        tau = fr.eq1_delay_s(g["kp"], g["ki"], isr)
        out.append(
            (f"{name} with the timing delay {tau * 1e6:.1f} us", h1 * np.exp(-2j * np.pi * f * tau))
        )
        out.append(
            (
                "as implemented: forward Euler at the ISR rate",
                fr.discrete_tracking_response(f, g["kp"], g["ki"], kii, isr),
            )
        )
    elif response in ("velocity-open", "velocity-closed"):
        loop, closed, tau = fr.velocity_loop_model(sc, f, g)
        out.append(
            (
                f"analytic (rigid plant, current loop, {tau * 1e6:.1f} us delay)",
                loop if response == "velocity-open" else closed,
            )
        )
    return out


def bode_command(path, response, f_from, f_to, points, out_dir, overrides, progress=None):
    sc = scn.load(path, overrides)
    if not (0 < f_from < f_to < sc["run"]["isr_hz"] / 2):
        raise scn.ScenarioError(
            "--from/--to",
            f"{f_from}..{f_to}",
            f"0 < from < to < isr_hz/2 = {sc['run']['isr_hz'] / 2:g} Hz",
        )
    if points < 2:
        raise scn.ScenarioError("--points", points, "an integer >= 2")
    if response not in fr.RESPONSES:
        raise scn.ScenarioError("--response", response, f"one of {', '.join(fr.RESPONSES)}")
    build(sc)  # validate before measuring
    f = np.geomspace(f_from, f_to, points)
    r = fr.measure(sc, response, f, progress=_bar(progress))
    h = r["h"]
    info = {
        "response": response,
        "estimator": "sine dwell, least-squares fit per frequency",
        "f_hz": f.tolist(),
        "mag_db": fr.db(h).tolist(),
        "phase_deg": fr.phase_deg(h).tolist(),
    }
    curves = [("measured (emulator)", h, "o-")]
    for label, ha in analytic_overlays(sc, response, f):
        curves.append((label, ha, "--"))
        info.setdefault("analytic", {})[label] = {
            "mag_db": fr.db(ha).tolist(),
            "phase_deg": fr.phase_deg(ha).tolist(),
        }
    if response == "velocity-open":
        fc, pm, gm = fr.margins(f, h)
        info.update(crossover_hz=fc, phase_margin_deg=pm, gain_margin_db=gm)
    if "h2" in r:
        info["td_est_over_td_mag_db"] = fr.db(r["h2"]).tolist()
        info["td_est_over_td_phase_deg"] = fr.phase_deg(r["h2"]).tolist()
        curves.append(("td_est / td", r["h2"], "s-"))
    if response.startswith("sensor") or response == "velocity-closed":
        info["minus_3db_hz"] = fr.minus_3db_hz(f, h)
    info["gains"] = build(sc).compiled.gains
    title = (
        f"{response}: {sc['firmware']['rdc']} RDC, bandwidth {sc['firmware']['bandwidth_hz']:g} Hz"
    )
    with atomic_dir(out_dir) as tmp:
        with open(os.path.join(tmp, "bode.csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(
                ["f_hz", "mag_db", "phase_deg"]
                + (["h2_mag_db", "h2_phase_deg"] if "h2" in r else [])
            )
            for i in range(len(f)):
                row = [f"{f[i]:.6g}", f"{info['mag_db'][i]:.6g}", f"{info['phase_deg'][i]:.6g}"]
                if "h2" in r:
                    row += [
                        f"{info['td_est_over_td_mag_db'][i]:.6g}",
                        f"{info['td_est_over_td_phase_deg'][i]:.6g}",
                    ]
                w.writerow(row)
        write_json(os.path.join(tmp, "bode.json"), info)
        bode_plot(f, curves, title, os.path.join(tmp, "bode.png"))
    print(f"rdc-emu bode {response} -> {out_dir}/")
    for k in ("minus_3db_hz", "crossover_hz", "phase_margin_deg", "gain_margin_db"):
        if k in info:
            v = info[k]
            print(f"  {k:<18} {'-' if v is None else f'{v:.4g}'}")
    return 0


def tune_command(path, phase_margin, out_dir, overrides, progress=None):
    sc = scn.load(path, overrides)
    if not (0 < phase_margin < 90):
        raise scn.ScenarioError("--phase-margin", phase_margin, "0 < degrees < 90")
    build(sc)
    r = fr.tune_velocity_gain(sc, phase_margin, progress=_bar(progress))
    res = {k: r[k] for k in ("kvp", "crossover_hz", "phase_margin_deg", "measured")}
    res["rdc"] = sc["firmware"]["rdc"]
    res["velocity_kvi"] = sc["firmware"]["velocity_kvi"]
    with atomic_dir(out_dir) as tmp:
        write_json(os.path.join(tmp, "tune.json"), res)
        bode_plot(
            r["f"],
            [
                ("open loop at the scenario's KVP", r["L0"], "o-"),
                (f"open loop at KVP = {r['kvp']:.4g} A s/rad", r["L"], "s-"),
            ],
            f"velocity open loop, {sc['firmware']['rdc']} RDC: tuned for "
            f"{phase_margin:g} deg phase margin",
            os.path.join(tmp, "tune.png"),
        )
    m = r["measured"]
    print(f"rdc-emu tune ({sc['firmware']['rdc']} RDC, phase margin {phase_margin:g} deg)")
    print(
        f"  velocity_kvp        {r['kvp']:.4g} A s/rad  (velocity_kvi {res['velocity_kvi']:g} 1/s)"
    )
    print(
        f"  crossover           {r['crossover_hz']:.4g} Hz predicted, "
        f"{m['crossover_hz']:.4g} Hz measured"
    )
    pmm = m["phase_margin_deg"]
    print(f"  phase margin        {'-' if pmm is None else f'{pmm:.3g}'} deg measured")
    gm = m["gain_margin_db"]
    print(f"  gain margin         {'-' if gm is None else f'{gm:.3g}'} dB measured")
    _ = math
    return 0
