"""The simulator around the firmware: scenarios, plant, timeline, CLI."""

from firmware_model import __version__

__all__ = ["__version__"]
