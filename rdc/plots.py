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
