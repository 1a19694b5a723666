"""``rdc-emu run``: one scenario, several scenario files, or a C ISR in the loop."""

import os

from rdc import scenario as scn
from rdc.io.export import export_into
from rdc.io.output import check_out_dir, output_dir
from rdc.io.summary import print_table, simulate_scenario, write_run


def run_command(
    path,
    out_dir,
    overrides,
    reference,
    force=False,
    keep_going=False,
    firmware_c=None,
    cflags="",
    export=(),
):
    """``rdc-emu run [SCENARIO ...]``: one scenario into ``out_dir``, or several (files or
    directories of ``*.toml``) into ``out_dir/<stem>/`` plus ``summary.csv``.
    ``firmware_c``: ``(files, isr_timeout_s)`` of a C ISR to run instead of the model
    (``rdc.sil``), one scenario only.  ``export``: formats of ``rdc.io.export`` to write
    beside each trace.npz."""
    if firmware_c is not None:
        return _run_c(path, out_dir, overrides, reference, force, firmware_c, cflags, export)
    if isinstance(path, list | tuple):
        if len(path) > 1 or (len(path) == 1 and os.path.isdir(path[0])):
            from rdc.exec.batch import run_files

            rc = run_files(path, out_dir, overrides, reference, force, keep_going)
            if export:  # each member that has a trace (a failed one has none)
                for name in sorted(os.listdir(out_dir)):
                    if os.path.isfile(os.path.join(out_dir, name, "trace.npz")):
                        export_into(os.path.join(out_dir, name), export)
            return rc
        path = path[0] if path else None
    sc = scn.load(path, overrides)
    _check_export(sc, export)
    check_out_dir(out_dir, force)
    model, result, summary = simulate_scenario(sc, reference == "float", path)
    with output_dir(out_dir, "run", force) as tmp:
        write_run(tmp, model, result, summary)
        if export and sc["run"]["record"]:
            export_into(tmp, export)
    print_table(summary, out_dir)
    return 0


def _run_c(path, out_dir, overrides, reference, force, firmware_c, cflags, export=()):
    from rdc.io.report_c import print_table_c
    from rdc.sil.build import prepare

    files, timeout_s = firmware_c
    paths = list(path) if isinstance(path, list | tuple) else ([path] if path else [])
    if len(paths) > 1 or (paths and os.path.isdir(paths[0])):
        raise scn.ScenarioError("--firmware-c", " ".join(files), "one scenario file per run")
    if reference:
        raise scn.ScenarioError("--reference", reference, "absent with --firmware-c")
    path = paths[0] if paths else None
    sc = scn.load(path, overrides)
    _check_export(sc, export)
    check_out_dir(out_dir, force)
    firmware = prepare(files, cflags, timeout_s)
    model, result, summary = simulate_scenario(sc, False, path, firmware)
    with output_dir(out_dir, "run", force) as tmp:
        write_run(tmp, model, result, summary)
        if export and sc["run"]["record"]:
            export_into(tmp, export)
    print_table_c(summary, out_dir)
    return 0


def _check_export(sc, export):
    if export and not sc["run"]["record"]:
        raise scn.ScenarioError(
            "--export", export[0], "absent with run.record = false (no trace is written)"
        )
