"""Writing recordings as CSV with the units in the header."""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from typing import IO, Any

from imukit.io.recording import Recording
from imukit.units import (
    si,
)


def _axis_names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}{a}" for a in "xyz"] if n == 3 else [f"{prefix}{i + 1}" for i in range(n)]


class CsvWriter:
    """Write recordings chunk by chunk as CSV with units in the header.

    The header is ``# key: value`` comment lines (``comments``), then
    ``t [s]`` (or ``t [ns]`` when the chunks have int64 stamps), the extra
    columns, ``ax [m/s^2], ay, az, gx [rad/s], ...`` and ``temperature [K]``;
    :func:`iter_csv` reads it back with its units. Floats are written as the
    shortest text that round-trips the float64 exactly (``precision`` < 17:
    that many significant digits instead).
    """

    def __init__(
        self, f: IO[str], comments: Mapping[str, str] | None = None, *, precision: int = 17
    ) -> None:
        self._f = f
        self._comments = dict(comments or {})
        self._precision = precision
        self._names: list[str] | None = None
        self._fmt = ""
        self.rows = 0

    def _start(self, rec: Recording) -> None:
        names: list[str] = []
        fmts: list[str] = []
        # repr is the shortest text that reads back as the same float64 (0.02984, not
        # %.17g's 0.029839999999999998); fewer digits only when asked for.
        g = "%r" if self._precision >= 17 else f"%.{self._precision}g"
        if rec.t_ns is not None:
            names.append("t [ns]")
            fmts.append("%d")
        elif rec.t is not None:
            names.append("t [s]")
            fmts.append(g)
        for k, v in rec.extra.items():
            names.append(k)
            fmts.append("%s" if v.dtype.kind in "USO" else ("%d" if v.dtype.kind in "iu" else g))
        for q, prefix in (("accel", "a"), ("gyro", "g")):
            v = getattr(rec, q)
            if v is not None:
                axes = _axis_names(prefix, v.shape[1])
                unit = rec.units.get(q, si(q).name)
                names += [f"{a} [{unit}]" for a in axes]
                fmts += [g] * len(axes)
        if rec.temperature is not None:
            names.append("temperature [K]")
            fmts.append(g)
        for key, value in self._comments.items():
            for line in str(value).splitlines() or [""]:
                self._f.write(f"# {key}: {line}\n")
        self._f.write(",".join(names) + "\n")
        self._names = names
        self._fmt = ",".join(fmts) + "\n"

    def write(self, rec: Recording) -> None:
        """Append the rows of ``rec`` (the first call writes the header)."""
        if self._names is None:
            self._start(rec)
        cols: list[list[Any]] = []
        if rec.t_ns is not None:
            cols.append(rec.t_ns.tolist())
        elif rec.t is not None:
            cols.append(rec.t.tolist())
        for v in rec.extra.values():
            cols.append(v.tolist())
        for q in ("accel", "gyro"):
            v = getattr(rec, q)
            if v is not None:
                cols += [list(c) for c in v.T.tolist()]
        if rec.temperature is not None:
            cols.append(rec.temperature.tolist())
        if len(rec) == 0:
            return
        flat = tuple(itertools.chain.from_iterable(zip(*cols, strict=True)))
        self._f.write((self._fmt * len(rec)) % flat)
        self.rows += len(rec)


def write_csv(
    path: str | os.PathLike[str],
    recording: Recording | Sequence[Recording],
    comments: Mapping[str, str] | None = None,
) -> None:
    """Write ``recording`` (or consecutive chunks) to ``path`` atomically (temp + rename)."""
    from imukit.io.atomic import atomic_text

    chunks = [recording] if isinstance(recording, Recording) else list(recording)
    with atomic_text(path) as f:
        w = CsvWriter(f, comments)
        for c in chunks:
            w.write(c)
