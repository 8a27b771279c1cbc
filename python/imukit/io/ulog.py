"""PX4 ULog flight logs: the ``sensor_combined`` topic, and the unit's own calibration.

Uses ``pyulog`` (optional extra ``px4``: ``pip install imukit[px4]``). Samples come
from ``sensor_combined`` (``gyro_rad``, ``accelerometer_m_s2``: SI after PX4's own
calibration was applied, so a calibration made from this data is a residual
correction on top of it), time from its ``timestamp`` (int64 us -> ``t_ns``). The
calibration parameters PX4 used (``CAL_ACC*``, ``CAL_GYRO*``, ``SENS_*`` at log
start) are reported in ``source["px4_calibration"]``. pyulog reads the file whole;
the chunks then bound the memory of what imukit does with it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from imukit.io.csv import DEFAULT_CHUNK_ROWS, Progress
from imukit.io.errors import ReadError
from imukit.io.recording import Recording

TOPIC = "sensor_combined"
_FIELDS = ("accelerometer_m_s2", "gyro_rad")


def iter_ulog(
    path: str | os.PathLike[str],
    *,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    topic: str | None = None,
    progress: Progress | None = None,
    **_: Any,
) -> Iterator[Recording]:
    """Read ``sensor_combined`` from a ULog file in chunks of ``chunk_rows``."""
    p = Path(path)
    try:
        from pyulog import ULog  # type: ignore[import-untyped]
    except ImportError:
        raise ReadError(
            p, "reading ULog needs the pyulog package: pip install 'imukit[px4]'"
        ) from None
    name = topic or TOPIC
    try:
        log = ULog(str(p), [name])
    except Exception as exc:
        raise ReadError(p, f"cannot be read as ULog: {exc}") from None
    data = [d for d in log.data_list if d.name == name]
    if not data:
        topics = (
            sorted({f.name for f in log.message_formats.values()}) if log.message_formats else []
        )
        raise ReadError(p, f"has no {name} data; logged formats: {', '.join(topics) or 'none'}")
    d = min(data, key=lambda x: x.multi_id)
    try:
        ts = np.asarray(d.data["timestamp"], dtype=np.int64)
        acc = np.column_stack([d.data[f"{_FIELDS[0]}[{i}]"] for i in range(3)]).astype(np.float64)
        gyr = np.column_stack([d.data[f"{_FIELDS[1]}[{i}]"] for i in range(3)]).astype(np.float64)
    except KeyError as exc:
        raise ReadError(p, f"{name} lacks the field {exc}") from None
    params = {
        k: v
        for k, v in log.initial_parameters.items()
        if k.startswith(("CAL_ACC", "CAL_GYRO", "SENS_"))
    }
    source: dict[str, Any] = {
        "path": str(p),
        "format": "ulog",
        "topic": name,
        "multi_id": d.multi_id,
        "px4_calibration": params,
    }
    n = len(ts)
    for start in range(0, n, chunk_rows):
        sl = slice(start, min(n, start + chunk_rows))
        t_ns = ts[sl] * 1000
        yield Recording(
            t=t_ns.astype(np.float64) * 1e-9,
            t_ns=t_ns,
            accel=acc[sl],
            gyro=gyr[sl],
            units={"t": "s", "accel": "m/s^2", "gyro": "rad/s"},
            source=source,
        )
        if progress is not None:
            progress(sl.stop, n)
