"""The calibration store: many units, calibrated many times over years.

:class:`CalibrationStore` keeps calibration files in SQLite (default: a file
in the user's data directory, or ``$IMUKIT_STORE``) or PostgreSQL, and answers
the questions a file cannot: the calibration of unit X valid on a date
(:meth:`~CalibrationStore.latest`), its history and ageing
(:meth:`~CalibrationStore.history`, :meth:`~CalibrationStore.drift`), a
certificate for a customer (:meth:`~CalibrationStore.certificate`), and it
refuses to file one unit's calibration under another's serial.
"""

from imukit.store.core import (
    CalibrationStore,
    Entry,
    NoCalibrationError,
    SerialMismatchError,
    StaleCalibrationWarning,
    parse_duration,
)
from imukit.store.engine import ENV_VAR, StoreError, default_url
from imukit.store.history import Drift, History

__all__ = [
    "ENV_VAR",
    "CalibrationStore",
    "Drift",
    "Entry",
    "History",
    "NoCalibrationError",
    "SerialMismatchError",
    "StaleCalibrationWarning",
    "StoreError",
    "default_url",
    "parse_duration",
]
