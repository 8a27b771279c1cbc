"""Opening a PX4 ULog file with ``pyulog``, its refusals said in words.

A ULog is a 16-byte header (``ULog`` magic, version, start time) followed by
messages, each a 3-byte header (``uint16`` payload size, ``uint8`` type letter) and
its payload. pyulog meets a damaged file (a log cut short and overwritten, or
another file behind a ULog header) with whatever its seek or decoder raises
(``[Errno 22] Invalid argument``); :func:`open_ulog` says instead from which byte
the file stops being ULog messages.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

import numpy as np

from imukit.io.errors import ReadError

HEADER_BYTES = 16
"""The ULog file header: 7 bytes of magic, the version, the uint64 start time."""
MAGIC = b"ULog\x01\x12\x35"
"""The first 7 bytes of a ULog file."""
MESSAGE_TYPES = frozenset(b"BFIMPQARDLCSO")
"""Type letters of ULog messages (flag bits, format, info, info multi, parameter,
parameter default, add/remove logged, data, logging, tagged logging, sync, dropout)."""


def damage_offset(data: bytes) -> int | None:
    """The byte offset of the first message header that is not a ULog message's, or None.

    Walks the messages from the header on: a message of an unknown type, or one
    whose size runs past the end of the file, is the first sign of damage (the
    damage starts there, or inside the message before it, whose payload the walk
    cannot judge).

    Parameters
    ----------
    data
        The whole file.

    Returns
    -------
    int or None
        Offset (0-based) of the damaged message, or None when every message is
        well formed (or the file has no ULog header).
    """
    if not data.startswith(MAGIC) or len(data) < HEADER_BYTES:
        return None
    pos = HEADER_BYTES
    while pos + 3 <= len(data):
        size = int.from_bytes(data[pos : pos + 2], "little")
        if data[pos + 2] not in MESSAGE_TYPES or pos + 3 + size > len(data):
            return pos
        pos += 3 + size
    return None if pos == len(data) else pos


def is_ulog(path: Path) -> bool:
    """Whether the file at ``path`` starts with the ULog magic bytes."""
    with open(path, "rb") as f:
        return f.read(len(MAGIC)) == MAGIC


def open_ulog(path: Path, topics: list[str]) -> Any:
    """The ``pyulog.ULog`` of ``path`` with only ``topics`` read.

    Raises
    ------
    ReadError
        pyulog is not installed, or the file is not a ULog or is damaged (naming
        the byte the damage starts at and what to do).
    """
    try:
        from pyulog import ULog  # type: ignore[import-untyped]
    except ImportError:
        raise ReadError(
            path, "reading ULog needs the pyulog package: pip install 'imukit[px4]'"
        ) from None
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints its complaints
            return ULog(str(path), topics)
    except Exception as exc:  # pyulog raises whatever its parsing meets
        if not path.is_file():
            raise ReadError(path, f"cannot be read as ULog: {exc}") from None
        if not is_ulog(path):
            raise ReadError(
                path, "is not a PX4 ULog (it does not start with the ULog header)"
            ) from None
        offset = damage_offset(path.read_bytes())
        if offset is None:
            raise ReadError(path, f"a damaged ULog that pyulog cannot read ({exc})") from None
        raise ReadError(
            path,
            "a damaged ULog: from this byte on it holds no ULog messages (a log cut short "
            "or overwritten): copy the log from the vehicle again",
            offset=offset,
        ) from None


def stamps_ns(path: Path, d: Any) -> np.ndarray:
    """The (m,) int64 ns stamps of a ULog data set ``d`` (pyulog's): its
    ``timestamp_sample`` (us), else its ``timestamp``.

    Raises
    ------
    ReadError
        The stamps go backwards (a damaged log: no rate or alignment holds on them).
    """
    field = "timestamp_sample" if "timestamp_sample" in d.data else "timestamp"
    t = np.asarray(d.data[field], dtype=np.int64) * 1000  # us -> ns
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise ReadError(
            path,
            f"{d.name} instance {d.multi_id}: {field} goes backwards at sample {k + 1} "
            f"({t[k - 1] // 1000} us, then {t[k] // 1000} us): the log's stamps are damaged; "
            "copy the log from the vehicle again",
        )
    return t


__all__ = ["HEADER_BYTES", "MAGIC", "damage_offset", "is_ulog", "open_ulog", "stamps_ns"]
