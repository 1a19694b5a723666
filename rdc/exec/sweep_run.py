"""Run scenarios for sweeps and batches: one scenario to one row of metrics.

A row holds the scenario's metrics flattened to scalar columns: the step metrics,
``err_rms``, ``v_ripple_rms``, the saturation counters as ``sat_adc`` ... ``sat_cur``
and the fault flags as one string ``faults`` (names joined by ``;``, empty when none).
These are exactly the figures of ``summary.json``'s ``metrics`` (``rdc-emu run``).
"""

import math
import time

import numpy as np

from rdc.exec.batch_build import prime
from rdc.exec.sweep_columns import METRIC_COLUMNS, SATURATION_COLUMNS
from rdc.io.summary import model_metrics, summarize
from rdc.sil.loop import simulate
from rdc.sim.batch import batchable, run_batch
from rdc.sim.driver import build
from rdc.sim.metrics import finish
from rdc.sim.timeline import PLANT_COLUMNS


def metric_columns(metrics):
    """``summary.json``'s ``metrics`` dict flattened to the row columns.

    Parameters
    ----------
    metrics : dict
        ``summary.json``'s ``metrics``.
    """
    row = {}
    for k in METRIC_COLUMNS:
        if k in SATURATION_COLUMNS:
            sat = metrics.get("saturation")  # absent for C firmware (rdc.sil)
            row[k] = None if sat is None else int(sat[k])
        elif k == "faults":
            row[k] = ";".join(metrics["faults"]) if "faults" in metrics else None
        else:
            row[k] = metrics.get(k)
    return row


def selected_columns(names):
    """The metric columns a sweep's ``metrics`` list selects (None = all), in row order.

    Parameters
    ----------
    names : iterable of str or None
        A sweep file's ``metrics`` (``METRIC_NAMES``).
    """
    if names is None:
        return METRIC_COLUMNS
    want = set(names)
    if "saturation" in want:
        want |= set(SATURATION_COLUMNS)
    return tuple(c for c in METRIC_COLUMNS if c in want)


def run_scenario(sc, firmware=None):
    """Simulate a resolved scenario (registers not recorded); its summary dict.
    ``firmware``: a C ISR (``rdc.sil.build.FirmwareC``) in place of the model.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    firmware : rdc.sil.build.FirmwareC or None
        A C ISR in place of the model.
    """
    model = build(sc)
    result = simulate(model, record_regs=False, firmware=firmware)
    summary = summarize(result)
    # the kept rows of the plant's columns (all, or a bounded subsample): did the run stay
    # finite?  (A C firmware without estimates leaves p_est/v_est NaN by design.)
    summary["finite"] = bool(
        all(np.all(np.isfinite(result.trace[c])) for c in PLANT_COLUMNS if c in result.trace)
    )
    return summary


NON_FINITE = "non_finite"  # the fault string of a row whose simulation diverged


def finite_metrics(row, summary):
    """The metric columns with every non-finite figure as None and ``non_finite`` added to
    the faults when the simulation diverged (a trace column or a figure not finite): a
    sweep over extreme settings keeps the row (``rdc-emu run`` refuses such a scenario).

    Parameters
    ----------
    row : dict
        ``metric_columns`` of the summary (changed in place and returned).
    summary : dict
        ``run_scenario``'s summary (its ``finite`` flag).
    """
    bad = not summary.get("finite", True)
    for k, v in row.items():
        if isinstance(v, float) and not math.isfinite(v):
            row[k] = None
            bad = True
    if bad:
        row["faults"] = ";".join(f for f in (row.get("faults") or "", NON_FINITE) if f)
    return row


def _row(sweep, cols, index, sc, summary, wall_s):
    """A result row (``sweep_rows``) of scenario ``index`` from its summary."""
    m = finite_metrics(metric_columns(summary["metrics"]), summary)
    row = {"index": int(index)}
    for a in sweep.axes:
        section, key = a.key.split(".", 1)
        row[a.key] = sc[section][key]
    row["run.seed"] = sc["run"]["seed"]
    row.update((c, m[c]) for c in cols)
    if "ranges" in summary:  # [sweep] ranges: kept per scenario in the batch files
        row["ranges"] = summary["ranges"]
    row["wall_s"] = wall_s
    return row


def sweep_rows(sweep, indices):
    """The result rows of the sweep's scenarios ``indices`` (runs in a worker process).

    Each row: ``index``, every axis value by its key, ``run.seed``, the selected metric
    columns, ``wall_s`` (this scenario's build + simulation + summary time).

    The scenarios the batch kernel can hold (``rdc.sim.batch.batchable``: the model's
    fixed-point firmware without range collection) are built one by one and then run
    together in batch-kernel calls (their ``wall_s``: the build plus an equal share of the
    batch's run); a C firmware and ``run.ranges`` run one by one (``run_scenario``).
    Every row is the same as ``run_scenario``'s (``tests/test_batch_kernel.py``).

    Parameters
    ----------
    sweep : rdc.exec.sweep_spec.Sweep
    indices : iterable of int >= 0
        Scenario indices of the sweep.
    """
    cols = selected_columns(sweep.metrics)
    indices = list(indices)
    prime(sweep, indices)  # the batch build: every placement of the batch in one pass
    rows = [None] * len(indices)
    held = []  # (position, index, scenario, model, build time) for the batch kernel
    for pos, i in enumerate(indices):
        t0 = time.perf_counter()
        sc = sweep.scenario(i)
        if sweep.firmware is None:
            model = build(sc)
            if batchable(model):
                held.append((pos, i, sc, model, time.perf_counter() - t0))
                continue
        summary = run_scenario(sc, sweep.firmware)
        rows[pos] = _row(sweep, cols, i, sc, summary, time.perf_counter() - t0)
    if held:
        t0 = time.perf_counter()
        results = run_batch([h[3] for h in held])
        share = (time.perf_counter() - t0) / len(held)
        for (pos, i, sc, _model, t_build), r in zip(held, results, strict=True):
            summary = {"metrics": model_metrics(finish(r.metrics), r.fw_state), "finite": r.finite}
            rows[pos] = _row(sweep, cols, i, sc, summary, t_build + share)
    return rows
