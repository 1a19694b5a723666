"""The README's quoted outputs, generated from the code (``make docs``).

A generated block in README.md sits between ``<!-- BEGIN generated: NAME -->`` and
``<!-- END generated: NAME -->``; ``BLOCKS[NAME]()`` produces its text by running the
command the README shows.  ``make docs`` rewrites every block; ``tests/test_readme.py``
fails when a block differs from what the code gives now, so a number in the README is
always one a fresh clone reproduces.  Timings are never quoted in a block (they depend on
the machine); the benches' figures are in benches/README.md with the machine they ran on.

    PYTHONPATH=. .venv/bin/python docs/readme_blocks.py            # rewrite README.md
    PYTHONPATH=. .venv/bin/python docs/readme_blocks.py --check    # exit 1 if stale
"""

import contextlib
import io
import json
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BLOCK = re.compile(
    r"(<!-- BEGIN generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)"
    r"(<!-- END generated: (?P=name) -->)",
    re.S,
)


def _run(argv):
    """``rdc-emu ARGV`` in this process: (exit code, stdout)."""
    from rdc.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        rc = main(argv)
    return rc, buf.getvalue()


def calibrate():
    """The calibration example's output (README: "Resolver calibration"), as it prints it."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [
            "calibrate",
            "--set",
            "resolver.quadrature_deg=5",
            "--set",
            "resolver.amplitude_imbalance=0.03",
            "--set",
            "resolver.envelope_offset_sin=0.02",
            "--apply",
            "--out",
            f"{tmp}/cal",
        ]
        rc, out = _run(argv)
        assert rc == 0, out
    lines = [ln for ln in out.splitlines()[1:] if "fit residual" not in ln]
    return "".join(f"    # {ln.strip()}\n" for ln in lines)


def datasheet():
    """The default datasheet table beside the AD2S1210's (README: "Datasheet")."""
    with tempfile.TemporaryDirectory() as tmp:
        rc, out = _run(["datasheet", "--compare", "ad2s1210", "--out", f"{tmp}/ds"])
        assert rc == 0, out
        md = Path(tmp, "ds", "datasheet.md").read_text()
    rows = [ln for ln in md.splitlines() if ln.startswith("|")]
    return "\n".join(rows[:16]) + "\n"


def ranges():
    """The default scenario's register table, its least-headroom rows (README:
    "Fixed-point analysis") and what fixed point costs against the float twin."""
    with tempfile.TemporaryDirectory() as tmp:
        rc, out = _run(["ranges", "--against", "float", "--out", f"{tmp}/r"])
        assert rc == 0, out
        data = json.loads(Path(tmp, "r", "ranges.json").read_text())
        md = Path(tmp, "r", "ranges.md").read_text()
    keep = ("sin_res", "amp2", "pres", "err", "v_o", "a_o", "i_int", "i_cmd")
    lines = md.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    rows = lines[start:end]  # the first table: the registers
    table = rows[:2] + [r for r in rows[2:] if r.split("|")[1].strip().strip("`") in keep]
    c = data["against_float"]["consequences"]
    lines = [
        *table,
        "",
        "Against the float twin on the same ISR inputs (`--against float`):",
        "",
        f"* angle estimate error: {c['angle_error_arcmin_max']:.4g} arcmin max, "
        f"{c['angle_error_arcmin_rms']:.4g} arcmin rms",
        f"* velocity estimate error: {c['velocity_error_rpm_rms']:.4g} rpm rms",
        f"* current command error: {c['current_error_a_rms']:.4g} A rms",
    ]
    return "\n".join(lines) + "\n"


BLOCKS = {"calibrate": calibrate, "datasheet": datasheet, "ranges": ranges}


def render(text, names=None):
    """``text`` with every generated block (or those in ``names``) made anew."""

    def fill(m):
        name = m.group("name")
        if names is not None and name not in names:
            return m.group(0)
        return m.group(1) + BLOCKS[name]() + m.group(4)

    return BLOCK.sub(fill, text)


def blocks(text):
    """``{name: body}`` of the generated blocks in ``text``."""
    return {m.group("name"): m.group("body") for m in BLOCK.finditer(text)}


def main(argv):
    text = README.read_text()
    new = render(text)
    if "--check" in argv:
        stale = [n for n, b in blocks(text).items() if blocks(new)[n] != b]
        if stale:
            print("README.md: stale generated blocks: " + ", ".join(stale) + " (make docs)")
            return 1
        return 0
    README.write_text(new)
    print(f"README.md: {len(blocks(new))} generated blocks written")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
