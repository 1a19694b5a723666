"""``rdc-emu``: the command-line interface (thin over the modules of ``rdc``).

The parser is ``rdc.cli.parser``, the shared options and the set-up every command runs
``rdc.cli.options``, and each command a module of its own (``rdc.cli.run``, ``rdc.cli.bode``,
...) with ``add_parser`` and ``run(args)``.

Exit codes (``rdc.errors``): 0 success, 1 ``paper``: a claim failed, 2 bad input (the message
names the key, the value and what is allowed; nothing is written), 3 the C firmware of
``--firmware-c`` crashed or hung (the message names the ISR; nothing is written), 130
interrupted by SIGINT (Ctrl-C), 143 terminated by SIGTERM (``128 + signal``, the shell's
convention).  Interrupted or terminated, a command removes its temporary output and leaves
``--out`` as it was.

Output directories follow one rule for every command: ``rdc.io.output`` (the whole set is
replaced atomically; a foreign non-empty directory needs ``--force``).
"""

import sys

from rdc.cli.parser import build_parser
from rdc.errors import EXIT_BAD_INPUT, EXIT_OK, FirmwareCrash, Interrupted, ScenarioError
from rdc.io.output import signals_raise

__all__ = ["main"]


def main(argv=None):
    """Run ``rdc-emu`` with the arguments ``argv`` (default ``sys.argv[1:]``); the exit
    code.  An unparsable command line (or none) exits 2 with the usage (SystemExit).

    Parameters
    ----------
    argv : list of str, optional
        The command line without the program name (default ``sys.argv[1:]``).
    """
    args = build_parser().parse_args(argv)
    try:
        with signals_raise():
            return args.func(args)
    except ScenarioError as e:
        print(f"rdc-emu: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError as e:  # one line, never a traceback (run and vectors name the run)
        detail = str(e).splitlines()[0] if str(e) else "no details"
        print(f"rdc-emu: error: out of memory ({detail}); nothing written", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FirmwareCrash as e:
        print(f"rdc-emu: error: {e}; nothing written", file=sys.stderr)
        return e.exit_code
    except BrokenPipeError:  # stdout closed early (``| head``): not an error of ours
        sys.stderr.close()
        return EXIT_OK
    except Interrupted as e:
        out = getattr(args, "out", None)
        note = getattr(e, "note", None)  # what the command leaves, when not "as it was"
        kept = f"; {note}" if note else f"; {out} left as it was" if out else ""
        print(f"rdc-emu: {e.args[0]}: stopped, temporary output removed{kept}", file=sys.stderr)
        return 128 + e.signum
