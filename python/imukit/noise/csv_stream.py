"""A small chunked CSV reader for long noise recordings (``imukit allan``).

Reads a delimited text file (comma, semicolon, tab or whitespace) a block of rows
at a time, so that a recording of 1e8 rows never sits in memory. Lines starting
with ``#`` are comments; a ``# units: t=s, accel=m/s^2, gyro=rad/s`` line (as the
simulator writes) is parsed, and a last comment line with as many fields as the
data is taken as the header when the file has no other (EuRoC's
``#timestamp [ns],w_RS_S_x [rad s^-1],...``). The general readers live in
:mod:`imukit.io`; this one only needs columns, a time column and chunks.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray

UNITS_PREFIX = "# units:"
CHUNK_ROWS = 200_000


class CsvError(ValueError):
    """The file cannot be read as a table of numbers: says where."""


@dataclass(frozen=True)
class CsvTable:
    """Layout of a delimited numeric file.

    Attributes
    ----------
    path
        The file.
    names
        Column names (``col0``, ``col1``, ... when the file has no header).
    delimiter
        Field separator, None for whitespace.
    skip
        Lines before the first data row.
    rows
        Number of data rows.
    units
        ``name=unit`` items of a ``# units:`` comment line, if any.
    """

    path: Path
    names: tuple[str, ...]
    delimiter: str | None
    skip: int
    rows: int
    units: dict[str, str] = field(default_factory=dict)

    def index(self, name: str) -> int:
        """Column number of ``name`` (a name, or a 0-based number)."""
        if name in self.names:
            return self.names.index(name)
        if name.isdigit() and int(name) < len(self.names):
            return int(name)
        raise CsvError(f"{self.path}: no column {name!r}; the columns are {', '.join(self.names)}")


def _split(line: str, delimiter: str | None) -> list[str]:
    return [f.strip() for f in (line.split(delimiter) if delimiter else line.split())]


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _delimiter(line: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in line:
            return d
    return None


def _count_lines(path: Path) -> int:
    n = 0
    last = b"\n"
    with path.open("rb") as f:
        while block := f.read(1 << 22):
            n += block.count(b"\n")
            last = block[-1:]
    return n + (0 if last == b"\n" else 1)


def open_table(path: str | Path) -> CsvTable:
    """Sniff the layout of ``path`` (header, delimiter, row count).

    Raises
    ------
    CsvError
        Unreadable file, no data rows, a header that does not match the data.
    """
    p = Path(path)
    try:
        with p.open("r", encoding="utf-8", errors="replace") as f:
            head = list(itertools.islice(f, 200))
    except OSError as exc:
        raise CsvError(f"cannot read {p}: {exc.strerror or exc}") from exc
    units: dict[str, str] = {}
    comments: list[str] = []
    i = 0
    while i < len(head) and (head[i].startswith("#") or not head[i].strip()):
        line = head[i].strip()
        if line.lower().startswith(UNITS_PREFIX):
            for item in line[len(UNITS_PREFIX) :].split(","):
                if "=" in item:
                    k, v = item.split("=", 1)
                    units[k.strip()] = v.strip()
        elif line.startswith("#"):
            comments.append(line.lstrip("#").strip())
        i += 1
    if i >= len(head):
        raise CsvError(f"{p}: no data rows (only comments or empty)")
    first = head[i].strip()
    delim = _delimiter(first)
    fields = _split(first, delim)
    if not all(_is_number(v) for v in fields):
        names = tuple(fields)
        i += 1
        if i >= len(head):
            raise CsvError(f"{p}: a header but no data rows")
        ncols = len(_split(head[i], delim))
        if ncols != len(names):
            raise CsvError(f"{p}: the header has {len(names)} columns, line {i + 1} has {ncols}")
    else:
        names = tuple(f"col{k}" for k in range(len(fields)))
        if comments and len(_split(comments[-1], delim)) == len(fields):
            names = tuple(_split(comments[-1], delim))
    total = _count_lines(p)
    rows = total - i
    # Trailing empty lines are not rows.
    return CsvTable(path=p, names=names, delimiter=delim, skip=i, rows=rows, units=units)


def iter_chunks(
    table: CsvTable,
    columns: Sequence[int],
    *,
    time_column: int | None = None,
    integer_time: bool = False,
    chunk_rows: int = CHUNK_ROWS,
) -> Iterator[tuple[npt.NDArray[np.float64] | npt.NDArray[np.int64] | None, FloatArray]]:
    """Yield ``(t, values)`` blocks of at most ``chunk_rows`` rows.

    ``values`` is (rows, len(columns)) float64; ``t`` the time column as float64
    (or int64 with ``integer_time``, for nanosecond stamps), or None.

    Raises
    ------
    CsvError
        A row that is not numbers, naming its line.
    """
    line_no = table.skip
    with table.path.open("r", encoding="utf-8", errors="replace") as f:
        for _ in range(table.skip):
            f.readline()
        while True:
            lines = [ln for ln in itertools.islice(f, chunk_rows) if ln.strip()]
            if not lines:
                return
            values = _parse(table, lines, columns, np.float64, line_no)
            t: npt.NDArray[np.float64] | npt.NDArray[np.int64] | None = None
            if time_column is not None:
                dtype = np.int64 if integer_time else np.float64
                t = _parse(table, lines, [time_column], dtype, line_no)[:, 0]
            line_no += len(lines)
            yield t, values


def _parse(
    table: CsvTable, lines: list[str], columns: Sequence[int], dtype: type, line_no: int
) -> npt.NDArray[np.float64]:
    try:
        out: npt.NDArray[Any] = np.loadtxt(
            lines, delimiter=table.delimiter, usecols=list(columns), ndmin=2, dtype=dtype
        )
    except ValueError as exc:
        m = re.search(r"row (\d+)", str(exc))
        where = f"line {line_no + int(m.group(1)) + 1}" if m else f"lines from {line_no + 1}"
        raise CsvError(f"{table.path}, {where}: not a row of numbers ({exc})") from exc
    return np.asarray(out)
