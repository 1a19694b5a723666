"""The step response of examples/sil/atan2f_isr.c beside the built-in model's, same
scenario (default: 200 rpm step, observer RDC): writes docs/img/sil_step.png.

    PYTHONPATH=. .venv/bin/python examples/sil/compare.py [OUT.png]
"""

import math
import os
import sys

from rdc.io.plots import new_figure
from rdc.scenario import loads
from rdc.sil.build import prepare
from rdc.sil.loop import simulate
from rdc.sim.driver import build

HERE = os.path.dirname(os.path.abspath(__file__))
RPM = 30.0 / math.pi


def main(out):
    sc = loads("", ["run.duration_s=0.06"])
    model = simulate(build(sc), record_regs=False)
    c = simulate(build(sc), firmware=prepare([os.path.join(HERE, "atan2f_isr.c")]))
    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    runs = ((model, "model (observer, fixed point)", "C0"), (c, "atan2f_isr.c (float PLL)", "C1"))
    for res, name, color in runs:
        t = res.trace["t"] * 1e3
        ax[0].plot(t, res.trace["omega"] * RPM, color=color, lw=1.4, label=f"{name}: true speed")
        ax[0].plot(t, res.trace["v_est"] * RPM, ":", color=color, lw=0.8, label=f"{name}: v_est")
        ax[1].plot(t, res.trace["iq_cmd"], color=color, lw=1.0, label=name)
    ax[0].plot(t, model.trace["v_cmd"] * RPM, "k--", lw=0.8, label="command")
    ax[0].set_ylabel("speed [rpm]")
    ax[1].set_ylabel("current command [A]")
    ax[1].set_xlabel("time [ms]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="best")
    fig.suptitle("200 rpm step, same scenario: built-in model vs. a C ISR via --firmware-c")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(out)


if __name__ == "__main__":
    default = os.path.join(HERE, "..", "..", "docs", "img", "sil_step.png")
    main(sys.argv[1] if len(sys.argv) > 1 else default)
