"""``python -m rdc.scenario``: the reference page ``docs/scenario.md`` on stdout;
``python -m rdc.scenario --defaults``: the commented default scenario file."""

import sys

from rdc.scenario.docs import DEFAULT_SCENARIO_TEXT, schema_markdown

if sys.argv[1:] == ["--defaults"]:
    sys.stdout.write(DEFAULT_SCENARIO_TEXT)
else:
    sys.stdout.write(schema_markdown())
