"""The batch build of a sweep: the costly, vectorisable part of compiling many scenarios
done once for a whole batch before its scenarios are resolved one by one.

Compiling a scenario's firmware (``firmware_model.params.compile_params``) places the
tracking loop for ``firmware.bandwidth_hz``: a bisection of 80 steps, each evaluating the
discrete loop's response, ~6 ms of the ~7 ms a 0.1 s scenario costs on the per-scenario
path.  :func:`prime` places every scenario of a batch in one vectorised pass
(``firmware_model.loop_model.place_many``, bit for bit the one-loop bisection:
``tests/test_batch_kernel.py``) and the scenarios' own compiles then find their
placement made.

The placement inputs of a scenario (``run.isr_hz``, ``firmware.rdc``,
``firmware.bandwidth_hz``, ``firmware.kii``, ``firmware.kii_fraction``) are read from
the sweep without resolving it: the axis value when one of them is an axis, else the base
scenario's (with ``[set]``).  That reading only decides what is placed ahead: a scenario
whose placement was not made ahead (or an invalid setting, skipped here) is placed or
refused by its own compile with ``rdc-emu run``'s message, so nothing a scenario gives
depends on this module.
"""

from firmware_model.loop_model import place_many
from rdc import scenario as scn
from rdc.sim.pool import cores, run_jobs

# The scenario keys the placement of one loop depends on, in place_many's key order.
PLACEMENT_KEYS = (
    ("firmware", "bandwidth_hz"),
    ("run", "isr_hz"),
    ("firmware", "rdc"),
    ("firmware", "kii"),
    ("firmware", "kii_fraction"),
)
FLOAT_KEYS = ("bandwidth_hz", "isr_hz", "kii", "kii_fraction")
#: Scenarios validated per pass (each pass places its scenarios first).
CHUNK = 4096
#: Sweeps of fewer scenarios are validated in this process (a pool costs ~0.1 s).
PARALLEL_MIN = 512


def _as_config(key, v):
    """A placement input as ``FirmwareConfig`` holds it (floats for the float keys)."""
    if key in FLOAT_KEYS and v is not None and not isinstance(v, bool):
        try:
            return float(v)
        except (TypeError, ValueError):
            return v
    return v


# The base's placement inputs by (base text, [set]): every batch of a sweep reads them.
_BASES = {}


def _base(sweep):
    """The placement inputs of the base scenario with ``[set]`` (None if it is bad: the
    validation names the problem)."""
    key = (sweep.base_text, repr(sweep.fixed))
    if key not in _BASES:
        try:
            sc = scn.loads(sweep.base_text, list(sweep.fixed))
            _BASES[key] = {f"{s}.{k}": sc[s][k] for s, k in PLACEMENT_KEYS}
        except scn.ScenarioError:
            _BASES[key] = None
        if len(_BASES) > 64:
            _BASES.pop(next(iter(_BASES)))
    return _BASES[key]


def placement_keys(sweep, indices):
    """The placement key (``place_many``) of each scenario in ``indices``.

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    indices : iterable of int in 0..count-1
        Scenario indices.
    """
    base = _base(sweep)
    if base is None:
        return []
    names = [f"{s}.{k}" for s, k in PLACEMENT_KEYS]
    axes = {a.key for a in sweep.axes} & set(names)
    if not axes:  # one placement for the whole sweep
        indices = list(indices)[:1]
    keys = []
    for i in indices:
        vals = dict(base)
        if axes:
            vals.update((k, v) for k, v in sweep.axis_values(i).items() if k in axes)
        keys.append(tuple(_as_config(n.split(".")[1], vals[n]) for n in names))
    return keys


def prime(sweep, indices):
    """Place the tracking loops of the scenarios ``indices`` in one vectorised pass (the
    module docstring).

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    indices : iterable of int in 0..count-1
        Scenario indices.
    """
    place_many(placement_keys(sweep, indices))


def _first_bad(sweep, start, stop):
    """The first index in ``start .. stop - 1`` whose scenario is refused, or None."""
    prime(sweep, range(start, stop))
    for i in range(start, stop):
        try:
            sweep.scenario(i)
        except scn.ScenarioError:  # SweepError too; the caller raises it again
            return i
    return None


def validate_all(sweep, chunk=CHUNK, processes=None):
    """Load every scenario of the sweep (the same checks and messages as ``rdc-emu run``,
    ``rdc.exec.sweep_spec.validate_all``), each chunk's placements made first in one pass,
    the chunks on this machine's cores; the first bad scenario (lowest index) raises
    SweepError naming the axis and the scenario index.

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    chunk : int >= 1
        Scenarios per pass at most.
    processes : int >= 1, optional
        Worker processes (default: all cores; sweeps under ``PARALLEL_MIN`` scenarios and
        one process run here).
    """
    n = processes or cores()
    count = sweep.count
    if n <= 1 or count < PARALLEL_MIN:
        for s in range(0, count, chunk):
            i = _first_bad(sweep, s, min(count, s + chunk))
            if i is not None:
                sweep.scenario(i)  # raises the scenario's own error here
        return
    size = max(1, min(chunk, -(-count // (4 * n))))
    jobs = [(sweep, s, min(count, s + size)) for s in range(0, count, size)]
    bad = []
    run_jobs(_first_bad, jobs, lambda job, i: bad.append(i) if i is not None else None, n)
    if bad:
        sweep.scenario(min(bad))  # raises the scenario's own error here
