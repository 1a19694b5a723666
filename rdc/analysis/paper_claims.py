"""The paper's claims C1-C7 measured through the bit-accurate firmware (the report and
``rdc-emu paper`` are :mod:`rdc.analysis.paper`).

Every claim is a function returning a dict ``{id, claim, measured, threshold, passed,
detail, figures}``; ``tests/test_paper.py`` asserts the same functions, so the report and
the acceptance tests cannot disagree.  The thresholds are in :mod:`rdc.config`, their
reasons in :data:`REASONS`; the overrides each claim needs in :data:`SCENARIOS`.
"""

import os

import numpy as np

from rdc import scenario as scn
from rdc.analysis import freqresp as fr
from rdc.analysis import loop_models as lm
from rdc.analysis import margins as mg
from rdc.analysis import tuning
from rdc.analysis.signals import rms
from rdc.config import (
    C1_MAX_GAIN_ERROR_DB,
    C1_MAX_PHASE_ERROR_DEG,
    C1_UP_TO_HZ,
    C2_TOLERANCE_PCT,
    C3_MIN_RATIO,
    C3_PHASE_MARGIN_DEG,
    RPM_PER_RAD_S,
)
from rdc.io.plots import bode_plot, time_plot
from rdc.sim.driver import build, simulate
from rdc.sim.metrics import step_metrics

# Overrides (on the default scenario) per experiment, with the reason.
SCENARIOS = {
    # C4/C5: velocity gains high enough for a crisp 200 rpm step (rise < 1 ms,
    # settled in about 10 ms), and a current scale large enough that the step does
    # not hit the current limit (the paper's Fig. 7 shows the linear loop).
    "stiff_velocity_loop": [
        "firmware.velocity_kvp=0.9",
        "firmware.current_limit_a=30",
        "plant.current_limit_a=60",
        "run.duration_s=0.06",
        "command.start_s=0.005",
    ],
    # C3: the velocity loop of a drive of the paper's time: run at 4 kHz (every 4th ISR)
    # on a 1 kHz current loop, and a 16-bit resolver interface (as the AD2S1210's 16-bit
    # mode) so that the open loop can be measured reliably up to 2.5 kHz: with 12 bits the
    # rotor's motion at the excitation the current limit allows falls below the angle
    # resolution above about 400 Hz.
    "margins": ["adc.bits=16", "firmware.velocity_divider=4", "plant.current_bandwidth_hz=1000"],
    # C6: constant acceleration (a 20000 rpm/s ramp) with a feed-forward 50 % high.
    "ramp": [
        "command.kind=velocity_ramp",
        "command.amplitude_rpm=3000",
        "command.ramp_rpm_per_s=20000",
        "run.duration_s=0.16",
    ],
    # C7: a 0.5 Nm load step at standstill.
    "load_step": [
        "command.kind=none",
        "disturbance.kind=step",
        "disturbance.amplitude_nm=0.5",
        "disturbance.start_s=0.01",
        "run.duration_s=0.08",
    ],
}


def _sc(*overrides):
    return scn.load(None, list(overrides))


def _run(*overrides):
    sc = _sc(*overrides)
    model = build(sc)
    return model, simulate(model, record_regs=False).trace


# Why each threshold is what it is (rendered in report.md beside the result).
REASONS = {
    "C1": f"{C1_MAX_GAIN_ERROR_DB:g} dB and {C1_MAX_PHASE_ERROR_DEG:g} deg up to "
    f"{C1_UP_TO_HZ / 1e3:g} kHz bound the measured gain and phase errors of the "
    "implemented tracking loop against equation (1) with the documented delay: the "
    "firmware integrates at the ISR rate, so a 600 Hz loop at 16 kHz can only approximate "
    "the continuous equation (1); the delay removes its first-order part.  The "
    "measured gain error (0.96 dB at 1 kHz) is close to the limit: that is the "
    "discretisation, not measurement noise (the measurement equals the implemented "
    "discrete loop to 0.05 dB, tests/test_freqresp.py).",
    "C2": "600 Hz is the default resolver bandwidth of the scenario; the measured -3 dB "
    f"frequency of the implemented loop must lie within {C2_TOLERANCE_PCT:g} % of the "
    "requested bandwidth.  The placement solves for -3 dB of the implemented loop, so the "
    "residual is measurement interpolation on the log grid.",
    "C3": "The claimed ratio of the measured bandwidths is about 200/125 = 1.6; 'clearly "
    "higher' is taken as at least "
    f"{C3_MIN_RATIO:g}.  Both loops are tuned to the same {C3_PHASE_MARGIN_DEG:g} deg phase "
    "margin; their gain margins are "
    "reported beside.",
    "C4": "Ringing: at least 25 % overshoot and 1.5 cycles around the final value (counted "
    "with a 5 % hysteresis so that noise is not counted); no ringing: at most 10 % and "
    "half a cycle.",
    "C5": "(K_T/J)_est is scaled by 0.8, 1.2 and 3 (the ratios in the table).  Little effect: "
    "the true speed stays within 10 % of the 200 rpm step of the exact-estimate run; "
    "visibly degraded: at least 20 % and three times the 20 % case.",
    "C6": "Without K_IIRD the type-II loop must hold a constant error e = excess / K_I to "
    "cancel the feed-forward's excess acceleration; the measured offset must match that "
    "prediction within 5 % and vanish (below 5 % of it) with K_IIRD.",
    "C7": "3 dB is the usual bandwidth criterion; the claim's 'above 200 Hz' is tested at "
    "200 Hz and the measured range is reported (the sweep stops at 600 Hz, the RDC "
    "bandwidth).  'Improves dynamic stiffness' is measured as the peak speed deviation "
    "after the load step, which must be at least twofold smaller with decoupling than "
    "without.",
}


def _result(cid, claim, measured, threshold, passed, detail, figures=()):
    return {
        "id": cid,
        "claim": claim,
        "measured": measured,
        "threshold": threshold,
        "reason": REASONS[cid],
        "passed": bool(passed),
        "detail": detail,
        "figures": list(figures),
    }


def _fig(out_dir, name):
    return os.path.join(out_dir, name) if out_dir else None


def claim_c1_c2(out_dir=None):
    """C1 (traditional RDC = equation (1)) and C2 (default bandwidth gives -3 dB at 600 Hz).

    Parameters
    ----------
    out_dir : pathlib.Path, optional
        Where the figures go (None: none written).
    """
    sc = _sc("firmware.rdc=traditional", "motion.kind=sine")
    g = build(sc).compiled.gains
    f = np.geomspace(10.0, C1_UP_TO_HZ, 24)
    r = fr.measure(sc, "sensor-position", f)
    h = r["h"]
    tau = lm.eq1_delay_s(g["kp"], g["ki"], sc["run"]["isr_hz"])
    h1 = lm.eq1_response(f, g["kp"], g["ki"]) * np.exp(-2j * np.pi * f * tau)
    dmag = mg.db(h) - mg.db(h1)
    dph = np.degrees(np.angle(h / h1))
    worst_mag, worst_ph = float(np.max(np.abs(dmag))), float(np.max(np.abs(dph)))
    # Thresholds (rdc.config, REASONS["C1"]): the discretisation of a 600 Hz loop at
    # 16 kHz is what remains once the delay is removed.
    c1 = _result(
        "C1",
        "The RDC behaves as equation (1): unity at low frequency, 2nd-order roll-off "
        "and lag above its bandwidth",
        {"max_gain_error_db": worst_mag, "max_phase_error_deg": worst_ph, "delay_us": tau * 1e6},
        {
            "max_gain_error_db": C1_MAX_GAIN_ERROR_DB,
            "max_phase_error_deg": C1_MAX_PHASE_ERROR_DEG,
            "up_to_hz": C1_UP_TO_HZ,
        },
        worst_mag <= C1_MAX_GAIN_ERROR_DB and worst_ph <= C1_MAX_PHASE_ERROR_DEG,
        f"sensor-position p_est/theta of the traditional RDC, 24 sine dwells 10 Hz-1 kHz, "
        f"against equation (1) with the quantised gains K_P = {g['kp']:.5g} 1/s, "
        f"K_I = {g['ki']:.5g} 1/s^2 and the documented delay {tau * 1e6:.2f} us "
        f"(forward-Euler prediction, {tau * sc['run']['isr_hz']:.2f} ISR periods)",
        ["c1_rdc_bode.png"] if out_dir else [],
    )
    f3 = mg.minus_3db_hz(f, h)
    bw = sc["firmware"]["bandwidth_hz"]
    c2 = _result(
        "C2",
        "Typical RDC bandwidth about 600 Hz: the default setting gives -3 dB at 600 Hz",
        {"minus_3db_hz": f3},
        {"target_hz": bw, "tolerance_pct": C2_TOLERANCE_PCT},
        f3 is not None and abs(f3 - bw) <= C2_TOLERANCE_PCT / 100.0 * bw,
        "the -3 dB point of the measured sensor-position response (log interpolation)",
        ["c1_rdc_bode.png"] if out_dir else [],
    )
    if out_dir:
        fd = np.geomspace(10, 1000, 200)
        bode_plot(
            f,
            [
                ("measured through the firmware", h, "o"),
                ("equation (1), continuous", fd, lm.eq1_response(fd, g["kp"], g["ki"]), "--"),
                (
                    f"equation (1) with the {tau * 1e6:.1f} us delay",
                    fd,
                    lm.eq1_response(fd, g["kp"], g["ki"]) * np.exp(-2j * np.pi * fd * tau),
                    "-",
                ),
                (
                    "as implemented (forward Euler)",
                    fd,
                    lm.discrete_tracking_response(fd, g["kp"], g["ki"], 0, sc["run"]["isr_hz"]),
                    ":",
                ),
            ],
            "C1/C2: traditional RDC, P_RD / P_RES",
            _fig(out_dir, "c1_rdc_bode.png"),
        )
    return c1, c2


def claim_c3(out_dir=None, phase_margin=C3_PHASE_MARGIN_DEG):
    """C3: at the same phase margin the observer allows a clearly higher crossover.

    Parameters
    ----------
    out_dir : pathlib.Path, optional
        Where the figures go (None: none written).
    phase_margin : float in (0, 90)
        The phase margin both loops are tuned to [deg].
    """
    res = {}
    freqs = np.geomspace(20.0, 2500.0, 48)
    for mode in ("traditional", "observer"):
        sc = _sc(f"firmware.rdc={mode}", *SCENARIOS["margins"])
        res[mode] = tuning.tune_velocity_gain(sc, phase_margin, freqs=freqs)
    ft = res["traditional"]["measured"]["crossover_hz"]
    fo = res["observer"]["measured"]["crossover_hz"]
    ratio = fo / ft if ft and fo else None
    # Threshold: the paper's 200/125 = 1.6; "clearly higher" is C3_MIN_RATIO (REASONS).
    out = _result(
        "C3",
        "RDC lag limits the velocity loop; without it a much higher crossover at the same margins",
        {
            "crossover_traditional_hz": ft,
            "crossover_observer_hz": fo,
            "ratio": ratio,
            "kvp_traditional": res["traditional"]["kvp"],
            "kvp_observer": res["observer"]["kvp"],
            "phase_margin_traditional_deg": res["traditional"]["measured"]["phase_margin_deg"],
            "phase_margin_observer_deg": res["observer"]["measured"]["phase_margin_deg"],
            "gain_margin_traditional_db": res["traditional"]["measured"]["gain_margin_db"],
            "gain_margin_observer_db": res["observer"]["measured"]["gain_margin_db"],
            "gain_margin_observer_analytic_db": res["observer"]["analytic"]["gain_margin_db"],
        },
        {"phase_margin_deg": phase_margin, "min_ratio": C3_MIN_RATIO},
        ratio is not None and ratio >= C3_MIN_RATIO,
        "rdc-emu tune on the default scenario for each RDC mode; crossovers measured "
        "with the tuned gains (the paper reports about 125 Hz against almost 200 Hz)",
        ["c3_open_loops.png"] if out_dir else [],
    )
    if out_dir:
        f = res["traditional"]["f"]
        bode_plot(
            f,
            [
                (
                    f"traditional RDC, KVP {res['traditional']['kvp']:.3g}",
                    res["traditional"]["L"],
                    "o-",
                ),
                (f"observer, KVP {res['observer']['kvp']:.3g}", res["observer"]["L"], "s-"),
            ],
            f"C3: velocity open loops tuned for {phase_margin:g} deg phase margin",
            _fig(out_dir, "c3_open_loops.png"),
            marks=[
                mg.margin_marks(res[m]["f"], res[m]["L"], res[m]["reliable"])
                for m in ("traditional", "observer")
            ],
        )
    return out


def _step(mode, *extra):
    _, tr = _run(*SCENARIOS["stiff_velocity_loop"], f"firmware.rdc={mode}", *extra)
    return tr, step_metrics(tr["t"], tr["omega"], 200.0 / RPM_PER_RAD_S, 0.005)


def claim_c4(out_dir=None):
    """C4: with the same (high) gains the traditional RDC rings, the observer does not.

    Parameters
    ----------
    out_dir : pathlib.Path, optional
        Where the figures go (None: none written).
    """
    tt, mt = _step("traditional")
    to, mo = _step("observer")
    # Ringing: overshoot >= 25 % and at least 1.5 cycles; no ringing: overshoot <= 10 %
    # and at most half a cycle (one crossing of the 5 % band).
    passed = (
        mt["overshoot_pct"] >= 25
        and mt["oscillation_cycles"] >= 1.5
        and mo["overshoot_pct"] <= 10
        and mo["oscillation_cycles"] <= 0.5
    )
    out = _result(
        "C4",
        "With gains high enough for a 200 rpm step in 10 ms the traditional RDC rings; "
        "the observer with the same gains does not",
        {"traditional": mt, "observer": mo},
        {
            "traditional": "overshoot >= 25 % and >= 1.5 cycles",
            "observer": "overshoot <= 10 % and <= 0.5 cycles",
        },
        passed,
        "200 rpm velocity step, KVP = 0.9 A s/rad, KVI = 100 1/s, RDC 600 Hz, current "
        "scale 60 A (no current limiting)",
        ["c4_fig7.png"] if out_dir else [],
    )
    if out_dir:
        time_plot(
            [
                ("command", tt["t"], tt["v_cmd"] * RPM_PER_RAD_S, "k--"),
                ("traditional RDC (Fig. 7a)", tt["t"], tt["omega"] * RPM_PER_RAD_S, "-"),
                ("observer (Fig. 7b)", to["t"], to["omega"] * RPM_PER_RAD_S, "-"),
            ],
            "C4: 200 rpm step, same gains",
            _fig(out_dir, "c4_fig7.png"),
            "speed [rpm]",
        )
    return out


def claim_c5(out_dir=None):
    """C5: (K_T/J)_est errors of 20 % have little effect; a 3x error degrades.

    Parameters
    ----------
    out_dir : pathlib.Path, optional
        Where the figures go (None: none written).
    """
    kt_j = 0.5 / 2e-4
    base, _ = _step("observer", f"firmware.kt_over_j_est={kt_j}")
    devs, curves = {}, [("exact (K_T/J)_est", base["t"], base["omega"] * RPM_PER_RAD_S, "k-")]
    for fac in (0.8, 1.2, 3.0):
        tr, _ = _step("observer", f"firmware.kt_over_j_est={kt_j * fac}")
        devs[fac] = float(np.max(np.abs(tr["omega"] - base["omega"])) * RPM_PER_RAD_S / 200.0)
        curves.append((f"(K_T/J)_est x {fac:g}", tr["t"], tr["omega"] * RPM_PER_RAD_S, "-"))
    small = max(devs[0.8], devs[1.2])
    # Little effect: the speed stays within 10 % of the step of the exact case.
    # Visibly degraded: at least 20 % of the step and 3x the 20 % case.
    passed = small <= 0.10 and devs[3.0] >= 0.20 and devs[3.0] >= 3 * small
    out = _result(
        "C5",
        "(K_T/J) errors of about 20 % have little effect; large errors degrade",
        {"max_speed_deviation_of_step_by_kt_over_j_ratio": {str(k): v for k, v in devs.items()}},
        {"20pct": "<= 0.10", "3x": ">= 0.20 and >= 3x the 20 % case"},
        passed,
        "observer, C4's step; deviation of the true speed from the exact-estimate run, "
        "as a fraction of 200 rpm",
        ["c5_kt_j_errors.png"] if out_dir else [],
    )
    if out_dir:
        time_plot(
            curves,
            "C5: observer step with (K_T/J)_est errors",
            _fig(out_dir, "c5_kt_j_errors.png"),
            "speed [rpm]",
        )
    return out


def claim_c6(out_dir=None):
    """C6: K_IIRD removes the tracking offset an imperfect feed-forward leaves.

    Parameters
    ----------
    out_dir : pathlib.Path, optional
        Where the figures go (None: none written).
    """
    kt_j = 0.5 / 2e-4
    ff = f"firmware.kt_over_j_est={kt_j * 1.5}"
    m_kii, t_kii = _run(*SCENARIOS["ramp"], ff)
    m_0, t_0 = _run(*SCENARIOS["ramp"], ff, "firmware.kii=0")
    win = (t_0["t"] > 0.10) & (t_0["t"] < 0.155)  # steady part of the ramp
    off0 = float(np.mean(t_0["err"][win]))
    offk = float(np.mean(t_kii["err"][win]))
    # Expected without K_IIRD: the compensator must cancel the feed-forward excess,
    # e = (alpha - (K_T/J)_est,ff * i_q) pp / K_I (the excess is a little more than
    # 0.5 alpha because the current also covers the viscous friction).
    g = m_0.compiled.gains
    pp = m_0.compiled.config.pole_pairs
    excess = float(np.mean(t_0["alpha"][win]) - g["kt_over_j_ff"] * np.mean(t_0["iq"][win]))
    pred = excess * pp / g["ki"]
    passed = abs(off0 - pred) <= 0.05 * abs(pred) and abs(offk) <= 0.05 * abs(off0)
    out = _result(
        "C6",
        "K_IIRD removes the offset the feed-forward adds",
        {"offset_without_kii_rad": off0, "offset_predicted_rad": pred, "offset_with_kii_rad": offk},
        {"without": "within 5 % of (alpha - ff) / K_I", "with": "<= 5 % of the offset without"},
        passed,
        "observer, (K_T/J)_est 50 % high, constant acceleration 20000 rpm/s (velocity ramp); "
        "mean tracking error P_RES - P_RD (electrical rad) over 100-155 ms",
        ["c6_offset.png"] if out_dir else [],
    )
    if out_dir:
        time_plot(
            [
                ("K_IIRD = 0", t_0["t"], t_0["err"] * 1e3, "-"),
                ("with K_IIRD", t_kii["t"], t_kii["err"] * 1e3, "-"),
            ],
            "C6: tracking error during a constant acceleration, feed-forward 50 % high",
            _fig(out_dir, "c6_offset.png"),
            "tracking error [mrad elec]",
        )
    return out


def claim_c7(out_dir=None):
    """C7: T_DO follows T_D up to the observer bandwidth; decoupling stiffens.

    Parameters
    ----------
    out_dir : pathlib.Path, optional
        Where the figures go (None: none written).
    """
    sc = _sc()
    f = np.geomspace(10.0, 600.0, 16)
    r = fr.measure(sc, "stiffness", f)
    mag = mg.db(r["h2"])
    ok = np.abs(mag) <= 3.0
    f_ok = float(f[np.argmin(ok)] if not ok.all() else f[-1])
    within_200 = bool(np.all(ok[f <= 200.0]))
    dev = {}
    traces = {}
    ripple = {}
    for dec in ("false", "true"):
        _, tr = _run(*SCENARIOS["load_step"], f"firmware.decoupling={dec}")
        dev[dec] = float(np.max(np.abs(tr["omega"])) * RPM_PER_RAD_S)
        # the price: decoupling feeds the angle noise of T_DO into the current
        late = tr["t"] >= 0.05
        ripple[dec] = float(rms(tr["omega"][late]) * RPM_PER_RAD_S)
        traces[dec] = tr
    ratio = dev["false"] / dev["true"]
    out = _result(
        "C7",
        "Observed disturbance follows the real one from DC to the observer bandwidth; "
        "decoupling improves dynamic stiffness",
        {
            "td_est_within_3db_up_to_hz": f_ok if not ok.all() else f">= {f[-1]:g}",
            "max_abs_db_up_to_200hz": float(np.max(np.abs(mag[f <= 200.0]))),
            "speed_deviation_rpm": dev,
            "improvement": ratio,
            "speed_rms_after_50ms_rpm": ripple,
        },
        {"td_est_over_td": "within 3 dB up to >= 200 Hz", "improvement": ">= 2"},
        within_200 and ratio >= 2.0,
        "td_est/td by sine dwell of the load torque (closed loop, default scenario); "
        "peak speed deviation after a 0.5 Nm load step with and without decoupling.  "
        "Not part of the claim but worth seeing: with decoupling the speed carries more "
        "angle-quantisation noise afterwards (speed_rms_after_50ms_rpm), since T_DO's K_P s "
        "part differentiates the 12-bit angle",
        ["c7_disturbance.png", "c7_decoupling.png"] if out_dir else [],
    )
    if out_dir:
        bode_plot(
            f,
            [("T_DO / T_D (measured)", r["h2"], "o-")],
            "C7: observed disturbance over real disturbance",
            _fig(out_dir, "c7_disturbance.png"),
        )
        time_plot(
            [
                (
                    "without decoupling",
                    traces["false"]["t"],
                    traces["false"]["omega"] * RPM_PER_RAD_S,
                    "-",
                ),
                (
                    "with decoupling (Fig. 8)",
                    traces["true"]["t"],
                    traces["true"]["omega"] * RPM_PER_RAD_S,
                    "-",
                ),
            ],
            "C7: 0.5 Nm load step at standstill",
            _fig(out_dir, "c7_decoupling.png"),
            "speed [rpm]",
        )
    return out


def sensor_bodes(out_dir):
    """RDC against observer: the velocity feedback in operation and the sensor paths.

    Parameters
    ----------
    out_dir : pathlib.Path
        Where the figures go.
    """
    # Up to 400 Hz: above, the closed loop leaves too little speed for a clean fit
    # against the 12-bit angle noise.
    f = np.geomspace(10, 400, 18)
    curves = []
    for mode in ("traditional", "observer"):
        r = fr.measure(_sc(f"firmware.rdc={mode}"), "velocity-estimate", f)
        curves.append((f"{mode}: v_est / omega in closed loop", r["h"], "o-"))
    bode_plot(
        f,
        curves,
        "Velocity feedback in operation (sine velocity command): the observer's estimate "
        "has no RDC lag",
        _fig(out_dir, "velocity_estimate_bode.png"),
    )
    f = np.geomspace(10, 2000, 24)
    curves = []
    for mode in ("traditional", "observer"):
        r = fr.measure(_sc(f"firmware.rdc={mode}", "motion.kind=sine"), "sensor-position", f)
        curves.append((f"{mode}: p_est / theta", r["h"], "o-"))
    bode_plot(
        f,
        curves,
        "Sensor path, prescribed motion (the observer without current "
        "feed-forward: its third-order form)",
        _fig(out_dir, "sensor_bode.png"),
    )


CLAIMS = (claim_c1_c2, claim_c3, claim_c4, claim_c5, claim_c6, claim_c7)
