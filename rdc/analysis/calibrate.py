"""``rdc-emu calibrate``: estimate the resolver compensation from the demodulated envelopes.

The firmware (compensation off) runs over whole slow electrical turns of prescribed
constant-speed motion (or over a capture, ``--capture``); the demodulated pair
``(sin_res, cos_res)`` traces the envelope ellipse::

    sin_res = o_s + a sin(theta),    cos_res = o_c + b cos(theta + q)

A linear least-squares conic ``A x^2 + B x y + C y^2 + D x + E y = 1`` (x, y in fractions
of ADC full scale) gives the centre ``(o_s, o_c)`` and, centred and normalised to
``A' u^2 + B' u v + C' v^2 = 1``: ``A' = 1/(a cos q)^2``, ``C' = 1/(b cos q)^2``,
``B' = 2 sin q / (a b cos^2 q)``, so ``sin q = B' / (2 sqrt(A' C'))``.  The compensation
(``firmware_model.compensation``) is then ``comp_offset_* = o_*``, ``comp_gain_cos = a/b``,
``comp_quadrature_deg = q``.  Uncertainties (1 sigma) propagate the conic's least-squares
covariance through that map (finite differences); the residual is the rms of the
compensated radius about its mean.

The carrier phase (``firmware.carrier_phase_deg``) is estimated when the sample instants
see more than one carrier phase (``adc.samples_per_isr`` >= 2): the raw samples regressed
on ``E_k sin(w t)``, ``E_k cos(w t)`` (``E_k`` the ISR's demodulated envelope) give the
phase of the carrier at the samples; the offsets are rescaled to the demodulation with the
new phase (the envelope scales by ``cos`` of the phase error).
"""

import math

import numpy as np

from firmware_model.runner import run_firmware
from rdc import scenario as scn
from rdc.analysis.capture import adc_clipping, flat_tops, settle_s, trace_from_registers
from rdc.analysis.capture_io import capture_path
from rdc.analysis.capture_resample import firmware_inputs, sample_offsets
from rdc.analysis.signals import angle_error, harmonics_text, remove_mean_angle
from rdc.config import ARCMIN_PER_RAD as ARCMIN
from rdc.config import CAL_SETTLE_S as SETTLE_S
from rdc.config import CAL_TURN_S as TURN_S
from rdc.config import CAL_TURNS as TURNS
from rdc.io.plots import legend_outside, new_figure
from rdc.scenario.firmware_map import compile_firmware
from rdc.scenario.schema import FIELDS
from rdc.sim.driver import build, simulate

COMP_KEYS = ("comp_offset_sin", "comp_offset_cos", "comp_gain_cos", "comp_quadrature_deg")


def _conic_params(coef):
    """(o_s, o_c, a, b, q) of conic coefficients ``(A, B, C, D, E)`` (module docstring)."""
    A, B, C, D, E = coef
    x0, y0 = np.linalg.solve([[2 * A, B], [B, 2 * C]], [-D, -E])
    k = 1.0 - (A * x0 * x0 + B * x0 * y0 + C * y0 * y0 + D * x0 + E * y0)
    a_, b_, c_ = A / k, B / k, C / k
    sq = b_ / (2.0 * math.sqrt(a_ * c_))
    q = math.asin(max(-1.0, min(1.0, sq)))
    a = 1.0 / (math.cos(q) * math.sqrt(a_))
    b = 1.0 / (math.cos(q) * math.sqrt(c_))
    return np.array([x0, y0, a, b, q])


def fit_ellipse(x, y):
    """Fit the envelope ellipse to ``x = sin_res``, ``y = cos_res`` (fractions of ADC full
    scale).  Returns a dict: ``offset_sin``, ``offset_cos``, ``amp_sin``, ``amp_cos``,
    ``gain_cos`` (a / b), ``quadrature_deg``, their 1-sigma ``sigma_*`` and the
    ``residual_rms`` (fraction of full scale) and ``points``.

    Parameters
    ----------
    x, y : ndarray of float
        Demodulated SIN and COS envelopes [fraction of ADC full scale], one per ISR.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    m = np.column_stack([x * x, x * y, y * y, x, y])
    coef, *_ = np.linalg.lstsq(m, np.ones_like(x), rcond=None)
    res = m @ coef - 1.0
    dof = max(1, x.size - 5)
    cov = np.linalg.pinv(m.T @ m) * float(res @ res) / dof
    p = _conic_params(coef)
    jac = np.zeros((5, 5))
    for i in range(5):
        h = 1e-6 * max(abs(coef[i]), 1e-12)
        d = np.zeros(5)
        d[i] = h
        jac[:, i] = (_conic_params(coef + d) - _conic_params(coef - d)) / (2 * h)
    sig = np.sqrt(np.maximum(np.diag(jac @ cov @ jac.T), 0.0))
    o_s, o_c, a, b, q = p
    u = x - o_s
    v = (y - o_c) * (a / b) / math.cos(q) + u * math.tan(q)
    r = np.hypot(u, v)
    gain = a / b
    sig_gain = gain * math.hypot(sig[2] / a, sig[3] / b)
    return {
        "offset_sin": float(o_s),
        "offset_cos": float(o_c),
        "amp_sin": float(a),
        "amp_cos": float(b),
        "gain_cos": float(gain),
        "quadrature_deg": math.degrees(q),
        "sigma_offset_sin": float(sig[0]),
        "sigma_offset_cos": float(sig[1]),
        "sigma_gain_cos": float(sig_gain),
        "sigma_quadrature_deg": math.degrees(sig[4]),
        "residual_rms": float(np.std(r)),
        "points": int(x.size),
    }


def carrier_phase(adc_sin, adc_cos, env_sin, env_cos, cfg, isr_index=None):
    """The carrier phase at the firmware's samples [deg] (module docstring), or None when
    the samples see a single carrier phase (not observable).  ``isr_index``: the ISR number
    of each row (default 0, 1, ...): the carrier's phase at a row depends on it modulo
    ``isr_hz / excitation_hz``, so rows left out before must be counted (an odd number
    dropped at a ratio of 2 would turn the estimate by 180 deg).

    Parameters
    ----------
    adc_sin, adc_cos : ndarray of int, shape (n_isr, N)
        The firmware's ADC codes of each ISR's samples.
    env_sin, env_cos : ndarray of float, shape (n_isr,)
        The demodulated envelopes [fraction of ADC full scale].
    cfg : firmware_model.params.FirmwareConfig
        The firmware's configuration (sample instants, carrier ratio).
    isr_index : ndarray of int, optional
        The ISR number of each row.
    """
    n, n_s = adc_sin.shape
    if n_s < 2:
        return None
    mid = 2.0 ** (cfg.adc_bits - 1)
    T = 1.0 / cfg.isr_hz
    m_ph = round(cfg.isr_hz / cfg.excitation_hz)
    k = np.arange(n) if isr_index is None else np.asarray(isr_index)
    t = (k % m_ph)[:, None] * T + sample_offsets(cfg)[None, :]
    w = 2 * math.pi * cfg.excitation_hz
    rows = []
    for codes, env, ch in ((adc_sin, env_sin, 0), (adc_cos, env_cos, 1)):
        e = np.repeat(np.asarray(env, float)[:, None], n_s, axis=1)
        ones = np.ones_like(e)
        rows.append(
            (
                np.column_stack(
                    [
                        (e * np.sin(w * t)).ravel(),
                        (e * np.cos(w * t)).ravel(),
                        (ones * (ch == 0)).ravel(),
                        (ones * (ch == 1)).ravel(),
                    ]
                ),
                (codes - mid).ravel(),
            )
        )
    x = np.vstack([r[0] for r in rows])
    y = np.concatenate([r[1] for r in rows])
    if np.linalg.cond(x[:, :2].T @ x[:, :2]) > 1e8:
        return None
    (a, b, *_), *_ = np.linalg.lstsq(x, y, rcond=None)
    return math.degrees(math.atan2(b, a))


def neutral_overrides():
    """Compensation off (the fit needs the raw envelopes)."""
    return [("firmware", k, FIELDS["firmware"][k].default) for k in COMP_KEYS]


def motion_overrides(sc):
    """Prescribed slow constant-speed motion over ``TURNS`` electrical turns after
    ``SETTLE_S``; the other ``[motion]`` keys, the command and the disturbance back at
    their defaults (unused).

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    """
    pp = sc["resolver"]["pole_pairs"]
    # every [motion] key at its default but the two of the constant speed: the others are
    # not read under it (the inert-settings rule, rdc.scenario.rules.EFFECTS, refuses them)
    out = [
        (s, f.key, f.default)
        for s in ("command", "disturbance", "motion")
        for f in FIELDS[s].values()
    ]
    out += [
        ("motion", "kind", "constant"),
        ("motion", "speed_rpm", 60.0 / (TURN_S * pp)),
        ("run", "duration_s", SETTLE_S + TURNS * TURN_S),
        ("run", "decimate", 1),
        ("run", "record", True),
    ]
    return out


def _simulate(sc):
    model = build(sc)
    res = simulate(model, record_regs=True, record_inputs=True)
    ins = res.extra["inputs"]
    return model.compiled, res.trace, res.regs, ins["adc_sin"], ins["adc_cos"]


def measure(sc, capture=None):
    """Run the firmware (compensation off) on the scenario's calibration motion or on a
    capture ``(cap, sc)``; ``(compiled, trace, regs, adc_sin, adc_cos, skip_s)``.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    capture : tuple, optional
        ``(cap, sc)``: a capture (:func:`rdc.analysis.capture_io.read_capture`) and its
        scenario, run instead of the calibration motion.
    """
    if capture is None:
        return (*_simulate(sc), SETTLE_S)
    compiled = compile_firmware(sc)
    adc_sin, adc_cos, t_first, theta = firmware_inputs(capture, sc, compiled)
    n = t_first.size
    regs, _ = run_firmware(compiled, adc_sin, adc_cos, np.zeros(n), np.zeros(n))
    trace = trace_from_registers(regs, compiled, t_first, theta)
    return compiled, trace, regs, adc_sin, adc_cos, settle_s(trace)


def _refuse_clipped(compiled, adc_sin, adc_cos, regs, capture):
    """An ellipse fitted to clipped envelopes gives a wrong calibration: refuse (exit 2)
    when an ADC code sits at a rail or the demodulation saturated in the fitted rows
    (:func:`rdc.analysis.capture.adc_clipping`, the rule ``rdc-emu capture`` flags)."""
    rails, sat = adc_clipping(compiled, adc_sin, adc_cos, regs)
    if rails or sat:
        raise scn.ScenarioError(
            "capture" if capture is not None else "scenario",
            "the calibration run",
            "ADC codes within the converter's range (no sample at a rail, no saturated "
            "demodulation) over the fitted turn",
            f"has {rails} ADC samples at a rail and {sat} saturated demodulations over the "
            "fitted turn: the envelopes are clipped and an ellipse fit of them is wrong; "
            "lower the signal (resolver.excitation_v, resolver.ratio) or raise "
            "adc.full_scale_v",
        )


def _refuse_clipped_capture(cap):
    """A capture clipped before the ADC (flat tops, :func:`rdc.analysis.capture.flat_tops`,
    the rule ``rdc-emu capture`` flags): refuse it (exit 2) as a clipped calibration run
    is."""
    for f in flat_tops(cap):
        raise scn.ScenarioError(
            "capture",
            capture_path(cap),
            "a capture whose SIN and COS are not clipped",
            f"{f['text']} and an ellipse fit of it is wrong; capture it within the "
            "instrument's range",
        )


def _fit_or_refuse(x, y, capture):
    """:func:`fit_ellipse` of the envelopes, or ScenarioError (exit 2) when they do not
    trace an ellipse (a SIN or COS missing or constant: the conic is singular)."""
    try:
        with np.errstate(all="ignore"):
            fit = fit_ellipse(x, y)
        ok = all(math.isfinite(v) for v in fit.values()) and fit["amp_sin"] > 0
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
        ok = False
    if not ok:
        raise scn.ScenarioError(
            "capture" if capture is not None else "scenario",
            "the calibration run",
            "demodulated SIN and COS envelopes that trace an ellipse",
            f"has envelopes that do not (sin_res spans {np.ptp(x) if x.size else 0:.3g} FS, "
            f"cos_res {np.ptp(y) if y.size else 0:.3g} FS peak to peak): a SIN or COS signal "
            "is missing or constant (resolver.fault, an open winding, no excitation, a "
            "signal too small for the ADC); nothing to calibrate",
        )
    return fit


def estimate(sc, capture=None):
    """The calibration of a resolved scenario (or capture): ``(fit, settings, data)`` with
    the ellipse fit, the ``[firmware]`` settings to apply and the measured run.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    capture : tuple, optional
        ``(cap, sc)``, as in :func:`measure`.
    """
    if capture is not None:
        _refuse_clipped_capture(capture)
    data = measure(sc, capture)
    compiled, trace, regs, adc_sin, adc_cos, skip = data
    rows = np.asarray(trace["t"]) >= trace["t"][0] + skip
    _refuse_clipped(compiled, adc_sin[rows], adc_cos[rows], regs[rows], capture)
    x = regs["sin_res"][rows] / 2.0**31
    y = regs["cos_res"][rows] / 2.0**31
    fit = _fit_or_refuse(x, y, capture)
    cfg = compiled.config
    phase = carrier_phase(adc_sin[rows], adc_cos[rows], x, y, cfg, np.flatnonzero(rows))
    scale = 1.0
    settings = {}
    if phase is not None:
        fit["carrier_phase_deg"] = phase
        scale = 1.0 / math.cos(math.radians(phase - cfg.carrier_phase_deg))
        settings["carrier_phase_deg"] = round(((phase + 180.0) % 360.0) - 180.0, 6)
    settings.update(
        {
            "comp_offset_sin": fit["offset_sin"] * scale,
            "comp_offset_cos": fit["offset_cos"] * scale,
            "comp_gain_cos": fit["gain_cos"],
            "comp_quadrature_deg": fit["quadrature_deg"],
        }
    )
    return fit, settings, data


def settings_toml(settings):
    """``calibration.toml``: the estimated ``firmware.comp_*`` settings as an overlay.

    Parameters
    ----------
    settings : dict
        ``{"comp_offset_sin": ..., ...}``: the estimated ``[firmware]`` settings.
    """
    lines = ["# rdc-emu calibrate: apply with  rdc-emu run SCENARIO --overlay calibration.toml"]
    lines.append("[firmware]")
    lines += [f"{k} = {float(v)!r}" for k, v in settings.items()]
    return "\n".join(lines) + "\n"


def figure(path, before, after, stats, skip_s=0.0, title="resolver calibration"):
    """``calibration.png``: the envelope ellipse and the angle error before and after;
    ``before``/``after``: ``(registers, trace, pole_pairs)``, ``stats``: their
    :func:`angle_error_stats` over ``t >= t[0] + skip_s``, the rows drawn (the tracking
    loop's start-up is left out of both).

    Parameters
    ----------
    path : str or os.PathLike
        The PNG file.
    before, after : tuple
        ``(registers, trace, pole_pairs)`` of the runs without and with the compensation.
    stats : tuple of dict
        The :func:`angle_error_stats` of ``before`` and ``after``.
    skip_s : float >= 0
        The start of each run left out [s] (the tracking loop's start-up).
    title : str
        The figure's title.
    """
    fig = new_figure(figsize=(12, 6), layout="constrained")
    ax = fig.subplots(1, 2)
    for (reg, tr, pp), label, s in ((before, "before", stats[0]), (after, "after", stats[1])):
        lab = (
            f"{label} compensation: rms {s['rms_arcmin']:.3g} arcmin, "
            f"{harmonics_text(s, 'the run')} (elec)"
        )
        t = np.asarray(tr["t"])
        rows = t >= t[0] + skip_s
        ax[0].plot(reg["sin_res"][rows] / 2**31, reg["cos_res"][rows] / 2**31, ".", ms=1, label=lab)
        th_e, err = angle_error(tr, pp, skip_s)
        e = remove_mean_angle(err) * ARCMIN
        a = np.degrees(th_e % (2 * math.pi))
        ax[1].plot(a, e, ".", ms=1, label=lab)
    ax[0].set_xlabel("sin_res [FS]")
    ax[0].set_ylabel("cos_res [FS]")
    ax[0].set_aspect("equal")
    ax[0].set_title("demodulated envelopes (ellipse)", fontsize=10)
    ax[1].set_xlabel("electrical angle [deg]")
    ax[1].set_ylabel("angle error [arcmin, elec]")
    ax[1].set_title(f"angle error, mean removed, after the first {skip_s * 1e3:g} ms", fontsize=10)
    for a in ax:
        a.grid(True, alpha=0.3)
    legend_outside(ax[1], "below", list(ax))
    for h in fig.legends[0].legend_handles:
        h.set_markersize(8)
    fig.suptitle(title)
    fig.savefig(path, dpi=90)
