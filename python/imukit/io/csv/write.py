"""Writing recordings as CSV with the units in the header."""

from __future__ import annotations

import codecs
import io
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from imukit._core import format_text
from imukit.io.recording import Recording
from imukit.units import (
    si,
)


def _axis_names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}{a}" for a in "xyz"] if n == 3 else [f"{prefix}{i + 1}" for i in range(n)]


def _field(v: npt.NDArray[Any]) -> npt.NDArray[Any] | list[str]:
    """An extra column as the core formats it: int64, float64, or text."""
    if v.dtype.kind in "iu":
        return np.asarray(v, dtype=np.int64)
    if v.dtype.kind == "f":
        return np.asarray(v, dtype=np.float64)
    return [str(x) for x in v.tolist()]


class CsvWriter:
    """Write recordings chunk by chunk as CSV with units in the header.

    The header is ``# key: value`` comment lines (``comments``), then
    ``t [s]`` (or ``t [ns]`` when the chunks have int64 stamps), the extra
    columns, ``ax [m/s^2], ay, az, gx [rad/s], ...`` and ``temperature [K]``;
    :func:`iter_csv` reads it back with its units. Floats are written as the
    shortest text that round-trips the float64 exactly (``precision`` < 17:
    that many significant digits instead, as ``%.Ng``), integers exactly; the
    rows are formatted by the core (:func:`imukit._core.format_text`) and end in a
    line feed.
    """

    def __init__(
        self, f: IO[str], comments: Mapping[str, str] | None = None, *, precision: int = 17
    ) -> None:
        if precision < 1:
            raise ValueError(f"precision must be >= 1 significant digit; got {precision}")
        self._f = f
        self._comments = dict(comments or {})
        self._precision = precision
        self._names: list[str] | None = None
        self.rows = 0
        # the bytes of one chunk are written (and flushed to disk) on a worker thread
        # while the caller reads, compensates and formats the next: the write and the
        # disk's writeback leave the critical path; one chunk in flight bounds memory
        self._worker: ThreadPoolExecutor | None = None
        self._in_flight: Future[None] | None = None

    def _start(self, rec: Recording) -> None:
        names: list[str] = []
        if rec.t_ns is not None:
            names.append("t [ns]")
        elif rec.t is not None:
            names.append("t [s]")
        names += list(rec.extra)
        for q, prefix in (("accel", "a"), ("gyro", "g")):
            v = getattr(rec, q)
            if v is not None:
                unit = rec.units.get(q, si(q).name)
                names += [f"{a} [{unit}]" for a in _axis_names(prefix, v.shape[1])]
        if rec.temperature is not None:
            names.append("temperature [K]")
        for key, value in self._comments.items():
            for line in str(value).splitlines() or [""]:
                self._f.write(f"# {key}: {line}\n")
        self._f.write(",".join(names) + "\n")
        self._names = names

    def _emit(self, data: npt.NDArray[np.uint8]) -> None:
        buffer = getattr(self._f, "buffer", None)
        if (
            isinstance(self._f, io.TextIOWrapper)
            and buffer is not None
            and codecs.lookup(self._f.encoding).name == "utf-8"
        ):
            # the bytes as they are, past the text layer (no decode and re-encode)
            self._wait()
            self._f.flush()
            if self._worker is None:
                self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="csv-write")
            self._in_flight = self._worker.submit(_write_through, buffer, data)
        else:
            self._f.write(data.tobytes().decode("utf-8"))

    def _wait(self) -> None:
        """Wait for the chunk in flight (its OSError, e.g. disk full, raised here)."""
        if self._in_flight is not None:
            pending, self._in_flight = self._in_flight, None
            pending.result()

    def close(self) -> None:
        """Wait for every row to reach the file; call before closing it (idempotent)."""
        try:
            self._wait()
        finally:
            if self._worker is not None:
                self._worker.shutdown(wait=True)
                self._worker = None

    def __enter__(self) -> CsvWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, rec: Recording) -> None:
        """Append the rows of ``rec`` (the first call writes the header)."""
        if self._names is None:
            self._start(rec)
        assert self._names is not None
        cols: list[npt.NDArray[Any] | list[str]] = []
        if rec.t_ns is not None:
            cols.append(np.asarray(rec.t_ns, dtype=np.int64))
        elif rec.t is not None:
            cols.append(np.asarray(rec.t, dtype=np.float64))
        cols += [_field(v) for v in rec.extra.values()]
        for q in ("accel", "gyro"):
            v = getattr(rec, q)
            if v is not None:
                cols.append(np.asarray(v, dtype=np.float64))
        if rec.temperature is not None:
            cols.append(np.asarray(rec.temperature, dtype=np.float64))
        width = sum(c.shape[1] if isinstance(c, np.ndarray) and c.ndim == 2 else 1 for c in cols)
        if width != len(self._names):
            raise ValueError(
                f"this chunk has {width} columns, the first had {len(self._names)} "
                f"({', '.join(self._names)}): every chunk must have the same fields"
            )
        if len(rec) == 0:
            return
        precision = None if self._precision >= 17 else self._precision
        self._emit(format_text(cols, ",", precision))
        self.rows += len(rec)


def _write_through(buffer: Any, data: npt.NDArray[np.uint8]) -> None:
    """Write ``data`` and start the disk's writeback of it (the final fsync then has
    little left to wait for).
    """
    buffer.write(data)
    buffer.flush()
    try:
        os.fdatasync(buffer.fileno())
    except (AttributeError, OSError, io.UnsupportedOperation):
        pass  # not a disk file (a pipe, an in-memory buffer): nothing to write back


def write_csv(
    path: str | os.PathLike[str],
    recording: Recording | Sequence[Recording],
    comments: Mapping[str, str] | None = None,
) -> None:
    """Write ``recording`` (or consecutive chunks) to ``path`` atomically (temp + rename)."""
    from imukit.io.atomic import atomic_text

    chunks = [recording] if isinstance(recording, Recording) else list(recording)
    with atomic_text(path) as f, CsvWriter(f, comments) as w:
        for c in chunks:
            w.write(c)
