"""Where ``rdc-emu run --set run.duration_s=0.001`` spends its start-up, phase by phase, in
one fresh process (CPU seconds of this process, warm numba cache): the imports, numba's
first call (its compiler's target set up, then one small function loaded from the cache),
the scenario, the simulation (the closed-loop kernel loaded from the cache), the writing
of trace.npz and summary.json, and the plot (matplotlib's import and plot.png).

    PYTHONPATH=$PWD .venv/bin/python benches/startup_phases.py      # prints the phases
    PYTHONPATH=$PWD .venv/bin/python benches/startup_phases.py --json

``bench_startup.py`` runs it as a subprocess and records the phases.
"""

import json
import os
import sys
import tempfile
import time


def phases():
    """``[(phase, cpu seconds), ...]`` of one start-up, in order."""
    t0 = time.process_time()
    out, last = [], 0.0

    def mark(name):
        nonlocal last
        now = time.process_time() - t0
        out.append((name, now - last))
        last = now

    import numpy  # noqa: F401

    mark("import numpy")
    import numba  # noqa: F401

    mark("import numba")
    import scipy.linalg  # noqa: F401

    mark("import scipy.linalg (the plant's ZOH: expm)")
    from rdc import scenario
    from rdc.io import stream  # noqa: F401
    from rdc.io.output import write_json  # noqa: F401
    from rdc.sim import driver

    mark("import rdc (scenario, sim, io)")
    from rdc.sim.resolver import carrier, resolver_params

    carrier(0.0, resolver_params())
    mark("numba's first call (target set-up, one cached function)")
    sc = scenario.load(None, ["run.duration_s=0.001"])
    model = driver.build(sc)
    mark("scenario and build")
    result = driver.simulate(model)
    mark("simulate (the closed-loop kernel from the cache)")
    from rdc.io import summary

    mark("import rdc.io.summary")
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401

    mark("import matplotlib (figure, Agg)")
    with tempfile.TemporaryDirectory(prefix="rdc-phases-") as d:
        s = summary.summarize(result)
        summary.write_run(d, model, result, s)
        mark("summary, trace.npz, summary.json, plot.png drawn")
        assert sorted(os.listdir(d)) == ["plot.png", "summary.json", "trace.npz"]
    return out


def main():
    ph = phases()
    if "--json" in sys.argv:
        print(json.dumps(ph))
        return
    for name, s in ph:
        print(f"{name:58s} {s:6.3f} s")
    print(f"{'total':58s} {sum(s for _, s in ph):6.3f} s")


if __name__ == "__main__":
    main()
