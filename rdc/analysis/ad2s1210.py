"""The Analog Devices AD2S1210 hardware RDC: its published loop figures, and what follows from
them analytically, for ``rdc-emu datasheet --compare ad2s1210``.

Sources: AD2S1210 data sheet, Rev. A (Analog Devices).

* Table 29, "Loop Transfer Function Parameters vs. Resolution (f_CLKIN = 8.192 MHz)",
  page 33: ``t1``, ``t2`` and ``Ka`` per resolution.  The table's header gives ``t2`` in ms;
  the values (42, 91, 160, 728) only make sense as us (as ms the lag pole would sit below
  the lead zero ``1/t1`` and the loop would have no phase margin), so they are used as us.
* The open loop ``G(s) = Ka/s^2 (1 + s t1)/(1 + s t2)`` and the closed loop
  ``H = G / (1 + G)`` (equation (17)), page 33: a type-II loop with a lead-lag.
* Equation (20), page 33: the maximum acceleration for 5 deg of tracking error at 12 bits,
  ``Ka * 5 / 360 ~ 90,300 rps^2``.
* The maximum tracking rate per resolution at 8.192 MHz, +-2500 / 1000 / 500 / 125 rps
  (Specifications table, "Tracking Rate"; the page was not checked here, the same figures
  give ADI's velocity LSB ``2 rate / 2^N``, e.g. 0.488 rps at 12 bits).
* Accuracy +-2.5 arcmin: the front page's features (best grade).

The data sheet publishes the 179 deg step response and the frequency response as figures
(Figures 14-19) without numbers, and no velocity noise in these places: those entries are
``None`` with the reason, not read off a plot.
"""

import math

import numpy as np
from scipy import signal

PART = "ad2s1210"
CITE = "AD2S1210 data sheet Rev. A"
#: Table 29 (page 33): resolution [bits] -> (t1 [s], t2 [s], Ka [1/s^2]); t2 read as us.
TABLE_29 = {
    10: (0.4e-3, 42e-6, 39.6e6),
    12: (1e-3, 91e-6, 6.5e6),
    14: (2e-3, 160e-6, 1.6e6),
    16: (8e-3, 728e-6, 92.7e3),
}
#: Maximum tracking rate [rps] at 8.192 MHz, per resolution (Specifications table).
TRACKING_RPS = {10: 2500.0, 12: 1000.0, 14: 500.0, 16: 125.0}
#: Equation (20), page 33: the 12-bit worked example [rps^2] for 5 deg of lag.
WORKED_EXAMPLE_RPS2 = {12: 90300.0}
ACCURACY_ARCMIN = 2.5
LAG_DEG = 5.0
LSB16_DEG = 360.0 / 65536


def resolution_for(adc_bits):
    """The AD2S1210 resolution matching an ``adc_bits`` ADC: the nearest of 10/12/14/16
    (ties upwards).

    Parameters
    ----------
    adc_bits : int in 8..16
        Resolution of the scenario's ADC [bit].
    """
    return min(TABLE_29, key=lambda n: (abs(n - adc_bits), -n))


def transfer(bits):
    """Closed loop ``H(s) = Ka (1 + s t1) / (t2 s^3 + s^2 + Ka t1 s + Ka)`` as (num, den).

    Parameters
    ----------
    bits : {10, 12, 14, 16}
        The AD2S1210's resolution setting [bit].
    """
    t1, t2, ka = TABLE_29[bits]
    return [ka * t1, ka], [t2, 1.0, ka * t1, ka]


def response(bits, f):
    """``H(j 2 pi f)`` at frequencies ``f`` [Hz].

    Parameters
    ----------
    bits : {10, 12, 14, 16}
        The AD2S1210's resolution setting [bit].
    f : array_like of float >= 0
        Frequencies [Hz].
    """
    num, den = transfer(bits)
    return signal.freqs(num, den, 2 * np.pi * np.asarray(f, float))[1]


def bandwidth(bits):
    """-3 dB frequency [Hz] and peaking [dB] of ``H`` (fine log grid, then interpolated).

    Parameters
    ----------
    bits : {10, 12, 14, 16}
        The AD2S1210's resolution setting [bit].
    """
    t1, t2, ka = TABLE_29[bits]
    f = np.geomspace(1e-3, 100.0, 20001) * math.sqrt(ka) / (2 * math.pi)
    mag = 20 * np.log10(np.abs(response(bits, f)))
    i = int(np.flatnonzero(mag < -3.0)[0])
    u = (mag[i - 1] + 3.0) / (mag[i - 1] - mag[i])
    f3 = math.exp(math.log(f[i - 1]) + u * (math.log(f[i]) - math.log(f[i - 1])))
    return f3, float(mag.max())


def step_response(bits, t):
    """Unit step response of ``H`` at times ``t`` [s], in closed form: the residues of
    ``H(s) / s`` at its (distinct) poles.

    Parameters
    ----------
    bits : {10, 12, 14, 16}
        The AD2S1210's resolution setting [bit].
    t : array_like of float >= 0
        Times after the step [s].
    """
    num, den = transfer(bits)
    r, p, _ = signal.residue(num, np.polymul(den, [1.0, 0.0]))
    return np.real(np.exp(np.outer(np.asarray(t, float), p)) @ r)


def settling_s(bits, step_deg, band_deg):
    """Time [s] after which the linear step response of ``step_deg`` stays within
    ``band_deg`` of its final value (the small-signal response; ``H(0) = 1``).

    Parameters
    ----------
    bits : {10, 12, 14, 16}
        The AD2S1210's resolution setting [bit].
    step_deg : float > 0
        Step height [deg].
    band_deg : float > 0
        Half-width of the settling band [deg].
    """
    _, den = transfer(bits)
    slow = min(abs(np.roots(den).real))
    t = np.linspace(0.0, 40.0 / slow, 200001)
    out = np.flatnonzero(np.abs(step_response(bits, t) - 1.0) * step_deg > band_deg)
    return 0.0 if out.size == 0 else float(t[min(out[-1] + 1, t.size - 1)])


def _entry(value, conditions, published=None, analytic=None):
    return {"value": value, "conditions": conditions, "published": published, "analytic": analytic}


def figures(bits):
    """The datasheet's figures for the AD2S1210 at ``bits``: each ``{"value", "conditions",
    "published", "analytic"}`` (``value``: the published figure where there is one, else
    the analytic one, else None).

    Parameters
    ----------
    bits : {10, 12, 14, 16}
        The AD2S1210's resolution setting [bit].
    """
    t1, t2, ka = TABLE_29[bits]
    loop = (
        f"Ka = {ka:.4g} 1/s^2, t1 = {t1 * 1e3:g} ms, t2 = {t2 * 1e6:g} us ({CITE}, Table 29, p. 33)"
    )
    rate = TRACKING_RPS[bits]
    lsb_rpm = 2 * rate / 2**bits * 60.0
    a5 = ka * LAG_DEG / 360.0
    pub_a5 = WORKED_EXAMPLE_RPS2.get(bits)
    f3, peak = bandwidth(bits)
    s1 = settling_s(bits, 1.0, LSB16_DEG) * 1e3
    s1b = settling_s(bits, 1.0, 0.1) * 1e3
    not_pub = "not published as a number in the sources cited in rdc/analysis/ad2s1210.py"
    return {
        "resolution_bits": _entry(bits, f"resolution setting {bits} bits", published=bits),
        "velocity_lsb_rpm": _entry(
            lsb_rpm,
            f"2 x {rate:g} rps / 2^{bits} (full-scale velocity over the {bits}-bit word)",
            published=lsb_rpm,
        ),
        "accuracy_arcmin": _entry(
            ACCURACY_ARCMIN,
            f"+-{ACCURACY_ARCMIN} arcmin, best grade ({CITE}, features)",
            published=ACCURACY_ARCMIN,
        ),
        "accuracy_h1_arcmin": _entry(None, f"{not_pub}"),
        "accuracy_h2_arcmin": _entry(None, f"{not_pub}"),
        "ka_per_s2": _entry(ka, f"type-II loop: {loop}", published=ka, analytic=ka),
        "jerk_per_s3": _entry(
            None, "type II: the lag under constant jerk grows without bound (no jerk constant)"
        ),
        "max_accel_rps2_5deg": _entry(
            pub_a5 if pub_a5 is not None else a5,
            f"analytic Ka x 5/360 = {a5:.5g} rps^2"
            + (f"; published {pub_a5:g} rps^2 ({CITE}, equation (20), p. 33)" if pub_a5 else ""),
            published=pub_a5,
            analytic=a5,
        ),
        "max_tracking_rps": _entry(
            rate,
            f"+-{rate:g} rps at {bits} bits, f_CLKIN = 8.192 MHz ({CITE}, Specifications)",
            published=rate,
        ),
        "settling_179_ms": _entry(
            None,
            f"{not_pub} (Figures 14-17 show it); the linear transfer function does not apply "
            "to a 179 deg step (the error detector leaves its linear range)",
        ),
        "settling_1deg_ms": _entry(
            {"1_lsb16": s1, "0.1_deg": s1b},
            f"analytic: step response of H(s) from {loop}, to 1 LSB of 16 bits "
            f"({LSB16_DEG * 60:.3g} arcmin) and to 0.1 deg",
            analytic={"1_lsb16": s1, "0.1_deg": s1b},
        ),
        "bandwidth_hz": _entry(
            f3,
            f"analytic -3 dB of H(s) from {loop} ({not_pub}; Figure 18 shows it)",
            analytic=f3,
        ),
        "peaking_db": _entry(peak, f"analytic maximum of |H(j w)| from {loop}", analytic=peak),
        "velocity_noise_rpm_rms": _entry(None, f"{not_pub}"),
    }
