"""ArduPilot parameter file (Mission Planner ``.param``): offsets and diagonal scales.

ArduPilot corrects each axis on its own, in SI::

    accel_i = (raw_i - INS_ACCOFFS_{X,Y,Z}) * INS_ACCSCAL_{X,Y,Z}
    gyro_i  =  raw_i - INS_GYROFFS_{X,Y,Z}

From ``raw = M z + b``: offsets ``b`` and ``SCAL_i = 1 / M_ii``. Dropped with the
worst error it leaves: accelerometer misalignment (``||diag(M)^-1 M - I|| g``),
every gyro scale and misalignment term (``||M - I||`` at 1 rad/s), and the
g-sensitivity.
"""

from __future__ import annotations

from typing import Any

from imukit.calibration_file import ImuCalibration
from imukit.earth import STANDARD_GRAVITY
from imukit.export.base import Export, diagonal_error, offset_only_error, require_si, require_triad


def export(cal: ImuCalibration, *, instance: int = 0, **_: Any) -> Export:
    """ArduPilot ``.param`` text (``NAME,VALUE`` lines)."""
    suffix = "" if instance == 0 else str(instance + 1)
    warnings: list[str] = []
    rows: list[tuple[str, float]] = []
    if cal.accelerometer is not None:
        a = cal.accelerometer
        require_triad(a, "ardupilot")
        require_si(a, "ardupilot")
        rows += [(f"INS_ACC{suffix}OFFS_{ax}", float(a.b[i])) for i, ax in enumerate("XYZ")]
        rows += [
            (f"INS_ACC{suffix}SCAL_{ax}", 1.0 / float(a.M[i, i])) for i, ax in enumerate("XYZ")
        ]
        warnings.append(
            "accelerometer misalignment dropped (ArduPilot has per-axis scales only): error up "
            f"to {diagonal_error(a, STANDARD_GRAVITY):.3g} m/s^2 at 1 g"
        )
    if cal.gyroscope is not None:
        g = cal.gyroscope
        require_triad(g, "ardupilot")
        require_si(g, "ardupilot")
        rows += [(f"INS_GYR{suffix}OFFS_{ax}", float(g.b[i])) for i, ax in enumerate("XYZ")]
        warnings.append(
            "gyroscope scale factors and misalignment dropped (ArduPilot has gyro offsets "
            f"only): error up to {offset_only_error(g, 1.0):.3g} rad/s at 1 rad/s"
        )
    if cal.gyro_g_sensitivity is not None:
        warnings.append("gyro g-sensitivity dropped: ArduPilot has no parameter for it")
    text = [f"{name},{value!r}" for name, value in rows]
    return Export({"": "\n".join(text) + "\n"}, tuple(warnings))
