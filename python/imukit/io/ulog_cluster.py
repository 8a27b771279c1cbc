"""A board with several IMUs, from a PX4 ULog, as one redundant cluster.

PX4 logs each IMU as an instance of ``sensor_accel`` and ``sensor_gyro``
(``x, y, z`` in the board frame after the driver's rotation, before PX4's
calibration; ``timestamp_sample`` in us). :func:`read_ulog_cluster` matches the
instances by time to the first accelerometer's samples and returns one
:class:`Recording` with ``accel`` (K, 3k) and ``gyro`` (K, 3k), IMU by IMU
(columns ``3 i .. 3 i + 2`` are instance i's x, y, z, as
:func:`imukit.models.geometry.triads` orders its axes). A sample of an instance
with no match within the tolerance is NaN (the parity monitor skips it).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from imukit.io.errors import ReadError
from imukit.io.recording import Recording
from imukit.io.ulog_file import open_ulog, stamps_ns

TOPICS = ("sensor_accel", "sensor_gyro")


def read_ulog_cluster(
    path: str | os.PathLike[str], *, tolerance_s: float | None = None
) -> Recording:
    """Read every ``sensor_accel`` / ``sensor_gyro`` instance as one cluster.

    Parameters
    ----------
    path
        The ``.ulg`` file.
    tolerance_s
        Largest time difference (s) at which two instances' samples are taken as
        simultaneous. Default: half the median sample interval of the reference
        (accelerometer instance 0).

    Returns
    -------
    Recording
        ``t_ns`` (K,) of the reference, ``accel`` and ``gyro`` (K, 3k) in m/s^2
        and rad/s; ``source["instances"]`` lists each instance's device id, its
        sample count, how many of its samples were matched and the median time
        offset (s) to the reference.
    """
    p = Path(path)
    log = open_ulog(p, list(TOPICS))
    found: dict[str, list[Any]] = {
        name: sorted((d for d in log.data_list if d.name == name), key=lambda d: d.multi_id)
        for name in TOPICS
    }
    for name in TOPICS:
        if not found[name]:
            raise ReadError(p, f"has no {name} data: the log does not hold the separate IMUs")
    if len(found["sensor_accel"]) != len(found["sensor_gyro"]):
        raise ReadError(
            p,
            f"has {len(found['sensor_accel'])} sensor_accel and {len(found['sensor_gyro'])} "
            "sensor_gyro instances: cannot pair them into IMUs",
        )
    ref_t = stamps_ns(p, found["sensor_accel"][0])
    if ref_t.size < 2:
        raise ReadError(p, "sensor_accel instance 0 has fewer than 2 samples")
    tol_ns = (
        0.5 * float(np.median(np.diff(ref_t))) if tolerance_s is None else float(tolerance_s) * 1e9
    )
    blocks: dict[str, list[np.ndarray]] = {t: [] for t in TOPICS}
    instances: list[dict[str, Any]] = []
    for topic in TOPICS:
        for d in found[topic]:
            t = stamps_ns(p, d)
            xyz = np.column_stack([np.asarray(d.data[c], dtype=np.float64) for c in "xyz"])
            idx = np.clip(np.searchsorted(t, ref_t), 1, max(t.size - 1, 1))
            left = np.clip(idx - 1, 0, t.size - 1)
            right = np.clip(idx, 0, t.size - 1)
            pick = np.where(np.abs(t[left] - ref_t) <= np.abs(t[right] - ref_t), left, right)
            offset = t[pick] - ref_t
            ok = np.abs(offset) <= tol_ns
            rows = np.full((ref_t.size, 3), np.nan)
            rows[ok] = xyz[pick[ok]]
            blocks[topic].append(rows)
            instances.append(
                {
                    "topic": topic,
                    "multi_id": int(d.multi_id),
                    "device_id": int(d.data["device_id"][0]) if "device_id" in d.data else None,
                    "samples": int(t.size),
                    "matched": int(ok.sum()),
                    "median_offset_s": float(np.median(offset[ok])) * 1e-9 if ok.any() else None,
                }
            )
    k = len(found["sensor_accel"])
    return Recording(
        t=ref_t.astype(np.float64) * 1e-9,
        t_ns=ref_t,
        accel=np.concatenate(blocks["sensor_accel"], axis=1),
        gyro=np.concatenate(blocks["sensor_gyro"], axis=1),
        units={"t": "s", "accel": "m/s^2", "gyro": "rad/s"},
        source={
            "path": str(p),
            "format": "ulog",
            "topics": list(TOPICS),
            "imus": k,
            "tolerance_s": tol_ns * 1e-9,
            "instances": instances,
            "note": "board frame, before PX4's own calibration; columns IMU by IMU (x, y, z)",
        },
    )
