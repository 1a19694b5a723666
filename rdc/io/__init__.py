"""Floor 4: what the commands write (docs/architecture.md).

The output rule (``output``), the run summary, table and plot for both firmwares
(``summary``), figures (``plots``), golden vectors (``vectors``), trace export to MDF4, VCD,
CSV and Parquet (``export``), MDF4 captures (``mdf_capture``) and the range report
(``ranges_report``).  Imports floors 0-3.
"""
