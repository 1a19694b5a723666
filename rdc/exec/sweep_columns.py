"""The metric columns of a sweep's or a batch's rows, and the names a sweep file's
``metrics`` may list: one table the parser (:mod:`rdc.exec.sweep_parse`) and the runner
(:mod:`rdc.exec.sweep_run`) both read."""

__all__ = ["METRIC_COLUMNS", "METRIC_NAMES", "SATURATION_COLUMNS"]

SATURATION_COLUMNS = ("sat_adc", "sat_demod", "sat_vel", "sat_acc", "sat_cur")
#: Every metric column of a row, in order.
METRIC_COLUMNS = (
    "rise_time_s",
    "overshoot_pct",
    "settling_time_s",
    "oscillation_cycles",
    "err_rms",
    "v_ripple_rms",
    *SATURATION_COLUMNS,
    "faults",
)
#: Names a sweep file's ``metrics`` may list: every column, and ``saturation`` (all
#: ``sat_*`` columns).
METRIC_NAMES = (*METRIC_COLUMNS, "saturation")
