"""Former home of the recording units; they are :mod:`imukit.units` now.

Kept so that code written against the old import path keeps working; it holds no
table of its own, and nothing in imukit imports it. New code imports from
:mod:`imukit.units`.
"""

from __future__ import annotations

from imukit.units import (
    ACCEL_SI,
    COUNTS,
    GYRO_SI,
    QUANTITY_SI,
    TEMPERATURE_SI,
    TIME_SI,
    Unit,
    guess_accel_unit,
    guess_gyro_unit,
    normalise_spelling,
    parse_unit,
    require_unit,
    si,
)

__all__ = [
    "ACCEL_SI",
    "COUNTS",
    "GYRO_SI",
    "QUANTITY_SI",
    "TEMPERATURE_SI",
    "TIME_SI",
    "Unit",
    "guess_accel_unit",
    "guess_gyro_unit",
    "normalise_spelling",
    "parse_unit",
    "require_unit",
    "si",
]
