"""Scenario files: loading, validation and ``--set`` overrides.

A scenario is a TOML file (read with :mod:`tomllib`) with the sections ``[run]``,
``[resolver]``, ``[adc]``, ``[firmware]``, ``[plant]``, ``[command]``, ``[motion]`` and
``[disturbance]``.  Section and key names are a public contract.  Every key has a
documented default, so an empty file is the default scenario: a 200 rpm velocity step,
closed loop, with the observer-based RDC.  Units are SI unless the key name says
otherwise (``_deg``, ``_us``, ``_rpm``).

Each key's type, default, range and unit are declared once, in
:data:`rdc.scenario.schema.SCHEMA`; the conditions between keys once, in
:data:`rdc.scenario.rules.RULES`; what the firmware can represent is judged by the parameter
compiler itself (:mod:`rdc.scenario.firmware_map`), at load time.  The reference page
``docs/scenario.md`` is generated (:mod:`rdc.scenario.docs`)::

    .venv/bin/python -m rdc.scenario > docs/scenario.md

This package is the face of its modules, one job each: ``schema`` (the keys), ``rules``
(the conditions between keys), ``reader`` (bounded file read, TOML parse with line-precise
messages), ``overrides`` (``--set``, overlays), ``resolve`` (checks, defaults, ``load``,
``loads``, ``dumps``, ``derive``), ``firmware_map`` (scenario to ``FirmwareConfig``) and
``docs`` (the generated texts).  The names below are the public ones callers use.

Rules
-----
* A file is at most :data:`MAX_FILE_BYTES` (1 MiB), UTF-8 (a byte-order mark is
  accepted); unknown sections and keys are errors (the closest valid name is suggested).
* ``bool`` is never accepted as a number; an ``int`` is accepted for a float key (and
  converted to ``float``); a float is not accepted for an integer key; strings only from
  the allowed set; floats must be finite.
* Optional keys (``kp``, ``ki``, ``kii``, ``kt_over_j_est``, ``firmware.pole_pairs``,
  ``plant.latency_us``) resolve to ``None`` when absent: the module that needs them
  derives them.  ``adc.sample_time_us`` is resolved here (the carrier peak).
* ``[motion]`` present means prescribed motion (the control loop is off); it appears in
  the resolved scenario only if the file or an override names it.  Under it, ``[command]``
  and ``[disturbance]`` keys must keep their defaults (they would be ignored).
* A key that only acts under some setting of other keys (declared in
  :data:`rdc.scenario.rules.EFFECTS`: ``firmware.cordic_iterations`` only with the CORDIC,
  ``firmware.dc_shift`` only with DC removal, the ``[motion]``, ``[command]`` and
  ``[disturbance]`` keys only under the kinds that read them, ...) must keep its default
  elsewhere; a sweep axis over it is an error wherever it is inert.
* Every error is a :class:`ScenarioError` whose message names the key, the value and
  what is allowed.
"""

from rdc.scenario.docs import DEFAULT_SCENARIO_TEXT, schema_markdown
from rdc.scenario.overrides import overlay_overrides, parse_override
from rdc.scenario.reader import MAX_FILE_BYTES, read_text
from rdc.scenario.resolve import (
    check_value,
    derive,
    dumps,
    isr_count,
    load,
    loads,
    suggest,
)
from rdc.scenario.rules import RULES, Rule, rules_for
from rdc.scenario.schema import FIELDS, SCHEMA, SECTIONS, Field, ScenarioError

__all__ = [
    "DEFAULT_SCENARIO_TEXT",
    "FIELDS",
    "MAX_FILE_BYTES",
    "RULES",
    "SCHEMA",
    "SECTIONS",
    "Field",
    "Rule",
    "ScenarioError",
    "check_value",
    "derive",
    "dumps",
    "isr_count",
    "load",
    "loads",
    "overlay_overrides",
    "parse_override",
    "read_text",
    "rules_for",
    "schema_markdown",
    "suggest",
]
