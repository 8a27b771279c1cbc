"""PX4 parameter file (QGroundControl ``.params``): offsets and diagonal scales.

PX4 corrects each axis on its own, in SI after the driver's scale::

    accel_i = (raw_i - CAL_ACC0_{X,Y,Z}OFF) * CAL_ACC0_{X,Y,Z}SCALE
    gyro_i  =  raw_i - CAL_GYRO0_{X,Y,Z}OFF          (no gyro scale parameter)

From ``raw = M z + b``: ``OFF = b`` and ``SCALE_i = 1 / M_ii``. What PX4 cannot
represent is dropped with a warning stating the worst error it leaves: the
accelerometer misalignment, ``||diag(M)^-1 M - I|| g``, and for the gyro every
scale and misalignment term, ``||M - I||`` times a 1 rad/s rate; the
g-sensitivity has no parameter either.
"""

from __future__ import annotations

from typing import Any

from imukit.calibration_file import ImuCalibration
from imukit.earth import STANDARD_GRAVITY
from imukit.export.base import Export, diagonal_error, offset_only_error, require_si, require_triad

PARAM_REAL32 = 9
"""MAV_PARAM_TYPE_REAL32, the type column of a .params file."""


def export(cal: ImuCalibration, *, instance: int = 0, **_: Any) -> Export:
    """PX4 ``.params`` text."""
    warnings: list[str] = []
    rows: list[tuple[str, float]] = []
    if cal.accelerometer is not None:
        a = cal.accelerometer
        require_triad(a, "px4")
        require_si(a, "px4")
        for i, ax in enumerate("XYZ"):
            rows.append((f"CAL_ACC{instance}_{ax}OFF", float(a.b[i])))
        for i, ax in enumerate("XYZ"):
            rows.append((f"CAL_ACC{instance}_{ax}SCALE", 1.0 / float(a.M[i, i])))
        warnings.append(
            "accelerometer misalignment dropped (PX4 has per-axis scales only): error up to "
            f"{diagonal_error(a, STANDARD_GRAVITY):.3g} m/s^2 at 1 g"
        )
    if cal.gyroscope is not None:
        g = cal.gyroscope
        require_triad(g, "px4")
        require_si(g, "px4")
        for i, ax in enumerate("XYZ"):
            rows.append((f"CAL_GYRO{instance}_{ax}OFF", float(g.b[i])))
        warnings.append(
            "gyroscope scale factors and misalignment dropped (PX4 has gyro offsets only): "
            f"error up to {offset_only_error(g, 1.0):.3g} rad/s at 1 rad/s"
        )
    if cal.gyro_g_sensitivity is not None:
        warnings.append("gyro g-sensitivity dropped: PX4 has no parameter for it")
    text = [
        "# Onboard parameters written by imukit (vehicle 1, component 1)",
        "# Vehicle-Id Component-Id Name Value Type",
    ]
    text += [f"1\t1\t{name}\t{value!r}\t{PARAM_REAL32}" for name, value in rows]
    return Export({"": "\n".join(text) + "\n"}, tuple(warnings))
