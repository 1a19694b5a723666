"""The Python API under the CLI, for notebooks and scripts.

>>> from rdc import api
>>> r = api.run({"firmware": {"rdc": "traditional"}}, ["run.duration_s=0.05"])
>>> round(r.metrics["overshoot_pct"], 1)  # doctest: +SKIP
34.6
>>> table = api.sweep("examples/robustness.toml", "out/robustness")  # doctest: +SKIP

``run`` returns the trace (SI columns, numpy arrays), the registers and the same
``summary`` dict that ``rdc-emu run`` writes to ``summary.json``; ``sweep`` runs (or
resumes) a sweep and returns its results table: a pandas DataFrame when pandas is
installed, else a pyarrow Table.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rdc import scenario as scn
from rdc.exec.sweep import run_sweep
from rdc.exec.sweep_parse import load_sweep
from rdc.io.summary import simulate_scenario
from rdc.sil.build import prepare

__all__ = ["RunResult", "load", "run", "sweep"]


@dataclass
class RunResult:
    """One simulated scenario.

    ``scenario``: the resolved scenario; ``trace``: SI columns (``t``, ``theta``, ...,
    see ``rdc-emu run``); ``registers``: the firmware registers per recorded ISR (a
    structured array, empty when not recorded); ``summary``: as ``summary.json``;
    ``metrics``: ``summary["metrics"]``.
    """

    scenario: dict
    trace: dict
    registers: np.ndarray
    summary: dict

    @property
    def metrics(self):
        return self.summary["metrics"]


def _python_value(v):
    """A numpy scalar (``np.int64(3)``, ``np.float64(0.1)``, ``np.bool_``) as the Python
    value it stands for, so both kinds of number are accepted alike; arrays and lists
    element by element."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return [_python_value(x) for x in v.tolist()]
    if isinstance(v, list | tuple):
        return [_python_value(x) for x in v]
    return v


def _dict_overrides(d):
    if not isinstance(d, dict):
        raise scn.ScenarioError("scenario", d, "a dict of sections {section: {key: value}}")
    out = []
    for section, table in d.items():
        if not isinstance(table, dict):
            raise scn.ScenarioError(section, table, f"a table {{key: value}} for [{section}]")
        out += [(section, k, _python_value(v)) for k, v in table.items()]
    return out


def _overrides(overrides):
    """``overrides`` checked: a list (or tuple) of ``"section.key=value"`` strings, as
    ``--set`` takes them (a lone string would be read letter by letter)."""
    allowed = 'a list of "section.key=value" strings (as --set takes them)'
    if isinstance(overrides, str | bytes) or not isinstance(overrides, list | tuple):
        raise scn.ScenarioError("overrides", overrides, allowed)
    out = []
    for o in overrides:
        if isinstance(o, tuple) and len(o) == 3:
            out.append((o[0], o[1], _python_value(o[2])))
        elif isinstance(o, str):
            out.append(o)
        else:
            raise scn.ScenarioError("overrides", o, allowed)
    return out


def _reference(reference):
    """``reference``: False/None (the fixed-point firmware), True or ``"float"`` (its
    float twin), as ``rdc-emu run --reference float``."""
    if reference is None or reference is False:
        return False
    if reference is True or reference == "float":
        return True
    raise scn.ScenarioError("reference", reference, 'False, True or "float"')


def _count(name, value, what):
    """A whole number >= 1 (or None): ``processes`` and ``workers``."""
    if value is None:
        return None
    if isinstance(value, np.integer):
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise scn.ScenarioError(name, value, f"a whole number >= 1 ({what}) or None")
    return value


def load(scenario=None, overrides=()):
    """A resolved scenario from ``None`` (the default), a TOML path, or a dict of sections
    ``{"firmware": {"rdc": "traditional"}, ...}``, plus ``--set``-style overrides.

    Parameters
    ----------
    scenario : None, str, os.PathLike or dict
        The default scenario, a TOML file, or a dict of sections.
    overrides : iterable of str
        ``section.key=value`` texts applied last (as ``--set``).
    """
    overrides = _overrides(overrides)
    if scenario is None or isinstance(scenario, str | Path):
        return scn.load(scenario, overrides)
    return scn.loads("", [*_dict_overrides(scenario), *overrides])


def run(scenario=None, overrides=(), reference=False, firmware_c=None, cflags=""):
    """Simulate one scenario as ``rdc-emu run`` does (registers recorded when
    ``run.record``; a simulation that does not stay finite raises ScenarioError); a
    :class:`RunResult`.  Raises ScenarioError on bad input.  ``firmware_c``: C sources or
    a ``.so`` of an ISR (``rdc_sil.h``) run in place of the model (``rdc-emu run
    --firmware-c``; raises ``rdc.sil.FirmwareCrash`` if it crashes).

    Parameters
    ----------
    scenario : None, str, os.PathLike or dict
        As in :func:`load`.
    overrides : iterable of str
        As in :func:`load`.
    reference : bool
        Run the float twin of the firmware instead of the fixed-point model.
    firmware_c : str, os.PathLike or list of them, optional
        C sources or one prebuilt ``.so`` of an ISR.
    cflags : str
        Extra compiler flags for ``firmware_c``.
    """
    reference = _reference(reference)
    sc = load(scenario, overrides)
    fw = None
    if firmware_c is not None:
        fw = prepare(firmware_c, cflags)
    _, result, summary = simulate_scenario(sc, reference, "<api>", fw)
    regs = result.regs if result.regs is not None else np.zeros(0)
    return RunResult(sc, result.trace, regs, summary)


def sweep(
    spec,
    out,
    workers=None,
    scheduler=None,
    client=None,
    processes=None,
    yes=False,
    force=False,
    progress=None,
):
    """Run or resume a sweep file (a path) into ``out``; its results table.

    Local on all cores by default (``processes``), on Dask with ``workers`` (a local
    cluster), ``scheduler`` (an address) or ``client`` (a ``distributed.Client``).

    Parameters
    ----------
    spec : str or os.PathLike
        The sweep file.
    out : str or os.PathLike
        The output directory (resumable store).
    workers : int, optional
        Dask workers of a local cluster.
    scheduler : str, optional
        Address of a Dask scheduler.
    client : distributed.Client, optional
        A Dask client to run on.
    processes : int, optional
        Local worker processes (default: one per core).
    yes : bool
        Run more than ``MAX_SCENARIOS`` scenarios.
    force : bool
        Replace a different sweep in ``out``.
    progress : callable, optional
        ``progress(done, total)`` as scenarios finish.
    """
    if not isinstance(spec, str | Path):
        raise scn.ScenarioError("spec", spec, "the path of a sweep TOML file")
    processes = _count("processes", processes, "local worker processes")
    workers = _count("workers", workers, "Dask worker processes")
    sw = load_sweep(spec)
    table = run_sweep(
        sw,
        out,
        workers=workers,
        scheduler=scheduler,
        client=client,
        processes=processes,
        yes=yes,
        force=force,
        progress=progress,
    )
    try:
        import pandas  # noqa: F401
    except ImportError:
        return table
    return table.to_pandas()
