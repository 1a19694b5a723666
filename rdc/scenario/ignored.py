"""Settings a command sets itself: the one table of them, and the refusal of a scenario that
sets them anyway.

``bode`` and ``tune`` choose each dwell's length and recording, ``datasheet`` each
measurement's, ``calibrate`` its run's (and its motion), ``vectors`` records every register
of every ISR: a scenario that sets those
keys to other than their defaults would be silently ignored, so it is refused (exit 2)
naming the key.
"""

from rdc.errors import ScenarioError
from rdc.scenario.schema import SCHEMA

IGNORED_KEYS = {
    "vectors": ("run.decimate", "run.record"),
    "bode": ("run.duration_s", "run.decimate", "run.record"),
    "datasheet": ("run.duration_s", "run.decimate", "run.record"),
    "calibrate": ("run.duration_s", "run.decimate", "run.record"),
}


def refuse_ignored(sc, names, command, why):
    """Raise ScenarioError (exit 2) if the resolved scenario ``sc`` sets any of ``names``
    (``"section.key"``) to other than its default: ``command`` would ignore it, ``why``.

    Parameters
    ----------
    sc : dict
        The resolved scenario.
    names : iterable of str
        ``"section.key"`` names (e.g. ``IGNORED_KEYS[command]``).
    command : str
        The command named in the message.
    why : str
        Why the command ignores them.
    """
    defaults = {f.name: f.default for f in SCHEMA}
    for name in names:
        section, key = name.split(".", 1)
        if section not in sc:
            continue
        value = sc[section][key]
        if value != defaults[name]:
            raise ScenarioError(
                name,
                value,
                f"the default {defaults[name]!r}",
                reason=f"does not apply to {command} ({why}); remove it",
            )
