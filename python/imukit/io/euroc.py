"""EuRoC MAV and TUM-VI IMU files: ``mav0/imu0/data.csv``.

``#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y,w_RS_S_z,a_RS_S_x [m s^-2],...``:
int64 nanosecond stamps, gyro in rad/s, accelerometer in m/s^2. ``path`` may be
the csv, the ``imu0`` folder or the dataset folder holding ``mav0/imu0``; a
``sensor.yaml`` beside the csv (rate, noise densities as the dataset states
them) is named in ``source["sensor_yaml"]``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from imukit.io.csv import DEFAULT_CHUNK_ROWS, Progress, iter_csv
from imukit.io.errors import ReadError
from imukit.io.recording import Recording

COLUMNS = "t,gx,gy,gz,ax,ay,az"


def locate(path: str | os.PathLike[str]) -> Path:
    """The ``data.csv`` that ``path`` (file, ``imu0`` folder or dataset folder) means."""
    p = Path(path)
    if p.is_dir():
        for cand in (p / "data.csv", p / "imu0" / "data.csv", p / "mav0" / "imu0" / "data.csv"):
            if cand.is_file():
                return cand
        raise ReadError(p, "is a folder without imu0/data.csv (EuRoC/TUM-VI layout)")
    return p


def looks_like(first_line: str) -> bool:
    """True for the EuRoC/TUM-VI header line."""
    s = first_line.replace(" ", "")
    return s.startswith("#timestamp") and "w_RS_S_x" in s and "a_RS_S_x" in s


def _sensor_yaml(csv: Path) -> dict[str, Any]:
    y = csv.parent / "sensor.yaml"
    return {"sensor_yaml": str(y)} if y.is_file() else {}


def iter_euroc(
    path: str | os.PathLike[str],
    *,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    progress: Progress | None = None,
    **_: Any,
) -> Iterator[Recording]:
    """Read EuRoC/TUM-VI ``imu0/data.csv`` in chunks (t_ns int64, SI units)."""
    csv = locate(path)
    yield from iter_csv(
        csv,
        chunk_rows=chunk_rows,
        delimiter=",",
        columns=COLUMNS.split(","),
        accel_unit="m/s^2",
        gyro_unit="rad/s",
        time_unit="ns",
        progress=progress,
        format_name="euroc",
        extra_source=_sensor_yaml(csv),
    )
