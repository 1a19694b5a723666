import os
import sys

# Oracles and corpora in tests/ are imported as plain modules.
sys.path.insert(0, os.path.dirname(__file__))
