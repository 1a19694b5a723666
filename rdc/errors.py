"""The exceptions the commands turn into exit codes, and the codes.

Every floor raises these; only the command line (``rdc.cli``) catches them and exits:

======================  ====  ==========================================================
exception               exit  meaning
======================  ====  ==========================================================
(success)               0
(a paper claim failed)  1     ``rdc-emu paper`` only
:class:`ScenarioError`  2     bad input: the message names the key, the value and what is
                              allowed; nothing is written
:class:`FirmwareCrash`  3     the C firmware of ``--firmware-c`` crashed or hung
:class:`Interrupted`    130   SIGINT (``128 + signum``)
:class:`Interrupted`    143   SIGTERM
======================  ====  ==========================================================
"""

import signal

from rdc.fmt import fmt_value

EXIT_OK = 0
EXIT_CLAIM_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_FIRMWARE_CRASH = 3


class ScenarioError(ValueError):
    """A scenario file, string or override that cannot be used.

    Parameters
    ----------
    key : str
        What is wrong: ``"section.key"``, a section name, ``"file"`` (the file cannot be
        read or parsed) or ``"override"`` (a malformed ``--set`` text).
    value : object
        The offending value (as given, before conversion).
    allowed : str
        What would be accepted, e.g. ``"a number in 10..4000 [Hz]"``.
    reason : str, optional
        The text after ``"key = value: "``; default ``"must be " + allowed``.
    """

    def __init__(self, key, value, allowed, reason=None):
        self.key = key
        self.value = value
        self.allowed = allowed
        self.reason = reason if reason is not None else f"must be {allowed}"
        super().__init__(f"{key} = {fmt_value(value)}: {self.reason}")


class SweepError(ScenarioError):
    """A sweep file that cannot be used (exit 2); the key is ``sweep.*``, ``set.*`` or
    ``axes.*`` (or the scenario key an axis names)."""


class FirmwareCrash(RuntimeError):
    """The user's firmware crashed or hung in its child process (the CLI exits 3)."""

    exit_code = EXIT_FIRMWARE_CRASH


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which.  The CLI exits ``128 + signum``."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
