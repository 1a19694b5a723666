"""Every ``rdc-emu`` command of README.md runs as written, in order, from a fresh copy of
the repository's files after ``make run`` (the command `.venv/bin/rdc-emu` is this
interpreter's ``rdc.cli``).

A command that needs something outside this machine (a Dask scheduler on another host)
says so on its line with a comment containing ``needs``; those are skipped.  Every other
command must exit 0 (``paper``: 0 or 1, a claim's verdict).
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
CODE_LINE = re.compile(r"^( {4}|\t)(\.venv/bin/rdc-emu\b.*)$")


def readme_commands(text):
    """The README's command lines (continuations joined), in order."""
    out, pending = [], None
    in_fence = False
    for line in text.splitlines():
        if line.startswith("```"):
            in_fence = not in_fence
            continue
        if pending is not None:
            pending += " " + line.strip()
            if not pending.endswith("\\"):
                out.append(pending)
                pending = None
            else:
                pending = pending[:-1].rstrip()
            continue
        m = CODE_LINE.match(line) or (in_fence and re.match(r"^()(\.venv/bin/rdc-emu\b.*)$", line))
        if not m:
            continue
        cmd = m.group(2).rstrip()
        if cmd.endswith("\\"):
            pending = cmd[:-1].rstrip()
        else:
            out.append(cmd)
    return out


def _strip_comment(cmd):
    """The shell line without its trailing ``# comment`` (quotes respected)."""
    quote = None
    for i, ch in enumerate(cmd):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or cmd[i - 1].isspace()):
            return cmd[:i].rstrip(), cmd[i + 1 :].strip()
    return cmd, ""


@pytest.fixture(scope="module")
def fresh_clone(tmp_path_factory):
    """The repository's files (what a clone has) in a new directory, with `.venv/bin/rdc-emu`
    running this interpreter, after `make run` (`rdc-emu run --out out`)."""
    dest = tmp_path_factory.mktemp("clone")
    files = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.split(b"\0")
    for f in files:
        if not f:
            continue
        src = ROOT / f.decode()
        if src.is_file():
            target = dest / f.decode()
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)
    (dest / ".venv" / "bin").mkdir(parents=True)
    shim = dest / ".venv" / "bin" / "rdc-emu"
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m rdc.cli "$@"\n')
    shim.chmod(0o755)
    build = ROOT / "build"
    if build.is_dir():
        shutil.copytree(build, dest / "build", dirs_exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(dest))
    subprocess.run([str(shim), "run", "--out", "out"], cwd=dest, env=env, check=True)
    return dest, env


def test_readme_has_commands():
    assert len(readme_commands(README.read_text())) >= 10


@pytest.mark.slow
def test_every_readme_command_runs_as_written(fresh_clone):
    dest, env = fresh_clone
    failed = []
    for cmd in readme_commands(README.read_text()):
        line, comment = _strip_comment(cmd)
        if "needs" in comment:
            continue
        res = subprocess.run(
            ["bash", "-c", line], cwd=dest, env=env, capture_output=True, text=True, timeout=600
        )
        ok = res.returncode == 0 or (" paper" in line and res.returncode == 1)
        if not ok:
            failed.append(f"{line}\n  -> exit {res.returncode}: {res.stderr.strip()[-400:]}")
    assert failed == [], "\n".join(failed)


def test_parser_joins_continuations():
    text = "    .venv/bin/rdc-emu plot DIR --metric m \\\n        --x a   # note\n"
    assert readme_commands(text) == [".venv/bin/rdc-emu plot DIR --metric m --x a   # note"]
    assert _strip_comment('.venv/bin/rdc-emu run --cflags="-O3 #x"  # y') == (
        '.venv/bin/rdc-emu run --cflags="-O3 #x"',
        "y",
    )


@pytest.mark.slow
def test_generated_blocks_are_what_the_code_gives():
    """Every number the README quotes in a generated block is reproduced by the code now
    (``make docs`` rewrites them)."""
    sys.path.insert(0, str(ROOT / "docs"))
    import readme_blocks

    text = README.read_text()
    have = readme_blocks.blocks(text)
    assert set(have) == set(readme_blocks.BLOCKS)
    want = readme_blocks.blocks(readme_blocks.render(text))
    stale = [name for name in have if have[name] != want[name]]
    assert stale == [], f"README.md blocks {stale} differ from the code: run make docs"
