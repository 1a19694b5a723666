"""Atomic output: results are written to a temporary directory and moved into place,
so a crash never leaves a half-written ``trace.npz``, ``summary.json`` or ``plot.png``."""

import json
import os
import shutil
import tempfile
from contextlib import contextmanager


@contextmanager
def atomic_dir(out_dir):
    """Yield a temporary directory beside ``out_dir``; on success its files replace
    the same names in ``out_dir`` (each by an atomic ``os.replace``)."""
    out_dir = os.path.abspath(out_dir)
    parent = os.path.dirname(out_dir)
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".rdc-tmp-", dir=parent)
    try:
        yield tmp
        os.makedirs(out_dir, exist_ok=True)
        for name in sorted(os.listdir(tmp)):
            os.replace(os.path.join(tmp, name), os.path.join(out_dir, name))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def check_out_dir(out_dir):
    """Raise ScenarioError (exit 2) before any work if ``out_dir`` cannot be the output
    directory: an existing non-directory, or a parent that is a file."""
    from rdc.scenario import ScenarioError

    p = os.path.abspath(out_dir)
    if os.path.exists(p) and not os.path.isdir(p):
        raise ScenarioError("--out", out_dir, "a directory (this path exists and is a file)")
    parent = os.path.dirname(p)
    while parent and not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if parent and not os.path.isdir(parent):
        raise ScenarioError("--out", out_dir, f"a path whose parent {parent} is a directory")
    if parent and not os.access(parent, os.W_OK):
        raise ScenarioError("--out", out_dir, f"a writable location ({parent} is not)")


def _default(o):
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=2, default=_default, allow_nan=False)
        f.write("\n")
