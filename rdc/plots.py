"""matplotlib figures (PNG, no display needed)."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

RPM = 30.0 / math.pi


def run_plot(trace, title, path):
    """Speed, current and tracking-error panels of a run, saved as PNG at ``path``."""
    t = trace["t"] * 1e3
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(t, trace["v_cmd"] * RPM, "k--", lw=1, label="command")
    ax[0].plot(t, trace["omega"] * RPM, lw=1.2, label="true speed")
    ax[0].plot(t, trace["v_est"] * RPM, lw=0.8, alpha=0.8, label="firmware estimate")
    ax[0].set_ylabel("speed [rpm]")
    ax[0].legend(loc="best", fontsize=8)
    ax[1].plot(t, trace["iq_cmd"], lw=0.8, label="i_q command")
    ax[1].plot(t, trace["iq"], lw=1.2, label="i_q")
    ax[1].set_ylabel("current [A]")
    ax[1].legend(loc="best", fontsize=8)
    ax[2].plot(t, trace["err"] * 180 / math.pi, lw=0.8, label="tracking error P_RES - P_RD (elec)")
    ax[2].plot(
        t,
        (trace["p_est"] - trace["theta"]) * 180 / math.pi,
        lw=0.8,
        label="position error p_est - theta (mech)",
    )
    ax[2].set_ylabel("angle [deg]")
    ax[2].set_xlabel("time [ms]")
    ax[2].legend(loc="best", fontsize=8)
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bode_plot(f, curves, title, path, ylabel="magnitude [dB]"):
    """Bode plot: ``curves`` is a list of (label, complex response, style) sampled at ``f``
    (or (label, f_curve, h, style) for a curve with its own frequencies)."""
    import numpy as np

    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for c in curves:
        if len(c) == 4:
            label, fc, h, style = c
        else:
            label, h, style = c
            fc = f
        h = np.asarray(h)
        ax[0].semilogx(fc, 20 * np.log10(np.abs(h)), style, label=label, lw=1.2, ms=4)
        ax[1].semilogx(fc, np.degrees(np.unwrap(np.angle(h))), style, label=label, lw=1.2, ms=4)
    ax[0].set_ylabel(ylabel)
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    ax[0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def time_plot(series, title, path, ylabel, xlabel="time [ms]"):
    """Overlay of (label, t [s], y, style) series."""
    fig, ax = plt.subplots(1, 1, figsize=(9, 4.5))
    for label, t, y, style in series:
        ax.plot(t * 1e3, y, style, label=label, lw=1.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
