"""``mavlink:CONNECTION``: IMU messages of an autopilot through pymavlink.

Any pymavlink connection string works (``udpin:127.0.0.1:14550``,
``tcp:HOST:PORT``, ``/dev/ttyACM0,57600``). The messages, of one IMU instance:

- ``HIGHRES_IMU`` (SI: m/s^2, rad/s, degC; instance = its ``id`` field);
- ``SCALED_IMU``, ``SCALED_IMU2``, ``SCALED_IMU3`` (mg, mrad/s, cdegC; instance
  0, 1, 2);
- ``RAW_IMU`` (counts; instance = ``id``): SI through ``raw_scale``.

The source asks the autopilot for the rate it needs with
``MAV_CMD_SET_MESSAGE_INTERVAL`` (at its first heartbeat or message) and says
which rate it gets.
"""

from __future__ import annotations

import contextlib
import math
import socket
import time
from collections import Counter
from typing import Any

import numpy as np

from imukit.live.samples import Block
from imukit.live.sources.base import Source, SourceError, SourceOptions
from imukit.units.registry import ZERO_CELSIUS

MESSAGES = ("HIGHRES_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "RAW_IMU")
"""The IMU messages read."""
_FAMILY = {"HIGHRES_IMU": "HIGHRES_IMU", "RAW_IMU": "RAW_IMU", "SCALED_IMU": "SCALED_IMU"}
MG = 9.80665e-3
"""m/s^2 per mg."""
UDP_BUFFER = 1 << 22
"""Receive buffer asked for a UDP or TCP connection, bytes (the kernel may cap it)."""
RATE_REPORT_S = 2.0
"""Seconds of messages after which the rate obtained is reported."""


def _family(name: str) -> str:
    return "SCALED_IMU" if name.startswith("SCALED_IMU") else name


def _instance(msg: Any) -> int:
    name = msg.get_type()
    if name.startswith("SCALED_IMU"):
        tail = name[len("SCALED_IMU") :]
        return int(tail) - 1 if tail else 0
    # MAVLink 2 carries the instance in the field ``id``; in MAVLink 1 there is no such
    # field (and ``msg.id`` is then the message id): instance 0
    return int(msg.id) if "id" in msg.get_fieldnames() else 0


class MavlinkSource(Source):
    """IMU samples of a MAVLink stream.

    Raises
    ------
    SourceError
        The connection cannot be opened; ``RAW_IMU`` asked for without a scale.
    """

    def __init__(self, connection: str, options: SourceOptions) -> None:
        from pymavlink import mavutil

        self.connection = connection
        self.instance = options.imu
        self.wanted = None if options.message is None else _family(options.message.upper())
        if self.wanted is not None and self.wanted not in _FAMILY:
            raise SourceError(
                f"--message {options.message!r}: use HIGHRES_IMU, SCALED_IMU or RAW_IMU"
            )
        if self.wanted == "RAW_IMU" and options.raw_scale is None:
            raise SourceError(
                "RAW_IMU sends counts: give --raw-scale ACCEL,GYRO (m/s^2 and rad/s per count)"
            )
        self.raw_scale = options.raw_scale
        self.rate_hz = options.rate_hz
        self.wait_s = options.wait_s
        self.description = f"MAVLink {connection}, IMU {self.instance}"
        try:
            self._conn = mavutil.mavlink_connection(
                connection, source_system=255, source_component=190, autoreconnect=False
            )
        except Exception as exc:  # pymavlink raises many kinds (socket, serial, ValueError)
            raise SourceError(f"cannot open the MAVLink connection {connection!r}: {exc}") from None
        self._mavutil = mavutil
        sock = getattr(self._conn, "port", None)
        if isinstance(sock, socket.socket):  # room for seconds of 1 kHz while the host is busy
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_BUFFER)
        self._opened = time.monotonic()
        self._seen: Counter[str] = Counter()
        self._family: str | None = self.wanted
        self._asked: set[tuple[int, int, str]] = set()
        self._notes: list[str] = []
        self._first: float | None = None
        self._count = 0
        self._reported = False

    def _ask_rate(self, msg: Any, family: str) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL to the sender of ``msg``, once per message."""
        mav = self._mavutil.mavlink
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        name = (
            family
            if family != "SCALED_IMU"
            else ("SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3")[min(self.instance, 2)]
        )
        key = (sysid, compid, name)
        if key in self._asked:
            return
        self._asked.add(key)
        msg_id = getattr(mav, f"MAVLINK_MSG_ID_{name}")
        self._conn.mav.command_long_send(
            sysid,
            compid,
            mav.MAV_CMD_SET_MESSAGE_INTERVAL,
            0,
            msg_id,
            1e6 / self.rate_hz,
            0,
            0,
            0,
            0,
            0,
        )

    def _sample(self, msg: Any) -> tuple[float, ...] | None:
        name = msg.get_type()
        family = _family(name)
        if self._family is None:
            if family == "RAW_IMU" and self.raw_scale is None:
                return None  # wait for a scaled message; said at the end if none comes
            self._family = family
        if family != self._family or _instance(msg) != self.instance:
            return None
        if family == "HIGHRES_IMU":
            t = msg.time_usec * 1e-6
            a: tuple[float, ...] = (msg.xacc, msg.yacc, msg.zacc)
            g: tuple[float, ...] = (msg.xgyro, msg.ygyro, msg.zgyro)
            temp = float(msg.temperature) + ZERO_CELSIUS
        elif family == "SCALED_IMU":
            t = msg.time_boot_ms * 1e-3
            a = tuple(v * MG for v in (msg.xacc, msg.yacc, msg.zacc))
            g = tuple(v * 1e-3 for v in (msg.xgyro, msg.ygyro, msg.zgyro))
            c = getattr(msg, "temperature", None)
            temp = math.nan if not c else c * 0.01 + ZERO_CELSIUS
        else:
            assert self.raw_scale is not None
            sa, sg = self.raw_scale
            t = msg.time_usec * 1e-6
            a = tuple(v * sa for v in (msg.xacc, msg.yacc, msg.zacc))
            g = tuple(v * sg for v in (msg.xgyro, msg.ygyro, msg.zgyro))
            c = getattr(msg, "temperature", None)
            temp = math.nan if not c else c * 0.01 + ZERO_CELSIUS
        return (t, *a, *g, temp)

    def read(self, timeout: float) -> Block | None:
        """IMU samples that arrived within ``timeout`` s (see :meth:`Source.read`)."""
        rows: list[tuple[float, ...]] = []
        deadline = time.monotonic() + timeout
        while True:
            try:
                msg = self._conn.recv_msg()
            except OSError as exc:
                raise SourceError(f"{self.description}: the connection failed: {exc}") from None
            if msg is None:
                if rows or time.monotonic() >= deadline:
                    break
                self._conn.select(max(0.0, min(0.02, deadline - time.monotonic())))
                continue
            name = msg.get_type()
            self._seen[name] += 1
            if name == "HEARTBEAT" and self._family is None:
                self._ask_rate(msg, self.wanted or "HIGHRES_IMU")
            elif name == "COMMAND_ACK" and msg.command == 511 and msg.result != 0:
                self._notes.append(
                    f"{self.description}: the autopilot refused the message rate "
                    f"(MAV_CMD_SET_MESSAGE_INTERVAL result {msg.result})"
                )
            elif name in MESSAGES:
                row = self._sample(msg)
                if row is not None:
                    assert self._family is not None
                    self._ask_rate(msg, self._family)
                    rows.append(row)
            if len(rows) >= 4096:
                break
        now = time.monotonic()
        if not rows:
            if self._count == 0 and now - self._opened > self.wait_s:
                raise SourceError(self._silence())
            return None
        self._rate_note(now, len(rows))
        v = np.asarray(rows, dtype=np.float64)
        temp = v[:, 7] if not np.isnan(v[:, 7]).all() else None
        return Block(
            np.ascontiguousarray(v[:, 0]),
            np.ascontiguousarray(v[:, 1:4]),
            np.ascontiguousarray(v[:, 4:7]),
            None if temp is None else np.ascontiguousarray(temp),
            now,
        )

    def _rate_note(self, now: float, n: int) -> None:
        if self._first is None:
            self._first = now
        self._count += n
        if not self._reported and now - self._first >= RATE_REPORT_S:
            self._reported = True
            got = self._count / (now - self._first)
            self._notes.append(
                f"{self.description}: asked for {self._family} at {self.rate_hz:g} Hz "
                f"(MAV_CMD_SET_MESSAGE_INTERVAL), getting {got:.0f} Hz"
            )

    def _silence(self) -> str:
        wait = f"{self.wait_s:g} s"
        if not self._seen:
            return (
                f"{self.description}: nothing received in {wait}: is the connection string right "
                "and the autopilot sending (udpin listens, udpout sends)?"
            )
        seen = ", ".join(f"{k} ({v})" for k, v in self._seen.most_common(6))
        raw = (
            " (RAW_IMU needs --raw-scale ACCEL,GYRO)"
            if self._seen.get("RAW_IMU") and self.raw_scale is None
            else ""
        )
        other = [m for m in MESSAGES if self._seen.get(m)]
        inst = f" of IMU {self.instance} (others: {', '.join(other)})" if other and not raw else ""
        return (
            f"{self.description}: no IMU message{inst} in {wait}{raw}; received {seen}. "
            "The autopilot did not stream HIGHRES_IMU, SCALED_IMU or RAW_IMU though asked"
        )

    def notes(self) -> list[str]:
        """The rate obtained, refused requests (see :meth:`Source.notes`)."""
        out, self._notes = self._notes, []
        return out

    def close(self) -> None:
        """Close the connection."""
        self._conn.close()


__all__ = ["MESSAGES", "MavlinkSource"]
