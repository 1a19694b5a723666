"""``rdc-emu run a.toml b.toml ... --out DIR``: many scenario files in one process group.

Every file is validated first: a bad one is reported by name and nothing runs (with
``--keep-going`` the good ones run and the bad are listed, exit 2).  The runs are spread
over this machine's cores; each writes its usual outputs to ``DIR/<stem>/`` and
``DIR/summary.csv`` holds one row per scenario (its metrics and faults).  ``DIR`` as a
whole follows the output rule of :mod:`rdc.io.output` (replaced atomically, nothing of an
earlier run kept).
"""

import csv
import os
import sys
import time
from pathlib import Path

from rdc import scenario as scn
from rdc.exec.sweep_run import METRIC_COLUMNS, metric_columns
from rdc.fmt import csv_cell
from rdc.io.output import BATCH_MARKER, MARKER, check_out_dir, output_dir
from rdc.io.summary import simulate_scenario, write_run
from rdc.progress import Progress
from rdc.sim.pool import run_jobs


def scenario_files(paths):
    """The files named, directories expanded to their ``*.toml`` (sorted).

    Parameters
    ----------
    paths : iterable of str
        Scenario files and directories.
    """
    files = []
    for p in paths:
        if os.path.isdir(p):
            found = sorted(Path(p).glob("*.toml"))
            if not found:
                raise scn.ScenarioError("scenario", str(p), "a directory holding *.toml files")
            files += [str(f) for f in found]
        else:
            files.append(str(p))
    return files


def _run_one(path, sc, dest, reference):
    t0 = time.perf_counter()
    os.makedirs(dest)
    model, result, summary = simulate_scenario(sc, reference, path)
    write_run(dest, model, result, summary)
    return summary, time.perf_counter() - t0


def run_files(paths, out_dir, overrides, reference, force=False, keep_going=False):
    """Run several scenario files into ``out_dir/<stem>/`` and ``out_dir/summary.csv`` (the
    module docstring); the exit code (0, or 2 when a file is bad).

    Parameters
    ----------
    paths : iterable of str
        Scenario files and directories (``scenario_files``).
    out_dir : str
        The batch's ``--out``.
    overrides : list
        ``--set`` overrides applied to every file.
    reference : str or None
        ``"float"``: the float twin.
    force : bool
        As ``rdc.io.output.check_out_dir``.
    keep_going : bool
        Run the good files when some are bad (exit 2 still).
    """
    files = scenario_files(paths)
    stems = {}
    for f in files:
        stem = Path(f).stem
        if stem in (MARKER, "summary.csv") or stem.startswith((".rdc-tmp-", ".rdc-old-")):
            raise scn.ScenarioError(
                "scenario",
                f,
                "a file whose name is not one rdc-emu keeps for itself",
                f"is named {stem!r}, a name the output directory uses itself; rename it",
            )
        if stem in stems:
            raise scn.ScenarioError(
                "scenario",
                f,
                "files with distinct names (each run goes to DIR/<stem>/)",
                f"has the same stem {stem!r} as {stems[stem]}; rename one of them",
            )
        stems[stem] = f
    good, bad = [], []
    for f in files:
        try:
            good.append((f, scn.load(f, overrides)))
        except scn.ScenarioError as e:
            bad.append((f, e))
    for f, e in bad:
        print(f"rdc-emu: error: {f}: {e}", file=sys.stderr)
    if bad and (not keep_going or not good):
        if not good:
            print(
                f"rdc-emu: all {len(files)} scenario files are bad; nothing was run and "
                f"{out_dir} is left as it was",
                file=sys.stderr,
            )
            return 2
        print(
            f"rdc-emu: {len(bad)} of {len(files)} scenario files are bad; nothing was run "
            "(--keep-going runs the good ones)",
            file=sys.stderr,
        )
        return 2
    check_out_dir(out_dir, force)
    rows = {}
    with output_dir(out_dir, BATCH_MARKER, force, keep_nested=False) as tmp:
        jobs = [(f, sc, os.path.join(tmp, Path(f).stem), reference == "float") for f, sc in good]

        with Progress(len(jobs), "scenario", sys.stderr, desc="run") as bar:

            def done(job, res):
                rows[job[0]] = res  # (summary, wall time)
                bar.update(1)

            run_jobs(_run_one, jobs, done)
        with open(os.path.join(tmp, "summary.csv"), "w", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["scenario", "file", *METRIC_COLUMNS, "wall_s"])
            for f, _ in good:
                summary, wall = rows[f]
                m = metric_columns(summary["metrics"])
                w.writerow([Path(f).stem, f, *(csv_cell(m[c]) for c in METRIC_COLUMNS), repr(wall)])
    _print_table(rows, good, out_dir)
    if bad:
        print(
            f"rdc-emu: ran {len(good)} scenarios; {len(bad)} bad files not run: "
            + ", ".join(f for f, _ in bad),
            file=sys.stderr,
        )
        return 2
    return 0


def _print_table(rows, good, out_dir):
    cols = ("rise_time_s", "overshoot_pct", "settling_time_s", "err_rms", "faults")
    w = max([len(Path(f).stem) for f, _ in good] + [8])
    print(f"rdc-emu run -> {out_dir}/  ({len(good)} scenarios; summary.csv)")
    print(f"  {'scenario':<{w}}  " + "  ".join(f"{c:>15}" for c in cols))
    for f, _ in good:
        m = metric_columns(rows[f][0]["metrics"])
        cells = []
        for c in cols:
            v = m[c]
            cells.append(f"{v:>15.4g}" if isinstance(v, float) else f"{(v or '-')!s:>15}")
        print(f"  {Path(f).stem:<{w}}  " + "  ".join(cells))
