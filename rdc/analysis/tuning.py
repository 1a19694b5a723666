"""``rdc-emu tune``'s measurement: the velocity-loop gain for a phase margin, from the
measured open loop, verified by a second measurement."""

import numpy as np

from rdc import scenario as scn
from rdc.analysis import freqresp as fr
from rdc.analysis.loop_models import velocity_loop_model
from rdc.analysis.margins import margins, phase_deg, reliable_end
from rdc.analysis.signals import crossing, first_below, rms
from rdc.config import rad_s_to_rpm
from rdc.sim.driver import build, simulate


def tune_velocity_gain(sc, phase_margin_deg, freqs=None, progress=None):
    """Velocity-loop KVP giving the highest crossover at ``phase_margin_deg``.

    The open loop is ``L = KVP * (1 + KVI/s) * G`` where ``G`` (current loop, plant,
    RDC or observer, timing) does not depend on KVP, so one measurement ``L0`` at the
    scenario's KVP0 gives ``L = (KVP/KVP0) L0`` for every KVP with the same KVI.  The
    crossover for a phase margin PM is the lowest frequency where ``180 + angle L0``
    falls to PM (interpolated; scanning from low frequency ignores the noisy
    high-frequency points), and ``KVP = KVP0 / |L0(f_c)|``.  The result is then
    verified by a second measurement with the new gain.

    Parameters
    ----------
    sc : dict
        The resolved scenario (its ``firmware.velocity_kvp`` is KVP0).
    phase_margin_deg : float in (0, 90)
        The phase margin wanted [deg].
    freqs : ndarray of float > 0, optional
        The measured frequencies [Hz] (default: a log grid to near Nyquist).
    progress : callable, optional
        ``progress(done, total)``, called as frequencies are measured.

    Returns
    -------
    dict: ``kvp`` [A s/rad], ``crossover_hz`` (predicted), ``measured`` (crossover_hz,
    phase_margin_deg, gain_margin_db measured with the new gain), ``f``, ``L0``, ``L``.
    """
    if freqs is None:
        freqs = np.geomspace(20.0, 1000.0, 40)
    kvp0 = sc["firmware"]["velocity_kvp"]
    r0 = fr.measure(sc, "velocity-open", freqs, progress=progress, check=True)
    ok0 = r0["reliable"]
    end = reliable_end(ok0)
    f, l0 = r0["f"], r0["h"]
    pm = 180.0 + phase_deg(l0)
    i = first_below(pm[:end], phase_margin_deg)
    if i is None:
        raise scn.ScenarioError(
            "--phase-margin",
            phase_margin_deg,
            f"a phase margin reached between {f[0]:g} and {f[end - 1]:g} Hz, where the "
            "open loop is measured reliably",
        )
    fc, u = crossing(f, pm, i, phase_margin_deg)
    mag = np.abs(l0[i]) * (np.abs(l0[i + 1]) / np.abs(l0[i])) ** u
    kvp = kvp0 / mag
    sc2 = {k: dict(v) for k, v in sc.items()}
    sc2["firmware"]["velocity_kvp"] = float(kvp)
    r1 = fr.measure(sc2, "velocity-open", freqs, progress=progress, check=True)
    fc1, pm1, gm1 = margins(r1["f"], r1["h"], r1["reliable"])
    ok1 = r1["reliable"]
    f_rel = float(f[reliable_end(ok1) - 1])
    # The analytic loop at the tuned gain, on a fine grid to Nyquist: its gain margin
    # where the measurement cannot reach.
    g2 = dict(build(scn.derive(sc2)).compiled.gains)
    fa = np.geomspace(f[0], 0.49 * sc["run"]["isr_hz"], 400)
    la, _, _ = velocity_loop_model(sc2, fa, g2)
    fca, pma, gma = margins(fa, la)
    # What the tuned gain costs in operation: speed noise and current limiting at rest.
    quiet = scn.derive(sc2, overrides=["command.kind=none", "run.duration_s=0.1"])
    run = simulate(build(quiet), record_regs=False)
    late = run.trace["t"] >= 0.05
    noise_rpm = float(rad_s_to_rpm(rms(run.trace["omega"][late])))
    return {
        "kvp": float(kvp),
        "crossover_hz": fc,
        "phase_margin_deg": phase_margin_deg,
        "measured": {
            "crossover_hz": fc1,
            "phase_margin_deg": pm1,
            "gain_margin_db": gm1,
            "reliable_up_to_hz": f_rel,
        },
        "analytic": {"crossover_hz": fca, "phase_margin_deg": pma, "gain_margin_db": gma},
        "at_rest": {
            "speed_noise_rpm_rms": noise_rpm,
            "current_limit_events": int(run.fw_state["sat_cur"]),
        },
        "f": f,
        "L0": l0,
        "L": r1["h"],
        "reliable0": ok0,
        "reliable": ok1,
    }
