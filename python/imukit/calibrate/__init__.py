"""Calibration of a sensor cluster (docs/model.md section 3).

- :func:`least_squares`: ``z_out = M z_in + b`` from known inputs, with the
  covariance of the parameters, and :class:`UnobservableError` naming what the
  data cannot determine.
- :func:`kalman`, :class:`KalmanCalibrator`: the same estimate by a Kalman
  filter (square-root information form), streaming, with drift.
- :func:`calibrate_field`: accelerometer and gyroscope without known
  orientations (rests in many poses, rotations between them);
  :func:`calibrate_turns`: the six-position + known-angle-turns protocol.
- :func:`thermal`: bias change with temperature from a static soak or ramp
  (:mod:`imukit.thermal`).
- :class:`Calibration`: the result (what the calibration file holds for one kind).
"""

from imukit.calibrate.errors import (
    CalibrationWarning,
    ConditioningWarning,
    LackOfFitWarning,
    RobustWarning,
    UncertaintyWarning,
    UnitWarning,
    UnobservableError,
)
from imukit.calibrate.field import calibrate_field, fit_accelerometer, fit_gyroscope
from imukit.calibrate.kalman import KalmanCalibrator, kalman
from imukit.calibrate.least_squares import least_squares
from imukit.calibrate.quantization import quantization_step
from imukit.calibrate.result import Calibration, GSensitivity, Provenance
from imukit.calibrate.sensor_terms import SensorTerms
from imukit.calibrate.turns import calibrate_turns
from imukit.thermal.fit import ThermalFit, thermal

__all__ = [
    "Calibration",
    "CalibrationWarning",
    "ConditioningWarning",
    "GSensitivity",
    "KalmanCalibrator",
    "LackOfFitWarning",
    "Provenance",
    "RobustWarning",
    "SensorTerms",
    "ThermalFit",
    "UncertaintyWarning",
    "UnitWarning",
    "UnobservableError",
    "calibrate_field",
    "calibrate_turns",
    "fit_accelerometer",
    "fit_gyroscope",
    "kalman",
    "least_squares",
    "quantization_step",
    "thermal",
]
