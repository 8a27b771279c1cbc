"""ROS 1 bags and ROS 2 bags (sqlite3 and mcap) with ``sensor_msgs/Imu``, without ROS.

Uses the ``rosbags`` package (optional extra ``ros``: ``pip install imukit[ros]``).
The topic is chosen with ``topic=`` (``--topic``), or automatically when the bag
has exactly one ``sensor_msgs/Imu`` topic; otherwise the error lists the IMU
topics there. Time is the message header stamp (int64 ns, ``t_ns``); messages
whose header stamp is zero use the bag's receive time. Values are SI as
``sensor_msgs/Imu`` defines them (m/s^2, rad/s).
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

IMU_TYPES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")


def _flush(
    rows: list[tuple[int, float, float, float, float, float, float]], source: dict[str, Any]
) -> Recording:
    arr = np.array([r[1:] for r in rows], dtype=np.float64)
    t_ns = np.array([r[0] for r in rows], dtype=np.int64)
    return Recording(
        t=t_ns.astype(np.float64) * 1e-9,
        t_ns=t_ns,
        accel=arr[:, 0:3],
        gyro=arr[:, 3:6],
        units={"t": "s", "accel": "m/s^2", "gyro": "rad/s"},
        source=source,
    )


def iter_rosbag(
    path: str | os.PathLike[str],
    *,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    topic: str | None = None,
    progress: Progress | None = None,
    **_: Any,
) -> Iterator[Recording]:
    """Read the ``sensor_msgs/Imu`` messages of one topic in chunks of ``chunk_rows``."""
    p = Path(path)
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ReadError(
            p, "reading ROS bags needs the rosbags package: pip install 'imukit[ros]'"
        ) from None
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as exc:
        raise ReadError(p, f"cannot be opened as a ROS bag: {exc}") from None
    try:
        imu = sorted({c.topic for c in reader.connections if c.msgtype in IMU_TYPES})
        if topic is None:
            if len(imu) != 1:
                every = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
                raise ReadError(
                    p,
                    (
                        "has no sensor_msgs/Imu topic"
                        if not imu
                        else f"has {len(imu)} IMU topics ({', '.join(imu)}): choose one "
                        "with --topic"
                    )
                    + f"; topics there: {', '.join(every) or 'none'}",
                )
            topic = imu[0]
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            raise ReadError(
                p, f"has no topic {topic!r}; IMU topics there: {', '.join(imu) or 'none'}"
            )
        if conns[0].msgtype not in IMU_TYPES:
            raise ReadError(p, f"topic {topic!r} is {conns[0].msgtype}, not sensor_msgs/Imu")
        total = sum(c.msgcount for c in conns)
        source: dict[str, Any] = {
            "path": str(p),
            "format": "rosbag",
            "topic": topic,
            "imu_topics": imu,
            "messages": total,
        }
        rows: list[tuple[int, float, float, float, float, float, float]] = []
        done = 0
        for conn, stamp, raw in reader.messages(connections=conns):
            try:
                msg: Any = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:
                raise ReadError(
                    p, f"message {done + 1} on {topic} cannot be decoded: {exc}"
                ) from None
            h = msg.header.stamp
            t = int(h.sec) * 1_000_000_000 + int(h.nanosec)
            la, av = msg.linear_acceleration, msg.angular_velocity
            rows.append((t if t else int(stamp), la.x, la.y, la.z, av.x, av.y, av.z))
            done += 1
            if len(rows) == chunk_rows:
                yield _flush(rows, source)
                rows = []
                if progress is not None:
                    progress(done, total)
        if rows:
            yield _flush(rows, source)
        if progress is not None:
            progress(done, total)
    finally:
        reader.close()
