"""The options several commands share, as parent parsers, and the one set-up every command
runs before its work (:func:`setup`).

Parent parsers (``argparse`` ``parents=``), built once per parser by :class:`Parents`:

* ``scenario``: the positional ``SCENARIO`` (optional) with ``--set`` and ``--overlay``;
* ``settings``: ``--set`` and ``--overlay`` alone (for commands with their own positionals);
* ``firmware_c``: ``--firmware-c``, ``--cflags`` and ``--isr-timeout`` (the commands that
  run a C ISR in place of the model: run, bode, sweep);
* ``out(default)``: ``--out`` with the command's default directory, and ``--force``.

Nothing heavy is imported here at start-up: ``rdc-emu --help`` stays fast.
"""

import argparse
import os
import sys
from dataclasses import dataclass

FORCE_HELP = "replace --out even if it holds files not written by rdc-emu (they are deleted)"
SET_HELP = (
    "override a scenario value (TOML syntax; bare words are strings; repeatable; wins over "
    "the file and --overlay)"
)
OVERLAY_HELP = "TOML applied on top of the scenario (repeatable, later wins; --set wins)"
SCENARIO_HELP = "scenario TOML file (default: built-in)"


def add_settings(p):
    """``--set`` and ``--overlay`` on parser ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser.
    """
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=SET_HELP)
    p.add_argument("--overlay", action="append", default=[], metavar="FILE", help=OVERLAY_HELP)


def add_out(p, default, help=None, force_help=FORCE_HELP):
    """``--out`` (default directory ``default``) and ``--force`` on parser ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser.
    default : str
        The default output directory.
    help : str, optional
        The help of ``--out``.
    force_help : str
        The help of ``--force``.
    """
    if help is None:
        help = f"output directory (default: {default})"
    p.add_argument("--out", default=default, metavar="DIR", help=help)
    p.add_argument("--force", action="store_true", help=force_help)


def add_firmware_c(p):
    """``--firmware-c``, ``--cflags``, ``--isr-timeout``: a C ISR (rdc_sil.h) instead of
    the model.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser.
    """
    p.add_argument(
        "--firmware-c",
        nargs="+",
        metavar="FILE",
        help="C sources (or one prebuilt .so) of an ISR written against rdc_sil.h "
        "(rdc-emu sil-header), run in the closed loop instead of the model",
    )
    p.add_argument("--cflags", default="", help='extra compiler flags, e.g. --cflags="-O3"')
    p.add_argument(
        "--isr-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="kill the firmware when one ISR takes longer than S seconds (10)",
    )


def _parent():
    return argparse.ArgumentParser(add_help=False)


class Parents:
    """The parent parsers handed to every command's ``add_parser(subparsers, parents)``."""

    def __init__(self):
        self.settings = _parent()
        add_settings(self.settings)
        self.scenario = _parent()
        self.scenario.add_argument("scenario", nargs="?", help=SCENARIO_HELP)
        add_settings(self.scenario)
        self.firmware_c = _parent()
        add_firmware_c(self.firmware_c)

    @staticmethod
    def out(default, help=None, force_help=FORCE_HELP):
        """A fresh parent with ``--out`` (default ``default``) and ``--force``.

        Parameters
        ----------
        default : str
            The default output directory.
        help : str, optional
            The help of ``--out``.
        force_help : str
            The help of ``--force``.
        """
        p = _parent()
        add_out(p, default, help, force_help)
        return p


def input_files(args):
    """The input files a command reads (scenarios, overlays, captures); a directory of
    scenarios (``rdc-emu run DIR/``) stands for its ``*.toml`` files.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    given = []
    for name in ("scenario", "overlay", "file", "capture"):
        v = getattr(args, name, None)
        given += v if isinstance(v, list) else [v] if isinstance(v, str) else []
    files = []
    for p in given:
        if os.path.isdir(p):
            files += [os.path.join(p, f) for f in os.listdir(p) if f.endswith(".toml")]
        else:
            files.append(p)
    return files


def overrides(args):
    """The scenario overrides of ``args``: the ``--overlay`` files' settings, then ``--set``
    (later wins).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``--overlay``, ``--set``).
    """
    if not getattr(args, "overlay", None):
        return list(getattr(args, "set", []))
    from rdc.scenario import overlay_overrides

    return [*overlay_overrides(args.overlay), *args.set]


@dataclass
class Setup:
    """What :func:`setup` prepared for a command.

    ``scenario``: the resolved scenario (None when not loaded); ``overrides``: the
    overlays' and ``--set`` overrides in order; ``firmware``: the prepared C ISR
    (``rdc.sil.build.FirmwareC``) of ``--firmware-c``, or None; ``checked``: what the
    command's ``check`` returned."""

    scenario: dict | None
    overrides: list
    firmware: object
    checked: object


def refuse_inputs_inside_out(args):
    """Exit 2 if an input file lies inside ``--out`` (the output set would delete it).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``--out`` and the input files).
    """
    out = getattr(args, "out", None)
    if out:
        from rdc.io.output import refuse_inputs_inside

        refuse_inputs_inside(out, input_files(args))


_FROM_ARGS = object()


def setup(args, check=None, path=_FROM_ARGS, load=True, out=True):
    """The set-up of every command, before its work, in this order: refuse an input inside
    ``--out``; read the overlays and ``--set``; load the scenario (``path``, default
    ``args.scenario``; skipped with ``load=False``); ``check(setup)`` (the command's own
    refusals, given the Setup so far: ``scenario`` and ``overrides``; its value is
    ``Setup.checked``); check ``--out`` (the output rule of
    ``rdc.io.output``; skipped with ``out=False``); prepare the C firmware of
    ``--firmware-c``.  Any refusal raises ScenarioError (exit 2) before work is done.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    check : callable or None
        ``check(setup) -> object``, raising ScenarioError on input the command refuses.
    path : str or None
        The scenario file (None: the built-in default).
    load : bool
        Load the scenario.
    out : bool
        Apply the input-inside-``--out`` and ``--out`` checks (a sweep's ``--out`` is its
        own resumable store).

    Returns
    -------
    Setup
    """
    if out:
        refuse_inputs_inside_out(args)
    ovr = overrides(args)
    sc = None
    if load:
        from rdc.scenario import load as load_scenario

        sc = load_scenario(args.scenario if path is _FROM_ARGS else path, ovr)
    s = Setup(sc, ovr, None, None)
    if check is not None:
        s.checked = check(s)
    if out:
        from rdc.io.output import check_out_dir

        check_out_dir(args.out, args.force)
    if getattr(args, "firmware_c", None) is not None:
        from rdc.sil.build import prepare

        s.firmware = prepare(args.firmware_c, args.cflags, args.isr_timeout)
    return s


def progress_stream():
    """stderr when it is a terminal (progress bars), else None."""
    return sys.stderr if sys.stderr.isatty() else None
