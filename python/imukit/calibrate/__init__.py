"""Calibration of a sensor cluster (MODEL.md section 3).

- :func:`least_squares`: ``z_out = M z_in + b`` from known inputs, with the
  covariance of the parameters, and :class:`UnobservableError` naming what the
  data cannot determine.
- :func:`kalman`, :class:`KalmanCalibrator`: the same estimate by a Kalman
  filter (square-root information form), streaming, with drift.
- :func:`calibrate_field`: accelerometer and gyroscope without known
  orientations (rests in many poses, rotations between them);
  :func:`calibrate_turns`: the six-position + known-angle-turns protocol.
- :class:`Calibration`: the result (what the calibration file holds for one kind).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# Loaded on first use: a command that needs the result type only (every command
# reading a calibration file) does not import the estimators and scipy.linalg.
_LAZY = {
    "CalibrationWarning": "imukit.calibrate.errors",
    "ConditioningWarning": "imukit.calibrate.errors",
    "LackOfFitWarning": "imukit.calibrate.errors",
    "RobustWarning": "imukit.calibrate.errors",
    "UncertaintyWarning": "imukit.calibrate.errors",
    "UnitWarning": "imukit.calibrate.errors",
    "UnobservableError": "imukit.calibrate.errors",
    "calibrate_field": "imukit.calibrate.field",
    "fit_accelerometer": "imukit.calibrate.field",
    "fit_gyroscope": "imukit.calibrate.field",
    "KalmanCalibrator": "imukit.calibrate.kalman",
    "kalman": "imukit.calibrate.kalman",
    "least_squares": "imukit.calibrate.least_squares",
    "quantization_step": "imukit.calibrate.quantization",
    "Calibration": "imukit.calibrate.result",
    "GSensitivity": "imukit.calibrate.result",
    "Provenance": "imukit.calibrate.result",
    "SensorTerms": "imukit.calibrate.sensor_terms",
    "calibrate_turns": "imukit.calibrate.turns",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'imukit.calibrate' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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
]
