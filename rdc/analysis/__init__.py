"""Floor 5: measurements made through the emulator (docs/architecture.md).

Shared signal maths (``signals``); frequency responses (``freqresp``, ``margins``,
``loop_models``, ``tuning``, ``bode``); calibration and captures (``calibrate``,
``capture_io``, ``capture_resample``, ``capture``); the datasheet (``datasheet``, one
``ds_*`` module per measurement family, ``datasheet_report``, ``ad2s1210``); the paper's
claims (``paper_claims``, ``paper``); fixed-point ranges (``ranges``); ``cordic_table``,
``bench``.  Imports floors 0-4.
"""
