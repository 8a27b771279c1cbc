"""Calibration of a sensor cluster (MODEL.md section 3).

- :func:`least_squares`: ``z_out = M z_in + b`` from known inputs, with the
  covariance of the parameters, and :class:`UnobservableError` naming what the
  data cannot determine.
- :class:`Calibration`: the result (what the calibration file holds for one kind).
"""

from imukit.calibrate.errors import (
    CalibrationWarning,
    ConditioningWarning,
    RobustWarning,
    UncertaintyWarning,
    UnitWarning,
    UnobservableError,
)
from imukit.calibrate.kalman import KalmanCalibrator as KalmanCalibrator
from imukit.calibrate.kalman import kalman as kalman
from imukit.calibrate.least_squares import least_squares
from imukit.calibrate.quantization import quantization_step
from imukit.calibrate.result import Calibration, GSensitivity, Provenance
from imukit.calibrate.sensor_terms import SensorTerms

__all__ = [
    "Calibration",
    "CalibrationWarning",
    "ConditioningWarning",
    "GSensitivity",
    "Provenance",
    "RobustWarning",
    "SensorTerms",
    "UncertaintyWarning",
    "UnitWarning",
    "UnobservableError",
    "least_squares",
    "quantization_step",
]
