"""FirmwareConfig for tests: the default scenario's firmware settings, fields overridden.

``FirmwareConfig`` has no defaults (the scenario schema declares them); tests that build
a config by hand start from the one the default scenario maps to
(``rdc.scenario.firmware_map.firmware_config(rdc.scenario.loads(""))``).
"""

import dataclasses

from rdc.scenario import loads
from rdc.scenario.firmware_map import firmware_config

DEFAULT = firmware_config(loads(""))


def fw_config(**overrides):
    """The default scenario's FirmwareConfig with ``overrides`` (field = value)."""
    return dataclasses.replace(DEFAULT, **overrides)
