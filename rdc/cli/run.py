"""``rdc-emu run``: one scenario, several scenario files, or a C ISR in the loop."""

import os

from rdc import scenario as scn
from rdc.io.output import check_out_dir, output_dir
from rdc.io.summary import print_table, simulate_scenario, write_run


def run_command(
    path, out_dir, overrides, reference, force=False, keep_going=False, firmware_c=None, cflags=""
):
    """``rdc-emu run [SCENARIO ...]``: one scenario into ``out_dir``, or several (files or
    directories of ``*.toml``) into ``out_dir/<stem>/`` plus ``summary.csv``.
    ``firmware_c``: ``(files, isr_timeout_s)`` of a C ISR to run instead of the model
    (``rdc.sil``), one scenario only."""
    if firmware_c is not None:
        return _run_c(path, out_dir, overrides, reference, force, firmware_c, cflags)
    if isinstance(path, list | tuple):
        if len(path) > 1 or (len(path) == 1 and os.path.isdir(path[0])):
            from rdc.exec.batch import run_files

            return run_files(path, out_dir, overrides, reference, force, keep_going)
        path = path[0] if path else None
    sc = scn.load(path, overrides)
    check_out_dir(out_dir, force)
    model, result, summary = simulate_scenario(sc, reference == "float", path)
    with output_dir(out_dir, "run", force) as tmp:
        write_run(tmp, model, result, summary)
    print_table(summary, out_dir)
    return 0


def _run_c(path, out_dir, overrides, reference, force, firmware_c, cflags):
    from rdc.sil.build import prepare

    files, timeout_s = firmware_c
    paths = list(path) if isinstance(path, list | tuple) else ([path] if path else [])
    if len(paths) > 1 or (paths and os.path.isdir(paths[0])):
        raise scn.ScenarioError("--firmware-c", " ".join(files), "one scenario file per run")
    if reference:
        raise scn.ScenarioError("--reference", reference, "absent with --firmware-c")
    path = paths[0] if paths else None
    sc = scn.load(path, overrides)
    check_out_dir(out_dir, force)
    firmware = prepare(files, cflags, timeout_s)
    model, result, summary = simulate_scenario(sc, False, path, firmware)
    with output_dir(out_dir, "run", force) as tmp:
        write_run(tmp, model, result, summary)
    print_table(summary, out_dir)
    return 0
