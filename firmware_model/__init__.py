"""The emulated drive firmware: integer state, integer parameters, one ISR.

This package never imports ``rdc``: it is what would be flashed.
"""

__version__ = "0.1.0"
