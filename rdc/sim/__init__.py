"""Floor 2: the simulated drive around the firmware (docs/architecture.md).

Plant (``plant``), resolver (``resolver``), ADC (``adc``), prescribed motion (``motion``),
the events of one ISR period and the jitted closed loop (``timeline``), metrics accumulated
in the loop (``metrics``), the model of a scenario (``model``: ``Model``, ``build``), the
chunked driver (``driver``: ``Result``, ``simulate``), register range collection
(``ranges``) and the process pool (``pool``).  Imports floors 0-1 and ``firmware_model``.
"""
