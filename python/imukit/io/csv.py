"""Delimited text recordings (CSV, TSV, whitespace): layout detection, chunked reading, writing.

Detection, from the first lines of the file:

- **delimiter**: ``,``, ``;``, tab or ``|`` when every sampled line splits into the
  same number of fields, else whitespace;
- **header**: the first non-comment line when it holds names; else the last
  ``#`` comment line above the data when it splits like the data (EuRoC's
  ``#timestamp [ns],w_RS_S_x [rad s^-1],...``); ``# key: value`` comment lines
  above the header are kept as metadata;
- **columns** by name (case, ``_``, ``.`` and spaces ignored): time (``t``, ``time``,
  ``timestamp``, ``stamp``), sample number (``n_samples``, ``sample``, ``index``),
  accelerometer (``ax``, ``acc_x``, ``accel_x``, ``a_RS_S_x``,
  ``linear_acceleration.x``; ``a1..aN`` for redundant clusters), gyroscope
  (``gx``, ``gyr_x``, ``gyro_x``, ``w_RS_S_x``, ``angular_velocity.x``;
  ``g1..gN``), temperature (``temp``, ``temperature``), pairs tables
  (``in_x, in_y, in_z, out_1..out_N``, optional ``condition``); any other column
  is carried along in :attr:`Recording.extra`;
- **units**: from the name (``ax [g]``, ``gx (deg/s)``, ``t_ns``, ``acc_x_mps2``),
  else from ``# accel_unit: g``-style metadata, else guessed from the first chunk
  (:mod:`imukit.units`) with a warning that says how to override.

Every detection can be overridden: ``delimiter``, ``columns`` (one role per file
column, e.g. ``"t,ax,ay,az,gx,gy,gz"``, ``_`` to skip), ``accel_unit``,
``gyro_unit``, ``time_unit``, ``temperature_unit``, ``rate`` (Hz, for files that
have only sample numbers).
"""

from __future__ import annotations

import itertools
import math
import os
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray
from imukit.io.errors import ReadError
from imukit.io.recording import KIND_FIELD, Recording
from imukit.units import (
    COUNTS,
    GYRO_SI,
    Unit,
    guess_accel_unit,
    guess_gyro_unit,
    likely_accel_unit,
    likely_gyro_unit,
    parse_unit,
    require_unit,
    si,
)

DEFAULT_CHUNK_ROWS = 200_000
"""Rows per chunk: about 30 MB of float64 for 7 columns plus the text it came from."""

SNIFF_LINES = 64
_DELIMITERS = (",", ";", "\t", "|")

Progress = Callable[[int, int], None]
"""Called with (bytes done, bytes total) after each chunk."""

# Column roles ---------------------------------------------------------------

_TIME = re.compile(r"^(t|time|timestamp|stamp|ts|sampletime|fieldheaderstamp|%time|headerstamp)$")
_SAMPLE = re.compile(r"^(n|nsamples|samples|sample|samplenumber|index|idx|counter|seq)$")
_ACC = re.compile(
    r"^(a|acc|accel|accelerometer|acceleration|linearacceleration|fieldlinearacceleration"
    r"|arss|f|sf)([xyz])$"
)
_GYR = re.compile(
    r"^(g|gyr|gyro|gyroscope|w|omega|angularvelocity|fieldangularvelocity|wrss|angvel|rate)"
    r"([xyz])$"
)
_ACC_N = re.compile(r"^(a|acc|accel)(\d+)$")
_GYR_N = re.compile(r"^(g|gyr|gyro)(\d+)$")
_OUT_N = re.compile(r"^out(\d+)$")
_TEMP = re.compile(r"^(temp|temperature|imutemp|tempc|tempk|temperaturec|temperaturek)$")
_UNIT_IN_NAME = re.compile(r"^(.*?)\s*[\[(]([^\])]*)[\])]\s*$")
_AXIS = {"x": 0, "y": 1, "z": 2}


def _squash(name: str) -> str:
    return re.sub(r"[\s_.\-#/]", "", name.strip().lower())


@dataclass
class _Column:
    name: str
    role: str  # "t", "sample", "accel", "gyro", "temperature", "out", "extra", "skip"
    index: int = 0  # axis or sensor number within its role
    unit: Unit | None = None
    unit_text: str | None = None


def _classify(name: str) -> _Column:
    """Role and unit of one header name."""
    base, unit_text = name.strip(), None
    m = _UNIT_IN_NAME.match(base)
    if m:
        base, unit_text = m.group(1), m.group(2).strip()
    col = _role_of(base)
    if col.role == "extra" and unit_text is None and "_" in base:
        # a trailing unit token: acc_x_mps2, t_ns, temp_c
        head, _, tail = base.rpartition("_")
        trial = _role_of(head)
        if trial.role != "extra" and parse_unit(tail, _quantity(trial.role)) is not None:
            col, unit_text = trial, tail
    col.name = name
    if unit_text is not None:
        col.unit_text = unit_text
        col.unit = parse_unit(unit_text, _quantity(col.role))
    return col


def _quantity(role: str) -> str | None:
    return {"t": "t", "accel": "accel", "gyro": "gyro", "temperature": "temperature"}.get(role)


def _role_of(base: str) -> _Column:
    s = _squash(base)
    if _TIME.match(s):
        return _Column(base, "t")
    if _SAMPLE.match(s):
        return _Column(base, "sample")
    if m := _ACC.match(s):
        return _Column(base, "accel", _AXIS[m.group(2)])
    if m := _GYR.match(s):
        return _Column(base, "gyro", _AXIS[m.group(2)])
    if m := _ACC_N.match(s):
        return _Column(base, "accel", int(m.group(2)) - 1)
    if m := _GYR_N.match(s):
        return _Column(base, "gyro", int(m.group(2)) - 1)
    if m := _OUT_N.match(s):
        return _Column(base, "out", int(m.group(1)) - 1)
    if _TEMP.match(s):
        return _Column(base, "temperature")
    return _Column(base, "extra")


_ROLE_WORDS = {
    "t": ("t", 0),
    "time": ("t", 0),
    "sample": ("sample", 0),
    "n": ("sample", 0),
    "ax": ("accel", 0),
    "ay": ("accel", 1),
    "az": ("accel", 2),
    "gx": ("gyro", 0),
    "gy": ("gyro", 1),
    "gz": ("gyro", 2),
    "temp": ("temperature", 0),
    "temperature": ("temperature", 0),
    "_": ("skip", 0),
}


def _columns_from_roles(path: Path, roles: Sequence[str], names: Sequence[str]) -> list[_Column]:
    out: list[_Column] = []
    for i, word in enumerate(roles):
        w = word.strip().lower()
        name = names[i] if i < len(names) else w
        if w in _ROLE_WORDS:
            role, idx = _ROLE_WORDS[w]
            out.append(_Column(name, role, idx))
            continue
        c = _role_of(w)
        if c.role == "extra" and w not in ("extra",):
            raise ReadError(
                path,
                f"columns=: unknown role {word!r}; use t, sample, ax, ay, az, gx, gy, gz, extra, "
                "a1..aN, g1..gN, temp, out_1..out_N, or _ to skip a column",
            )
        c.name = name
        out.append(c)
    return out


# Layout detection --------------------------------------------------------------


@dataclass
class CsvLayout:
    """What :func:`sniff` found in a file's first lines."""

    delimiter: str | None
    columns: list[_Column]
    data_line: int  # 1-based line of the first data row
    data_offset: int  # byte offset of the first data row
    metadata: dict[str, str] = field(default_factory=dict)
    has_header: bool = True
    string_columns: frozenset[int] = frozenset()
    int_time: bool = False
    warnings: list[str] = field(default_factory=list)


def _split(line: str, delimiter: str | None) -> list[str]:
    return line.split(delimiter) if delimiter is not None else line.split()


def _names(line: str, delimiter: str | None) -> list[str]:
    """Header fields without surrounding spaces and quotes (pandas and spreadsheets quote)."""
    return [f.strip().strip("\"'").strip() for f in _split(line, delimiter)]


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _detect_delimiter(lines: Sequence[str]) -> str | None:
    """The delimiter most lines split by into the same number (>= 2) of fields.

    A majority rather than all lines, so that one malformed or truncated line is
    reported with its number when parsing, instead of defeating the detection.
    """
    if not lines:
        return None
    for d in _DELIMITERS:
        counts = [len(ln.split(d)) for ln in lines]
        mode = max(set(counts), key=counts.count)
        if mode >= 2 and counts.count(mode) >= 0.8 * len(counts):
            return d
    return None


def _read_head(path: Path, f: IO[bytes]) -> tuple[list[str], list[int]]:
    """The first lines (decoded) and their byte offsets."""
    lines: list[str] = []
    offsets: list[int] = []
    pos = 0
    for i, raw in enumerate(itertools.islice(f, 4 * SNIFF_LINES)):
        try:
            text = raw.decode("utf-8-sig" if i == 0 else "utf-8")
        except UnicodeDecodeError as exc:
            raise ReadError(
                path, "is not UTF-8 text (a binary file?)", line=i + 1, offset=pos + exc.start
            ) from None
        lines.append(text.rstrip("\r\n"))
        offsets.append(pos)
        pos += len(raw)
    return lines, offsets


def _parse_metadata(comment: str, into: dict[str, str]) -> None:
    body = comment.lstrip("#%").strip()
    m = re.match(r"^([A-Za-z][\w .\-/]*?)\s*[:=]\s*(.+)$", body)
    if m:
        into[m.group(1).strip().lower().replace(" ", "_")] = m.group(2).strip()


def sniff(
    path: Path,
    *,
    delimiter: str | None = None,
    columns: Sequence[str] | None = None,
) -> CsvLayout:
    """Detect the layout of the delimited text file ``path`` (see the module docstring)."""
    with open(path, "rb") as f:
        lines, offsets = _read_head(path, f)
    i = 0
    comments: list[int] = []
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        if lines[i].strip():
            comments.append(i)
        i += 1
    if i >= len(lines):
        raise ReadError(path, "holds no data rows (empty, or only comments)", line=len(lines) or 1)
    first = lines[i]
    data_start = i
    metadata: dict[str, str] = {}
    for c in comments:
        _parse_metadata(lines[c], metadata)
    sample = [ln for ln in lines[i : i + SNIFF_LINES] if ln.strip() and not ln.startswith("#")]
    probe_delim = delimiter if delimiter is not None else _detect_delimiter(sample)
    fields = _names(first, probe_delim)
    header: list[str] | None = None
    if not all(_is_number(f) for f in fields):
        # the first line names the columns when the lines after it are data
        header = fields
        data_start = i + 1
        body = [ln for ln in lines[i + 1 : i + 1 + SNIFF_LINES] if ln.strip()]
        if delimiter is None:
            probe_delim = _detect_delimiter([first, *body]) if body else _detect_delimiter([first])
            header = _names(first, probe_delim)
    elif comments:
        last = lines[comments[-1]].lstrip("#% ").rstrip()
        cand = _names(last, probe_delim)
        if len(cand) == len(fields) and sum(not _is_number(c) for c in cand) >= 2:
            header = cand
    if data_start >= len(lines) or not any(
        ln.strip() and not ln.startswith("#") for ln in lines[data_start:]
    ):
        raise ReadError(path, "has a header but no data rows", line=data_start + 1)
    first_data = next(
        k
        for k in range(data_start, len(lines))
        if lines[k].strip() and not lines[k].startswith("#")
    )
    data_fields = [f.strip() for f in _split(lines[first_data], probe_delim)]
    if header is not None and len(header) != len(data_fields):
        raise ReadError(
            path,
            f"the header has {len(header)} columns but the data has {len(data_fields)} "
            f"(delimiter {probe_delim!r}); give the delimiter or fix the header",
            line=first_data + 1,
        )
    warnings: list[str] = []
    names = header or [f"column_{k + 1}" for k in range(len(data_fields))]
    if columns is not None:
        if len(columns) != len(data_fields):
            raise ReadError(
                path,
                f"columns= names {len(columns)} roles but the file has {len(data_fields)} columns",
            )
        cols = _columns_from_roles(path, columns, names)
        if header is not None:
            for col, h in zip(cols, header, strict=True):
                hc = _classify(h)
                if hc.unit is not None and _quantity(hc.role) == _quantity(col.role):
                    col.unit, col.unit_text = hc.unit, hc.unit_text
    elif header is not None:
        cols = [_classify(h) for h in header]
    else:
        defaults = {7: "t,ax,ay,az,gx,gy,gz", 6: "ax,ay,az,gx,gy,gz", 8: "t,ax,ay,az,gx,gy,gz,temp"}
        if len(data_fields) not in defaults:
            raise ReadError(
                path,
                f"has no header and {len(data_fields)} columns; name them with columns= "
                "(e.g. 't,ax,ay,az,gx,gy,gz') or --columns",
                line=first_data + 1,
            )
        roles = defaults[len(data_fields)].split(",")
        cols = _columns_from_roles(path, roles, roles)
        warnings.append(
            f"no header: the {len(data_fields)} columns were read as {defaults[len(data_fields)]} "
            "(give columns= if that is wrong)"
        )
    strings = frozenset(
        k for k, v in enumerate(data_fields) if not _is_number(v) and cols[k].role != "skip"
    )
    for k in strings:
        if cols[k].role not in ("extra",):
            raise ReadError(
                path,
                f"column {cols[k].name!r} ({cols[k].role}) holds text {data_fields[k]!r}, "
                "not a number",
                line=first_data + 1,
            )
    t_cols = [k for k, c in enumerate(cols) if c.role == "t"]
    int_time = False
    if t_cols:
        # integer stamps (ns, us) are parsed as int64 so that none is rounded; seconds
        # that happen to be whole on the first row ("0") are not integer stamps
        k = t_cols[0]
        rows = [
            _split(ln, probe_delim)
            for ln in lines[first_data:]
            if ln.strip() and not ln.startswith("#")
        ][:SNIFF_LINES]
        stamps = [r[k].strip() for r in rows if len(r) == len(cols)]
        t_unit = cols[k].unit
        unit = t_unit.name if t_unit is not None else None
        int_time = (
            unit != "s"
            and bool(stamps)
            and all(re.fullmatch(r"[+-]?\d+", v) is not None for v in stamps)
        )
    return CsvLayout(
        delimiter=probe_delim,
        columns=cols,
        data_line=first_data + 1,
        data_offset=offsets[first_data],
        metadata=metadata,
        has_header=header is not None,
        string_columns=strings,
        int_time=int_time,
        warnings=warnings,
    )


# Reading -----------------------------------------------------------------------


@dataclass
class _Plan:
    """Which file column feeds which Recording field, with units decided."""

    t: int | None = None
    sample: int | None = None
    accel: list[int] = field(default_factory=list)
    gyro: list[int] = field(default_factory=list)
    out: list[int] = field(default_factory=list)
    temperature: int | None = None
    extra: list[int] = field(default_factory=list)
    units: dict[str, Unit | None] = field(default_factory=dict)


def _ordered(path: Path, cols: list[_Column], role: str) -> list[int]:
    found = {c.index: k for k, c in enumerate(cols) if c.role == role}
    if not found:
        return []
    n = max(found) + 1
    missing = [i for i in range(n) if i not in found]
    if missing or n < 3:
        label = {"accel": "accelerometer", "gyro": "gyroscope", "out": "pairs output"}[role]
        have = ", ".join(cols[k].name for k in sorted(found.values()))
        raise ReadError(
            path,
            f"incomplete {label} columns ({have}): need 3 axes x, y, z (or sensors 1..N, N >= 3)",
        )
    dup = [c for c in cols if c.role == role]
    if len(dup) != len(found):
        raise ReadError(path, f"two columns claim the same {role} axis: {[c.name for c in dup]}")
    return [found[i] for i in range(n)]


def _single(path: Path, cols: list[_Column], role: str) -> int | None:
    ks = [k for k, c in enumerate(cols) if c.role == role]
    if len(ks) > 1:
        raise ReadError(path, f"more than one {role} column: {[cols[k].name for k in ks]}")
    return ks[0] if ks else None


def _group_unit(path: Path, cols: list[_Column], ks: list[int], quantity: str) -> Unit | None:
    """The one unit the header gives a column group; mixed units are refused."""
    named = {u.name if (u := cols[k].unit) is not None else None for k in ks if cols[k].unit_text}
    for k in ks:
        if cols[k].unit_text is not None and cols[k].unit is None:
            raise ReadError(
                path, f"column {cols[k].name!r}: unknown {quantity} unit {cols[k].unit_text!r}"
            )
    if len(named) > 1:
        raise ReadError(
            path,
            f"mixed units in the {quantity} columns ({', '.join(cols[k].name for k in ks)}); "
            "all axes of one sensor kind must have the same unit",
        )
    if not named:
        return None
    return next(cols[k].unit for k in ks if cols[k].unit is not None)


_META_UNIT_KEYS = {
    "accel": ("accel_unit", "accelerometer_unit", "acc_unit", "unit_accel", "accel_units"),
    "gyro": ("gyro_unit", "gyroscope_unit", "gyr_unit", "unit_gyro", "gyro_units"),
    "t": ("time_unit", "t_unit", "unit_time"),
    "temperature": ("temperature_unit", "temp_unit"),
}


def _meta_unit(path: Path, metadata: Mapping[str, str], quantity: str) -> Unit | None:
    for key in _META_UNIT_KEYS[quantity]:
        if key in metadata:
            try:
                return require_unit(metadata[key], quantity, f"metadata {key}")
            except ValueError as exc:
                raise ReadError(path, str(exc)) from None
    units = metadata.get("units")
    if units:
        # "# units: accel=g gyro=deg/s t=s"
        for m in re.finditer(r"(\w+)\s*=\s*([^\s,;]+)", units):
            q = {
                "accel": "accel",
                "accelerometer": "accel",
                "gyro": "gyro",
                "gyroscope": "gyro",
                "t": "t",
                "time": "t",
                "temperature": "temperature",
            }.get(m.group(1).lower())
            if q == quantity:
                try:
                    return require_unit(m.group(2), quantity, "metadata units")
                except ValueError as exc:
                    raise ReadError(path, str(exc)) from None
    return None


def _units_line(path: Path, layout: CsvLayout) -> None:
    """Per-column units of a ``# units: t=s, ax=m/s^2, ...`` line (imukit's simulator)."""
    units = layout.metadata.get("units")
    if not units:
        return
    by_name = {_squash(c.name): c for c in layout.columns}
    for m in re.finditer(r"([\w.\[\]]+)\s*=\s*([^\s,;]+)", units):
        c = by_name.get(_squash(m.group(1)))
        if c is None or c.unit_text is not None:
            continue
        c.unit_text = m.group(2)
        c.unit = parse_unit(c.unit_text, _quantity(c.role))


def _plan(
    path: Path, layout: CsvLayout, overrides: Mapping[str, str | None], *, require_imu: bool = True
) -> _Plan:
    _units_line(path, layout)
    cols = layout.columns
    p = _Plan(
        t=_single(path, cols, "t"),
        sample=_single(path, cols, "sample"),
        accel=_ordered(path, cols, "accel"),
        gyro=_ordered(path, cols, "gyro"),
        out=_ordered(path, cols, "out"),
        temperature=_single(path, cols, "temperature"),
        extra=[k for k, c in enumerate(cols) if c.role == "extra"],
    )
    if not p.accel and not p.gyro and not p.out and (require_imu or not p.extra):
        names = ", ".join(c.name for c in cols)
        raise ReadError(
            path,
            f"no accelerometer or gyroscope columns among: {names}. Name them (ax, ay, az, "
            "gx, gy, gz; acc_x, gyr_x ...) or give columns= / --columns",
        )
    groups = {
        "accel": p.accel,
        "gyro": p.gyro,
        "t": [p.t] if p.t is not None else [],
        "temperature": [p.temperature] if p.temperature is not None else [],
    }
    for q, ks in groups.items():
        if not ks:
            continue
        flag = overrides.get(q)
        if flag:
            try:
                p.units[q] = require_unit(flag, q, f"{q}_unit")
            except ValueError as exc:
                raise ReadError(path, str(exc)) from None
        else:
            p.units[q] = _group_unit(path, cols, ks, q) or _meta_unit(path, layout.metadata, q)
    return p


def _locate(
    path: Path,
    lines: Sequence[str],
    first_line: int,
    delimiter: str | None,
    layout: CsvLayout,
    numeric: Sequence[int],
) -> ReadError:
    """The first malformed line of a chunk numpy refused, as a ReadError."""
    n = len(layout.columns)
    for j, ln in enumerate(lines):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        parts = _split(ln.rstrip("\r"), delimiter)
        if len(parts) != n:
            more = " (truncated?)" if len(parts) < n else ""
            return ReadError(
                path, f"expected {n} fields, found {len(parts)}{more}", line=first_line + j
            )
        for k in numeric:
            v = parts[k].strip()
            try:
                float(v)
            except ValueError:
                return ReadError(
                    path,
                    f"column {layout.columns[k].name!r}: {v[:40]!r} is not a number",
                    line=first_line + j,
                )
            if k == _int_time_col(layout) and re.fullmatch(r"[+-]?\d+", v) is None:
                return ReadError(
                    path,
                    f"time column {layout.columns[k].name!r}: {v[:40]!r} is not an integer "
                    "like the rows before it",
                    line=first_line + j,
                )
    return ReadError(path, "malformed rows", line=first_line)


def _int_time_col(layout: CsvLayout) -> int | None:
    if not layout.int_time:
        return None
    return next(k for k, c in enumerate(layout.columns) if c.role == "t")


def _decode(path: Path, raw: list[bytes], first_line: int, offset: int) -> list[str]:
    blob = b"".join(raw)
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = first_line + blob.count(b"\n", 0, exc.start)
        raise ReadError(
            path, "is not UTF-8 text (binary or corrupt data)", line=line, offset=offset + exc.start
        ) from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def _parse(
    path: Path,
    lines: list[str],
    first_line: int,
    layout: CsvLayout,
    usecols: list[int],
    dtype: type[Any],
) -> npt.NDArray[Any]:
    if not usecols:
        return np.empty((len(lines), 0))
    try:
        arr = np.loadtxt(
            lines,
            delimiter=layout.delimiter,
            comments="#",
            usecols=usecols,
            dtype=dtype,
            ndmin=2,
            encoding=None,
        )
    except (ValueError, IndexError, OverflowError):
        numeric = [
            k
            for k in range(len(layout.columns))
            if k not in layout.string_columns and layout.columns[k].role != "skip"
        ]
        raise _locate(path, lines, first_line, layout.delimiter, layout, numeric) from None
    return arr


def _time_unit(
    path: Path, plan: _Plan, layout: CsvLayout, t_raw: npt.NDArray[Any]
) -> tuple[Unit, str | None]:
    unit = plan.units.get("t")
    if unit is not None:
        return unit, None
    d = np.diff(t_raw.astype(np.float64))
    step = float(np.median(d)) if d.size else math.nan
    if layout.int_time and math.isfinite(step):
        if step >= 5e4:
            name = "ns"
        elif step >= 50:
            name = "us"
        elif step >= 1:
            name = "ms"
        else:
            name = "s"
    else:
        name = "s"
    u = parse_unit(name, "t")
    assert u is not None
    return u, (
        f"time unit not given: read as {name} (median step {step:.6g}); give time_unit= / "
        "--time-unit if wrong"
    )


def iter_csv(
    path: str | os.PathLike[str],
    *,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    delimiter: str | None = None,
    columns: Sequence[str] | str | None = None,
    accel_unit: str | None = None,
    gyro_unit: str | None = None,
    time_unit: str | None = None,
    temperature_unit: str | None = None,
    rate: float | None = None,
    kind: str | None = None,
    require_imu: bool = True,
    progress: Progress | None = None,
    format_name: str = "csv",
    extra_source: Mapping[str, Any] | None = None,
) -> Iterator[Recording]:
    """Read a delimited text recording chunk by chunk (memory bounded by ``chunk_rows``).

    Parameters
    ----------
    path
        The file.
    chunk_rows
        Rows per yielded :class:`Recording`.
    delimiter, columns, accel_unit, gyro_unit, time_unit, temperature_unit
        Overrides of the detection (see the module docstring).
    rate
        Sample rate in Hz, used for time when the file has only sample numbers
        (or nothing): ``t = sample / rate``.
    kind
        ``"accelerometer"`` or ``"gyroscope"``: what the ``out_1..out_N`` columns of a
        pairs table are (required for such a table).
    require_imu
        False reads a file without accelerometer or gyroscope columns as its other
        columns (:attr:`Recording.extra`), e.g. a single-axis gyro for ``imukit
        allan``; True (the default) refuses it, naming the columns found.
    progress
        Called with (bytes done, bytes total) after each chunk.

    Yields
    ------
    Recording
        Consecutive chunks; units are decided on the first chunk and kept.
        ``source`` names the file's ``columns``, which of them are the ``axes``
        (``{"accel": [...], "gyro": [...]}`` in axis order) and the
        ``sample_column``, and how the units were decided (``units_decided``).
    """
    p = Path(path)
    if chunk_rows < 1:
        raise ValueError(f"chunk_rows must be >= 1; got {chunk_rows}")
    if isinstance(columns, str):
        columns = [c for c in columns.split(",")]
    layout = sniff(p, delimiter=delimiter, columns=columns)
    plan = _plan(
        p,
        layout,
        {"accel": accel_unit, "gyro": gyro_unit, "t": time_unit, "temperature": temperature_unit},
        require_imu=require_imu,
    )
    out_field: str | None = None
    if plan.out:
        if kind not in KIND_FIELD:
            raise ReadError(
                p,
                "is a pairs table (out_1..out_N columns): say which sensor kind the outputs "
                "are with kind='accelerometer' or 'gyroscope' (--kind)",
            )
        out_field = KIND_FIELD[kind]
        if getattr(plan, out_field):
            raise ReadError(p, f"has both out_1..out_N and {out_field} columns")
        unit_flag = accel_unit if out_field == "accel" else gyro_unit
        plan.units[out_field] = (
            require_unit(unit_flag, out_field, f"{out_field}_unit") if unit_flag else si(out_field)
        )
    total = p.stat().st_size
    numeric = [
        k
        for k in range(len(layout.columns))
        if k not in layout.string_columns and layout.columns[k].role != "skip"
    ]
    int_t = _int_time_col(layout)
    float_cols = [k for k in numeric if k != int_t]
    pos = {k: j for j, k in enumerate(float_cols)}
    warnings = list(layout.warnings)
    units_final: dict[str, Unit] = {}
    source: dict[str, Any] = {
        "path": str(p),
        "format": format_name,
        "delimiter": layout.delimiter if layout.delimiter is not None else "whitespace",
        "columns": [c.name for c in layout.columns],
        # which file columns are the axes, in axis order, and the sample counter
        "axes": {
            q: [layout.columns[k].name for k in ks]
            for q, ks in (
                ("accel", plan.out if out_field == "accel" else plan.accel),
                ("gyro", plan.out if out_field == "gyro" else plan.gyro),
            )
            if ks
        },
        "sample_column": layout.columns[plan.sample].name if plan.sample is not None else None,
        "metadata": dict(layout.metadata),
        **(extra_source or {}),
    }
    sample_base = 0
    with open(p, "rb") as f:
        f.seek(layout.data_offset)
        offset = layout.data_offset
        line_no = layout.data_line
        while True:
            raw = list(itertools.islice(f, chunk_rows))
            if not raw:
                break
            lines = _decode(p, raw, line_no, offset)
            body = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
            if not body:
                offset += sum(len(r) for r in raw)
                line_no += len(raw)
                continue
            vals = _parse(p, lines, line_no, layout, float_cols, np.float64)
            if vals.shape[0] != len(body):  # numpy skipped lines we did not
                raise _locate(p, lines, line_no, layout.delimiter, layout, numeric)
            t_int = (
                _parse(p, lines, line_no, layout, [int_t], np.int64)[:, 0]
                if int_t is not None
                else None
            )
            strs = {
                k: _parse(p, lines, line_no, layout, [k], str)[:, 0] for k in layout.string_columns
            }
            rec = _chunk(
                p,
                layout,
                plan,
                vals,
                pos,
                t_int,
                strs,
                units_final,
                warnings,
                source,
                out_field,
                rate,
                sample_base,
            )
            sample_base += len(rec)
            offset += sum(len(r) for r in raw)
            line_no += len(raw)
            if progress is not None:
                progress(offset, total)
            yield rec
    if sample_base == 0:
        raise ReadError(p, "holds a header but no data rows", line=layout.data_line)


def _doubt(q: str, declared: Unit, data: FloatArray) -> str | None:
    """A warning when the values contradict the unit the file or the flags declare.

    Only the clear cases (:mod:`imukit.units`): an accelerometer said to be in
    m/s^2 whose median norm is about 1 (g?) or said to be in g with a norm about
    9.8, and a gyro in rad/s with sustained rates above 10 rad/s (deg/s?); a moving
    rad/s gyro may well have a median rate above the resting threshold.
    """
    if declared.name == COUNTS:
        return None
    norms = np.linalg.norm(data[:, :3], axis=1)
    if q == "accel":
        likely, why = likely_accel_unit(norms)
    else:
        likely, why = likely_gyro_unit(norms, context="moving")
        if declared.name != GYRO_SI:
            return None
    if likely is None or likely == declared.name:
        return None
    return (
        f"{q} is declared in {declared.name} but the values look like {likely} ({why}); "
        "check the unit"
    )


def _chunk(
    p: Path,
    layout: CsvLayout,
    plan: _Plan,
    vals: FloatArray,
    pos: Mapping[int, int],
    t_int: npt.NDArray[np.int64] | None,
    strs: Mapping[int, npt.NDArray[Any]],
    units_final: dict[str, Unit],
    warnings: list[str],
    source: dict[str, Any],
    out_field: str | None,
    rate: float | None,
    sample_base: int,
) -> Recording:
    def cols(ks: list[int]) -> FloatArray:
        return vals[:, [pos[k] for k in ks]]

    first = not units_final
    accel = cols(plan.accel) if plan.accel else None
    gyro = cols(plan.gyro) if plan.gyro else None
    if out_field == "accel":
        accel = cols(plan.out)
    elif out_field == "gyro":
        gyro = cols(plan.out)
    if first:
        found: dict[str, str] = {}
        for q, data in (("accel", accel), ("gyro", gyro)):
            if data is None:
                continue
            u = plan.units.get(q)
            if u is None:
                u, why = (
                    guess_accel_unit(data)
                    if q == "accel"
                    else guess_gyro_unit(data, units_final.get("accel"))
                )
                warnings.append(
                    f"{q} unit not given: {why} (give {q}_unit= / --{q}-unit to override)"
                )
                found[q] = f"guessed {u.name}"
            else:
                found[q] = u.name
                doubt = _doubt(q, u, data)
                if doubt:
                    warnings.append(doubt)
            units_final[q] = u
        if plan.temperature is not None:
            u = plan.units.get("temperature")
            if u is None:
                med = float(np.nanmedian(vals[:, pos[plan.temperature]]))
                u = parse_unit("K" if med > 150 else "degC", "temperature")
                assert u is not None
                warnings.append(f"temperature unit not given: read as {u.name} (median {med:.4g})")
            units_final["temperature"] = u
        source["units_in_file"] = {q: u.name for q, u in units_final.items()}
        source["units_decided"] = found
    if accel is not None:
        accel = units_final["accel"].to_si(accel)
    if gyro is not None:
        gyro = units_final["gyro"].to_si(gyro)
    # a reading in counts stays in counts; everything else is SI from here on
    units = {
        q: (COUNTS if u.scale is None else si(q).name)
        for q, u in units_final.items()
        if q in ("accel", "gyro")
    }
    t: FloatArray | None = None
    t_ns: npt.NDArray[np.int64] | None = None
    if plan.t is not None:
        raw_t = t_int if t_int is not None else vals[:, pos[plan.t]]
        if first or "t" not in units_final:
            tu, t_why = _time_unit(p, plan, layout, raw_t)
            units_final["t"] = tu
            if t_why:
                warnings.append(t_why)
        tu = units_final["t"]
        if t_int is not None and tu.name in ("ns", "us", "ms", "s"):
            mult = {"ns": 1, "us": 1_000, "ms": 1_000_000, "s": 1_000_000_000}[tu.name]
            if np.any(np.abs(t_int) > np.iinfo(np.int64).max // mult):
                raise ReadError(p, f"time stamps too large for int64 nanoseconds in {tu.name}")
            t_ns = t_int * mult
            t = t_ns.astype(np.float64) * 1e-9
        else:
            t = tu.to_si(np.asarray(raw_t, dtype=np.float64))
        units["t"] = "s"
    elif rate is not None:
        if plan.sample is not None:
            t = vals[:, pos[plan.sample]] / rate
        else:
            t = (sample_base + np.arange(vals.shape[0])) / rate
        units["t"] = "s"
        source["time_from"] = f"sample number / rate ({rate} Hz)"
    temperature = None
    if plan.temperature is not None:
        temperature = units_final["temperature"].to_si(vals[:, pos[plan.temperature]])
        units["temperature"] = "K"
    extra: dict[str, npt.NDArray[Any]] = {}
    for k in [*([plan.sample] if plan.sample is not None else []), *plan.extra]:
        name = layout.columns[k].name
        extra[name] = strs[k] if k in strs else vals[:, pos[k]]
    return Recording(
        t=t,
        accel=accel,
        gyro=gyro,
        temperature=temperature,
        t_ns=t_ns,
        units=units,
        source=source,
        extra=extra,
        warnings=tuple(warnings),
    )


# Writing -------------------------------------------------------------------------


def _axis_names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}{a}" for a in "xyz"] if n == 3 else [f"{prefix}{i + 1}" for i in range(n)]


class CsvWriter:
    """Write recordings chunk by chunk as CSV with units in the header.

    The header is ``# key: value`` comment lines (``comments``), then
    ``t [s]`` (or ``t [ns]`` when the chunks have int64 stamps), the extra
    columns, ``ax [m/s^2], ay, az, gx [rad/s], ...`` and ``temperature [K]``;
    :func:`iter_csv` reads it back with its units. Floats are written with 17
    significant digits (``precision``), which round-trips float64 exactly.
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
        g = f"%.{self._precision}g"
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
