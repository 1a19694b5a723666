"""Software in the loop: the user's C ISR inside the closed loop.

* ``rdc_sil.h`` -- the ABI (``rdc-emu sil-header`` copies it out, with ``example_isr.c``,
  the C twin behind it: ``header``).
* ``build`` -- compile ``.c`` files into a cached shared library (or take a ``.so``).
* ``kernel`` -- the jitted closed loop calling the ISR through a function pointer.
* ``child`` -- the run in a forked child process (crash / hang -> exit 3).
* ``loop`` -- ``simulate(model, firmware=...)``: a scenario's run, the model or a C ISR.

Importing this package loads neither numba nor the compiler.
"""

from rdc.errors import FirmwareCrash

__all__ = ["FirmwareCrash"]
