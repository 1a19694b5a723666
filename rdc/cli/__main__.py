"""``python -m rdc.cli``: the same as the ``rdc-emu`` command."""

import sys

from rdc.cli import main

sys.exit(main())
