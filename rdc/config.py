"""Unit constants, measurement tolerances and acceptance thresholds, each in one place.

Floor 0: imports nothing of ``rdc``.  The measurements (``rdc.analysis``), their reports
and their tests read these names; a tolerance changed here changes every figure, check and
report that uses it.  Grouped by the measurement that owns them; the reason for each value
is beside it.
"""

import math

# --------------------------------------------------------------------------------------
# Units
# --------------------------------------------------------------------------------------

#: arcmin per rad, ``180 * 60 / pi`` (every angle-error figure in arcmin).
ARCMIN_PER_RAD = 180.0 * 60.0 / math.pi
#: rpm per rad/s, ``30 / pi`` (speeds in plots and the paper's claims).
RPM_PER_RAD_S = 30.0 / math.pi


def rad_s_to_rpm(x):
    """A speed in rpm: ``(x * 30) / pi``, rounded in that order.

    The measured speeds (velocity LSB and noise, the tuning's noise, the dwell's amplitude
    limit) have always been computed so; ``x * RPM_PER_RAD_S`` can differ in the last bit.

    Parameters
    ----------
    x : float or array of float
        Speed [rad/s].

    Returns
    -------
    float or array of float
        [rpm]
    """
    return x * 30.0 / math.pi


#: 1 LSB of a 16-bit binary angle [rad].
LSB16_RAD = 2.0 * math.pi / 65536

# --------------------------------------------------------------------------------------
# Sine dwell (rdc.analysis.freqresp)
# --------------------------------------------------------------------------------------

# A point is reliable when measuring it again at half the excitation changes the response
# by at most 25 %: the half-excitation run has twice the relative noise, so the full one
# is then within about 1 dB / 7 deg; beyond that the motion is down at the angle
# quantisation (or the loop is not linear).  Unreliable points are drawn hollow; the
# margins and the tuning use the range up to the first two unreliable points in a row.
RELIABLE = 0.25
# ... and when the rotor's oscillation spans at least this many ADC codes of the
# demodulated signal (below it the firmware sees a quantised, sticking angle, and the
# half-excitation run can agree with the full one for the wrong reason).
MIN_MOTION_CODES = 1.0
#: The level of the bandwidth [dB].
BANDWIDTH_DB = -3.0

# --------------------------------------------------------------------------------------
# Data sheet (rdc.analysis.datasheet)
# --------------------------------------------------------------------------------------

BAND_DEG = 0.1  # the second settling band
LAG_LIMIT_DEG = 5.0  # maximum acceleration is stated at 5 deg of lag (AD2S1210 eq. (20))
# The ramps run at the acceleration whose lag peaks at this (closed form): half the 5 deg (or
# half of firmware.tracking_fault_deg if lower), so no tracking fault trips and the atan2 or
# cross detector is linear.
TEST_LAG_DEG = 2.5
STEP_START_S = 0.002  # the steps and ramps start after 2 ms at rest
NOISE_SPEED_RPM = 1000.0
SMALL_STEP_DEG = 1.0
LARGE_STEP_DEG = 179.0
# The Ka ramp's speed stays below this fraction of the velocity register's limit.
SPEED_MARGIN = 0.4
# The transient has decayed to exp(-SETTLE_TAU) after this many slowest time constants.
SETTLE_TAU = 10.0
# The Ka ramp's averaging window is cut no shorter than this near the velocity limit [s].
MIN_WINDOW_S = 0.005

# --------------------------------------------------------------------------------------
# Calibration (rdc.analysis.calibrate)
# --------------------------------------------------------------------------------------

CAL_TURN_S = 0.05  # one electrical turn per 50 ms: 20 Hz, far inside the tracking bandwidth
CAL_TURNS = 4
CAL_SETTLE_S = 0.02  # the tracking loop's start-up from rest, excluded from the statistics
#: Electrical orders of the angle-error harmonics, fitted together by
#: ``rdc.analysis.signals.error_harmonics`` for every report (data sheet, calibration,
#: capture): 1..10.
ERROR_ORDERS = tuple(range(1, 11))

# --------------------------------------------------------------------------------------
# Captures (rdc.analysis.capture)
# --------------------------------------------------------------------------------------

# A capture time within INSTANT_TOLERANCE ISR periods of a firmware sample instant is that
# instant (float rounding of how the times were written: ~1e-16 relative).
INSTANT_TOLERANCE = 1e-9
# Linear interpolation of the carrier needs at least this many samples per carrier period.
MIN_SAMPLES_PER_CARRIER = 8
# The bounds of a capture (as the scenario reader's 1 MiB): a file of at most
# MAX_CAPTURE_BYTES, at most MAX_CAPTURE_SAMPLES rows (samples per channel), and at most
# MAX_CAPTURE_ISRS firmware ISRs over its span (the resampled ADC codes and the register
# trace are allocated for them: 1e6 ISRs are about 0.3 GB).
MAX_CAPTURE_BYTES = 2**30
MAX_CAPTURE_SAMPLES = 10_000_000
MAX_CAPTURE_ISRS = 1_000_000
# A CSV capture's line is at most this long (a file without line breaks is not a capture).
MAX_CAPTURE_LINE = 2**16

# --------------------------------------------------------------------------------------
# The paper's claims (rdc.analysis.paper; tests/test_paper.py)
# --------------------------------------------------------------------------------------

#: C1: largest gain error [dB] of the measured RDC against equation (1) with the delay.
C1_MAX_GAIN_ERROR_DB = 1.0
#: C1: largest phase error [deg].
C1_MAX_PHASE_ERROR_DEG = 5.0
#: C1: up to this frequency [Hz].
C1_UP_TO_HZ = 1000.0
#: C2: tolerance of the -3 dB frequency around the set bandwidth [%].
C2_TOLERANCE_PCT = 10.0
#: C3: the observer's crossover over the traditional RDC's, at least.
C3_MIN_RATIO = 1.4
#: C3: the phase margin both loops are tuned to [deg].
C3_PHASE_MARGIN_DEG = 45.0
