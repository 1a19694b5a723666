"""Floor 6: many scenarios (docs/architecture.md).

Several scenario files in one ``run`` (``batch``), many scenarios on all cores (``many``),
sweeps: the model (``sweep_spec``), the file parser (``sweep_parse``), the metric columns
(``sweep_columns``), one scenario to one row (``sweep_run``), the resumable store
(``sweep_store``), the executors on processes or Dask (``sweep``; ``dask_worker``: the
preload of a local cluster's workers) and its figures (``sweep_plot``).  Imports floors 0-5.
"""
