"""``rdc-emu paper``: the paper's claims C1-C7 (:mod:`rdc.analysis.paper_claims`), their
report and figures.

Every claim is a function returning a dict ``{id, claim, measured, threshold, passed,
detail, figures}``; ``tests/test_paper.py`` asserts the same functions, so the
report and the acceptance tests cannot disagree.

The representative servo (the default scenario, ``rdc-emu defaults``): a motor of
2 kg cm^2 (J = 2e-4 kg m^2) with K_T = 0.5 Nm/A, a 2 kHz current loop, a 20 A
power stage, 16 kHz ISR, 1-speed resolver at 8 kHz excitation, 12-bit ADC, RDC
bandwidth 600 Hz (the Kollmorgen/Beckhoff default), velocity loop
KVP = 0.25 A s/rad, KVI = 100 1/s (crossover about 100 Hz).  Claims that need
other settings list their overrides in ``SCENARIOS`` (the report's Scenarios section).
"""

from rdc.analysis.paper_claims import SCENARIOS


def short(m):
    """The first four numbers or words of a claim's ``measured`` dict, ``k=v, ...``.

    Parameters
    ----------
    m : dict
        A claim's ``measured`` values.
    """
    parts = []
    for k, v in m.items():
        if isinstance(v, float):
            parts.append(f"{k}={v:.4g}")
        elif isinstance(v, (int, str)):
            parts.append(f"{k}={v}")
    return ", ".join(parts[:4])


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return "; ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    return str(v)


def report_markdown(results, wall):
    """report.md of the claims' results.

    Parameters
    ----------
    results : list of dict
        The claims' results (:mod:`rdc.analysis.paper_claims`).
    wall : float >= 0
        Run time [s].

    Returns
    -------
    str
    """
    out = [
        "# Observer-based resolver conversion, reproduced",
        "",
        "Ellis & Krah, *Observer-based Resolver Conversion in Industrial Servo Systems*, "
        "PCIM 2001: every claim below is measured through the bit-accurate firmware model "
        "in closed loop with the simulated plant (`rdc-emu paper`).",
        "",
        __doc__.split("\n\n", 1)[1].strip(),
        "",
        "| claim | result | measured | threshold |",
        "|---|---|---|---|",
    ]
    for r in results:
        out.append(
            f"| {r['id']}: {r['claim']} | {'PASS' if r['passed'] else 'FAIL'} | "
            f"{_fmt(r['measured'])} | {_fmt(r['threshold'])} |"
        )
    out.append("")
    for r in results:
        out += [f"## {r['id']}", "", r["claim"] + ".", "", r["detail"] + ".", ""]
        out += [f"Threshold: {r['reason']}", ""]
        for fig in r["figures"]:
            out += [f"![{r['id']}]({fig})", ""]
    out += [
        "## RDC against observer",
        "",
        "In operation (closed loop, sine velocity command) the observer's velocity follows the "
        "true speed without the RDC's lag, because its model is driven by the current:",
        "",
        "![velocity estimate](velocity_estimate_bode.png)",
        "",
        "Under prescribed motion (dynamometer: no current, so no feed-forward) both are "
        "tracking loops of the same bandwidth; the observer's K_IIRD makes it third order:",
        "",
        "![sensor paths](sensor_bode.png)",
        "",
    ]
    out += ["## Scenarios", "", "Overrides on the default scenario, per experiment:", ""]
    out += [f"* `{k}`: " + ", ".join(f"`{o}`" for o in v) for k, v in SCENARIOS.items()]
    out += [
        "",
        "## Notes for the drive engineer",
        "",
        "* C3 is measured on a drive of the paper's time (velocity loop at 4 kHz, 1 kHz "
        "current loop, 16-bit resolver interface so that the open loop can be measured "
        "reliably to 2.5 kHz).  The observer's crossover is then limited by the current loop "
        "and the velocity loop's hold; the emulated drive has no velocity-feedback filter "
        "and no resonance, so both crossovers sit above the paper's 125 / 200 Hz while their "
        "ratio shows the same effect.",
        "* C7: the observed disturbance is the whole compensator output "
        "(K_P s + K_I + K_II/s) e; its K_P s part carries the angle noise, so the "
        "decoupling path filters it (`firmware.decoupling_filter_hz`, 1 kHz).",
        "",
        f"Total run time {wall:.1f} s.",
    ]
    return "\n".join(out) + "\n"
