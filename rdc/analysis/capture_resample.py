"""The firmware's ADC samples from a capture: sample instants, carrier origin, resampling.

The firmware's ADC samples are taken at its sample instants ``t_origin + k T + t_j``
(``params.sample_offset``) by linear interpolation between capture samples (a capture
sample at exactly an instant is taken as it is; a capture with fewer than 8 samples per
carrier period is refused unless it holds every instant exactly), converted by the scenario's ADC
(``rdc.sim.adc.adc_code``) and run through the firmware-only runner (open loop: zero current
feedback and velocity command).  ``t_origin``: the first instant at which the excitation
channel's fitted carrier (at ``resolver.excitation_hz``) has phase 0, as the firmware's
reference assumes; without an excitation channel the capture's time origin is taken as
the carrier's zero phase (``firmware.carrier_phase_deg`` then calibrates the shift) and
``t_origin`` is the first whole carrier period at which every sample of ISR 0 is inside
the capture.
"""

import math

import numpy as np
from numba import njit

from firmware_model.params import sample_offset
from rdc.analysis.capture_io import bad_capture, capture_path
from rdc.analysis.signals import fit_sine
from rdc.config import INSTANT_TOLERANCE, MAX_CAPTURE_ISRS, MIN_SAMPLES_PER_CARRIER
from rdc.sim.adc import adc_code


def sample_offsets(cfg):
    """The N sample instants within the ISR period [s] (``params.sample_offset``).

    Parameters
    ----------
    cfg : firmware_model.params.FirmwareConfig
        The firmware's configuration.
    """
    T = 1.0 / cfg.isr_hz
    n = cfg.samples_per_isr
    return np.array([sample_offset(cfg.sample_time_us * 1e-6, j, n, T) for j in range(n)])


def sample_instants(cfg, n_isr, t_origin=0.0):
    """The firmware's sample instants [s], shape (n_isr, N): ``t_origin + k T + t_j``.

    Parameters
    ----------
    cfg : firmware_model.params.FirmwareConfig
        The firmware's configuration.
    n_isr : int >= 1
        Number of ISRs.
    t_origin : float
        Start of the first ISR period [s].
    """
    T = 1.0 / cfg.isr_hz
    k = np.arange(n_isr, dtype=float)[:, None]
    return t_origin + k * T + sample_offsets(cfg)[None, :]


def carrier_origin(cap, cfg):
    """``t_origin`` (module docstring) for the capture ``cap``.

    Parameters
    ----------
    cap : dict
        The capture's columns.
    cfg : firmware_model.params.FirmwareConfig
        The firmware's configuration.
    """
    t = cap["t"]
    period = round(cfg.isr_hz / cfg.excitation_hz) / cfg.isr_hz
    offs = sample_offsets(cfg)
    if "excitation" not in cap:
        # the first whole carrier period at or after the first sample (to rounding)
        return math.ceil((t[0] - offs.min()) / period - INSTANT_TOLERANCE) * period
    w = 2 * math.pi * cfg.excitation_hz
    tr = t - t[0]
    a, b, _ = fit_sine(tr, cap["excitation"], cfg.excitation_hz, offset_first=False)
    phi0 = math.atan2(b, a)  # excitation ~ sin(w (t - t0) + phi0)
    return t[0] + ((-phi0) % (2 * math.pi)) / w


def _instant_tolerance(cfg):
    """Capture times within this of a firmware sample instant are that instant [s]: the
    same instant written as ``k/f + t0`` or ``(k T + t0)`` differs in the last bits."""
    return INSTANT_TOLERANCE / cfg.isr_hz


def _holds_instants(t, ti, tol):
    """True if every instant of ``ti`` is a capture time (within ``tol``)."""
    idx = np.clip(np.searchsorted(t, ti), 1, t.size - 1)
    near = np.minimum(np.abs(t[idx] - ti), np.abs(t[idx - 1] - ti))
    return bool(np.all(near <= tol))


def _check_rate(t, ti, cfg, path="capture"):
    """Refuse a capture with fewer than MIN_SAMPLES_PER_CARRIER samples per carrier period
    (linear interpolation of the carrier would be meaningless), unless it holds every
    sample instant of the firmware (then nothing is interpolated).  Both comparisons allow
    float rounding: a capture at exactly 8 samples per period is accepted however its
    times were written.  ``ti`` None: the capture cannot hold them (too few samples)."""
    rate = (t.size - 1) / (t[-1] - t[0])
    need = MIN_SAMPLES_PER_CARRIER * cfg.excitation_hz
    if rate < need * (1.0 - 1e-9) and (
        ti is None or not _holds_instants(t, ti, _instant_tolerance(cfg))
    ):
        raise bad_capture(
            path,
            f"is sampled at {rate:.4g} S/s, fewer than {MIN_SAMPLES_PER_CARRIER} samples per "
            f"carrier period ({cfg.excitation_hz:g} Hz needs at least {need:.4g} S/s) and "
            "does not hold the firmware's sample instants",
        )


@njit(cache=True)
def _codes(v, bits, full_scale_v):
    """ADC codes of the voltages ``v`` [V] (any shape; ``rdc.sim.adc.adc_code``)."""
    out = np.empty(v.shape, np.int32)
    flat_v = v.ravel()
    flat = out.ravel()
    for i in range(flat_v.size):
        flat[i] = adc_code(flat_v[i], bits, full_scale_v)
    return out


def interpolate(t, y, ti, tol=0.0):
    """Linear interpolation of ``y(t)`` at ``ti`` (inside ``[t[0], t[-1]]``); an instant
    within ``tol`` of a capture time gives that sample exactly.

    Parameters
    ----------
    t : ndarray of float
        The capture's times [s], strictly increasing.
    y : ndarray of float
        The capture's values at ``t``.
    ti : ndarray of float
        The instants wanted [s].
    tol : float >= 0
        Snap distance to a capture time [s].
    """
    idx = np.clip(np.searchsorted(t, ti, side="right") - 1, 0, t.size - 2)
    t0, t1 = t[idx], t[idx + 1]
    y0, y1 = y[idx], y[idx + 1]
    frac = (ti - t0) / (t1 - t0)
    v = y0 + frac * (y1 - y0)
    v = np.where(np.abs(ti - t0) <= tol, y0, v)
    return np.where((frac == 1.0) | (np.abs(t1 - ti) <= tol), y1, v)


def firmware_inputs(cap, sc, compiled):
    """The firmware's ADC codes from a capture: ``(adc_sin, adc_cos, t_first, theta)`` with
    codes of shape (n_isr, N), the first sample instant of each ISR [s] and the reference
    angle there [rad, mechanical] (NaN without an angle column).

    Parameters
    ----------
    cap : dict
        The capture's columns.
    sc : dict
        The resolved scenario (ADC settings).
    compiled : firmware_model.params.Compiled
        The compiled firmware.
    """
    cfg = compiled.config
    t = cap["t"]
    t_origin = carrier_origin(cap, cfg)
    offs = sample_offsets(cfg)
    T = 1.0 / cfg.isr_hz
    # (instants within the tolerance of the capture's end count as inside it)
    n_isr = int(math.floor((t[-1] + _instant_tolerance(cfg) - t_origin - offs.max()) / T)) + 1
    tol = _instant_tolerance(cfg)
    # the last ISR's instants, one scalar each: nothing of size n_isr is allocated yet
    while n_isr > 0 and (t_origin + (n_isr - 1) * T + offs).max() > t[-1] + tol:
        n_isr -= 1
    if n_isr < 1:
        raise bad_capture(
            capture_path(cap),
            f"is too short for one ISR: it spans {t[-1] - t[0]:.4g} s, one ISR's samples "
            f"need {T + offs.max():.4g} s from the carrier origin at {t_origin:.6g} s",
        )
    if t.size < n_isr * offs.size:
        # too few samples to hold every instant: the rate decides, before any allocation
        _check_rate(t, None, cfg, capture_path(cap))
    if n_isr > MAX_CAPTURE_ISRS:
        raise bad_capture(
            capture_path(cap),
            f"spans {t[-1] - t[0]:.6g} s, {n_isr} ISRs at {cfg.isr_hz:g} Hz, more than the "
            f"{MAX_CAPTURE_ISRS} a capture may run (is its time in seconds?); cut it",
        )
    ti = sample_instants(cfg, n_isr, t_origin)
    _check_rate(t, ti, cfg, capture_path(cap))
    adc = sc["adc"]
    codes = [
        _codes(interpolate(t, cap[ch], ti, tol), adc["bits"], adc["full_scale_v"])
        for ch in ("sin", "cos")
    ]
    t_first = ti.min(axis=1)
    if "angle" in cap:
        theta = interpolate(t, np.unwrap(cap["angle"]), t_first)
    else:
        theta = np.full(n_isr, np.nan)
    return codes[0], codes[1], t_first, theta
