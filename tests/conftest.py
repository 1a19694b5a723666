import os
import sys

# Oracles and corpora in tests/ are imported as plain modules.
sys.path.insert(0, os.path.dirname(__file__))

# Hypothesis: random exploration locally; in CI (CI=true) a fixed, derandomised example
# sequence so that a landing never depends on luck (the bounds are derived, not tuned).
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
    settings.load_profile("ci")
