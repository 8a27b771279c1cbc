"""Recordings for the field and turns calibrations: time, accelerometer, gyroscope.

The plain layout ``t,ax,ay,az[,gx,gy,gz]`` (header required, ``#`` comments,
comma-separated) is read here directly: the time column in ``time_unit``, else
the unit a ``# units: t=ns, ...`` comment line states (the line
:func:`imukit.io.read` reads), else the unit the stamps look like
(:func:`imukit.units.judgement.likely_time_unit`, with a note); stamps that cannot
be in the unit given or stated (:func:`imukit.units.judgement.time_unit_doubt`)
are refused naming ``--time-unit``. Integer stamps are parsed as int64 (a float64
cannot hold 1e18 ns exactly); the samples are kept as they are (the calibration
judges their unit). Any other layout goes to :func:`imukit.io.read` (EuRoC,
imu_tk, imucal, CSV with other column names, bags, ULog), whose notes are passed
back to the caller: the text formats' time unit is judged by the CSV reader with the
same rule, and stamps of a bag or a ULog (whose unit the format states) that cannot
be seconds are refused.

The file is read as bytes and its rows parsed by the core
(:func:`imukit._core.parse_text`) without being split into Python strings.
"""

from __future__ import annotations

import codecs
import itertools
import math
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from imukit._arrays import FloatArray
from imukit._core import TextError, TextLayout, TextRows, parse_text
from imukit.errors import BadInputError, DataError
from imukit.units import TIME_UNITS, parse_unit
from imukit.units.judgement import (
    LARGEST_VALUE,
    guess_accel_unit,
    guess_gyro_unit,
    implausible_seconds,
    temperature_unit_not_given,
    time_unit_doubt,
    time_unit_not_given,
    unit_not_given,
)
from imukit.units.registry import ZERO_CELSIUS

if TYPE_CHECKING:
    from imukit.io.recording import Recording

_UNITS_LINE = re.compile(r"^\s*#\s*units\s*:(.*)$", re.IGNORECASE)
_UNIT_ITEM = re.compile(r"([\w.\[\]]+)\s*=\s*([^\s,;]+)")
_INTEGER = re.compile(rb"[+-]?\d+")
_ROW = re.compile(rb"^[ \t\r\f\v]*[^#\s]", re.MULTILINE)
"""A line that is neither blank nor a comment."""
_FIX = "give the unit they are in with time_unit= s, ms, us or ns"


TEMPERATURE_NAMES = ("temperature", "temp", "imu.temperature", "imu_temperature", "temp_c")
"""Names of a temperature column (any case), tried in this order."""


@dataclass(frozen=True, eq=False)
class FieldRecording:
    """Samples of one recording: ``t`` (K,) s from the first sample, ``accel`` (K, 3),
    ``gyro`` (K, 3) or None, and ``notes`` the reader has for the user.

    ``temperature`` (K,) is the plain layout's temperature column as written
    (:data:`TEMPERATURE_NAMES`; None without one, or when a value in it is not a
    number), ``temperature_column`` its name in the header, ``temperature_unit`` its
    unit: the one a ``# units:`` line gives it (by its name or as ``temperature``, as
    :func:`imukit.io.read` takes it), else judged as that reader judges it
    (:func:`imukit.units.judgement.temperature_unit_not_given`); None when the line
    names a unit no temperature has.
    """

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray | None
    notes: tuple[str, ...] = ()
    temperature: FloatArray | None = None
    temperature_column: str | None = None
    temperature_unit: str | None = "degC"

    def temperature_summary(self) -> dict[str, Any] | None:
        """``{"mean", "min", "max", "unit": "degC", "column"}`` of the temperature
        column in deg C, or None without one, when a value is not finite, or when its
        unit has no conversion to deg C (a thermometer's counts).
        """
        temp = self.temperature
        if temp is None or temp.size == 0 or not np.all(np.isfinite(temp)):
            return None
        if self.temperature_unit != "degC":  # the column's own numbers when in deg C
            u = (
                None
                if self.temperature_unit is None
                else parse_unit(self.temperature_unit, "temperature")
            )
            if u is None or u.scale is None:
                return None
            temp = u.to_si(temp) - ZERO_CELSIUS
        return {
            "mean": float(temp.mean()),
            "min": float(temp.min()),
            "max": float(temp.max()),
            "unit": "degC",
            "column": self.temperature_column,
        }


def read_field_recording(
    path: str | os.PathLike[str],
    *,
    rate: float | None = None,
    time_unit: str | None = None,
    given: tuple[str, ...] = (),
) -> FieldRecording:
    """Read a recording for the field calibration (module docstring).

    Parameters
    ----------
    path
        The file.
    rate
        Sample rate (Hz) replacing the time column, or standing in for a missing one.
    time_unit
        Unit of the time column: one of :data:`imukit.units.TIME_UNITS`; None takes
        the unit the file states, else judges it from the stamps (with a note).
    given
        The quantities (``"accel"``, ``"gyro"``) whose unit the caller was given: not
        judged, no note for them (the samples stay raw either way).

    Returns
    -------
    FieldRecording

    Raises
    ------
    ValueError
        Unreadable or malformed file (naming what is wrong), no time without ``rate``,
        time stamps that cannot be in the unit given or stated.
    """
    path = Path(path)
    if time_unit is not None and time_unit not in TIME_UNITS:
        raise BadInputError(f"time_unit must be one of {', '.join(TIME_UNITS)}; got {time_unit!r}")
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise BadInputError(f"--rate must be a positive sample rate in Hz; got {rate}")
    if path.suffix.lower() in BINARY_SUFFIXES or path.is_dir():  # a bag, a ULog, a folder
        return _without_notes(_read_other(path, None, rate, time_unit), given)
    try:
        raw = path.read_bytes()
        # the whole file must be text; the rows go to the core as bytes, so a large
        # file is never split into Python strings (nor decoded, when it is ASCII)
        if not raw.isascii():
            raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or exc  # "No such file or directory", not its repr
        raise BadInputError(f"cannot read {path}: {why}") from None
    raw = _universal_newlines(raw.removeprefix(codecs.BOM_UTF8))
    # the header is the first line that is neither blank nor a comment; the core skips
    # the comment and blank lines among the rows itself
    top, header_line, body = _split_header(raw)
    if header_line is None or _ROW.search(body) is None:
        raise BadInputError(f"{path} has no data: expected a header t,ax,ay,az,gx,gy,gz and rows")
    header_at = len(top) + 1  # the header's line number in the file
    written = [h.strip() for h in _header_fields(header_line)]
    header = [h.lower() for h in written]
    need = ["ax", "ay", "az"]
    missing = [c for c in need if c not in header]
    if missing:
        # Not the plain layout: let the format readers (EuRoC, imu_tk, imucal, ...) try.
        return _without_notes(_read_other(path, header, rate, time_unit), given)
    if "t" not in header and rate is None:
        raise BadInputError(f"{path}: no t column; pass rate= (Hz)")
    col = {name: i for i, name in enumerate(header)}
    # only the columns used are parsed: other columns (a note, a counter) are ignored,
    # as imukit.io.read keeps them aside
    names = [c for c in ("t", *need, "gx", "gy", "gz") if c in col]
    if not all(c in col for c in ("gx", "gy", "gz")):
        names = [c for c in names if c not in ("gx", "gy", "gz")]
    # a time column written as integers is so throughout: its first and last lines tell;
    # integer stamps of 1e18 ns do not fit a float64 exactly, so they are parsed as int64
    it = col.get("t")
    ends = [ln for ln in _end_lines(body, 100) if ln.strip() and not ln.lstrip().startswith(b"#")]
    integer = (
        rate is None and it is not None and all(_INTEGER.fullmatch(_field(ln, it)) for ln in ends)
    )
    # the temperature column (a session's summary travels with the calibration) is
    # parsed with the rest; one that does not parse is left out, not an error
    temp = next((header.index(n) for n in TEMPERATURE_NAMES if n in header), None)
    rows = None
    if temp is not None:
        try:
            rows, integer = _parse_rows(
                path, raw, body, header_at, header, [*names, header[temp]], integer
            )
        except ValueError:
            temp = None
    if rows is None:
        rows, integer = _parse_rows(path, raw, body, header_at, header, names, integer)
    wanted = names if temp is None else [*names, header[temp]]
    values = rows.floats
    # the core gives the float fields in the file's order
    used = [h for h in header if h in wanted and not (integer and h == "t")]
    fcol = {name: j for j, name in enumerate(used)}
    # take() copies the columns once, into C order (fancy indexing gives F order)
    accel = values.take([fcol[c] for c in need], axis=1)
    gyro = values.take([fcol[c] for c in ("gx", "gy", "gz")], axis=1) if "gx" in fcol else None
    _check_values(path, accel, gyro)
    notes = _unit_notes(top, accel, gyro, given)
    if rate is not None:
        t = np.arange(len(values)) / rate
    else:
        stamps: Any = rows.ints[:, 0] if integer else values[:, fcol["t"]]
        t = _plain_time(path, top, stamps, integer, time_unit, notes)
    if temp is None:
        return FieldRecording(t, accel, gyro, tuple(notes))
    temperature = np.ascontiguousarray(values[:, fcol[header[temp]]])
    unit = _temperature_unit(top, header[temp], temperature)
    return FieldRecording(t, accel, gyro, tuple(notes), temperature, written[temp], unit)


def _temperature_unit(lines: list[str], column: str, values: FloatArray) -> str | None:
    """The unit of the temperature column ``column`` (lower case): the one a ``# units:``
    line above the header gives it, by its name or as ``temperature`` (None when no
    temperature has that unit), else :func:`temperature_unit_not_given`'s.
    """
    for ln in lines:
        m = _UNITS_LINE.match(ln)
        if m is None:
            continue
        for name, text in _UNIT_ITEM.findall(m.group(1)):
            if name.lower() in (column, "temperature"):
                u = parse_unit(text, "temperature")
                return None if u is None else u.name
    return temperature_unit_not_given(values)[0]


def _field(line: bytes, i: int) -> bytes:
    """The ``i``-th comma-separated field of ``line``, stripped (empty when short)."""
    parts = line.split(b",", i + 1)
    return parts[i].strip() if len(parts) > i else b""


def _end_lines(body: bytes, k: int) -> list[bytes]:
    """The first ``k`` and the last ``k`` lines of ``body`` (the lines between not copied)."""
    head = 0
    for _ in range(k):
        head = body.find(b"\n", head) + 1
        if head == 0:  # k lines or fewer
            return body.split(b"\n")
    tail = len(body)
    for _ in range(k):
        tail = body.rfind(b"\n", 0, tail)
        if tail < 0:
            break
    return [*body[:head].split(b"\n")[:k], *body[tail + 1 :].split(b"\n")[-k:]]


def _header_fields(line: str) -> list[str]:
    """The header's fields: split at commas, or as CSV when it quotes a name."""
    if '"' not in line:
        return line.split(",")  # what the csv module gives for a line without quotes
    import csv

    return next(csv.reader([line]))


def _universal_newlines(raw: bytes) -> bytes:
    """``raw`` with lone carriage returns (old Mac line ends) made line feeds, as a
    file read as text has them; CRLF stays (the core reads it as one line end).
    """
    if b"\r" not in raw or raw.count(b"\r") == raw.count(b"\r\n"):
        return raw
    return raw.replace(b"\r\n", b"\n").replace(b"\r", b"\n")


def _split_header(raw: bytes) -> tuple[list[str], str | None, bytes]:
    """(the comment and blank lines above the header, the header line or None, the
    bytes after it). The lines returned are decoded (the caller checked the file is UTF-8).
    """
    top: list[str] = []
    start = 0
    while start < len(raw):
        end = raw.find(b"\n", start)
        end = len(raw) if end < 0 else end
        line = raw[start:end].decode("utf-8").rstrip("\r")
        if line.strip() and not line.lstrip().startswith("#"):
            return top, line, raw[end + 1 :]
        top.append(line)
        start = end + 1
    return top, None, b""


def _parse_rows(
    path: Path,
    raw: bytes,
    body: bytes,
    header_at: int,
    header: list[str],
    names: list[str],
    integer: bool,
) -> tuple[TextRows, bool]:
    """:func:`_parse_body`, again with ``t`` as float64 when an integer-looking time
    column holds a float further down; and whether ``t`` was read as int64.
    """
    rows = _parse_body(path, raw, body, header_at, header, names, integer)
    if rows is not None:
        return rows, integer
    rows = _parse_body(path, raw, body, header_at, header, names, False)
    assert rows is not None
    return rows, False


def _parse_body(
    path: Path,
    raw: bytes,
    body: bytes,
    header_at: int,
    header: list[str],
    names: list[str],
    integer: bool,
) -> TextRows | None:
    """The rows after the header parsed in the core: the used columns as float64 (``t``
    as int64 when ``integer``), the others skipped; None when ``integer`` and a stamp is
    not one. ``header_at`` is the header's line number (the core's messages then name
    the file's lines); ``raw`` the whole file, for the message naming a faulty line.
    """
    kinds = [("int" if integer and h == "t" else "float") if h in names else "skip" for h in header]
    layout = TextLayout(kinds, header, ",")
    try:
        # no more rows than bytes: the bound costs no scan of the rows
        return parse_text(body, layout, header_at + 1, len(body) + 1, True)
    except TextError as exc:
        if integer and "integer" in str(exc.args[0]):
            return None
        # name the line in the file (comments and blank lines counted) where it is a
        # field-count fault, else the core's message about the value
        all_lines = raw.decode("utf-8").splitlines()
        rows = [
            ln for ln in all_lines[header_at:] if ln.strip() and not ln.lstrip().startswith("#")
        ]
        _check_fields(path, all_lines, rows, len(header))
        where = f"{path}, line {exc.args[1]}" if exc.args[1] is not None else str(path)
        raise BadInputError(
            f"{where}: a value in columns {','.join(names)} is not a number ({exc.args[0]})"
        ) from None


def _plain_time(
    path: Path,
    all_lines: list[str],
    stamps: Any,
    integer: bool,
    time_unit: str | None,
    notes: list[str],
) -> FloatArray:
    """(K,) s since the first sample of the plain layout's time column (module docstring).

    ``stamps`` (K,) the column as parsed: int64 when ``integer``, else float64.
    """
    stated = _stated_time_unit(path, all_lines)
    unit = time_unit or stated
    if unit is None:
        unit, note = time_unit_not_given(stamps, integer=integer)
        notes.append(note)
    doubt = time_unit_doubt(stamps, unit, integer=integer, slow=time_unit is None)
    if doubt is not None:
        given = "--time-unit" if time_unit else "the # units: line" if stated else "judged"
        raise BadInputError(f"{path}: {doubt} ({given}); {_FIX}")
    # offsets from the first stamp in the integer type, then seconds (the project never
    # holds float64 ns)
    out: FloatArray = np.asarray((stamps - stamps[0]), dtype=np.float64) * TIME_UNITS[unit]
    return out


def _check_values(path: Path, accel: FloatArray, gyro: FloatArray | None) -> None:
    """Refuse a recording of one sample, or with values no sensor outputs (naming them)."""
    if len(accel) < 2:
        raise DataError(
            f"{path}: {len(accel)} data row: too few for a calibration or its "
            "validation (record rests and the motions between them)"
        )
    for name, x in (("accelerometer", accel), ("gyroscope", gyro)):
        if x is None:
            continue
        top = max(float(x.max(initial=0.0)), -float(x.min(initial=0.0)))
        if not math.isfinite(top):  # NaN or inf are refused later, naming the sample
            top = float(np.max(np.abs(x), initial=0.0, where=np.isfinite(x)))
        if top > LARGEST_VALUE:
            raise BadInputError(
                f"{path}: the {name} holds values up to {top:.3g}, beyond any sensor's "
                "output in any unit (their squares overflow): check the file"
            )


def _check_fields(path: Path, all_lines: list[str], body: list[str], n: int) -> None:
    """Refuse a data line with more or fewer fields than the header, naming it."""
    if set(map(str.count, body, itertools.repeat(","))) == {n - 1}:
        return  # every line (counted at C speed); else find the first that is not
    for number, ln in enumerate(all_lines, start=1):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        found = ln.count(",") + 1
        if found != n:
            raise BadInputError(
                f"{path}, line {number}: expected {n} fields (as in the header), found {found}"
                + (" (truncated?)" if found < n else "")
            )


def _without_notes(rec: FieldRecording, given: tuple[str, ...]) -> FieldRecording:
    """``rec`` without the other readers' notes on judging a unit the caller was given."""
    said = tuple(f"{q} unit not given" for q in given)
    if not said:
        return rec
    return replace(rec, notes=tuple(n for n in rec.notes if not n.startswith(said)))


def _unit_notes(
    lines: list[str], accel: FloatArray, gyro: FloatArray | None, given: tuple[str, ...] = ()
) -> list[str]:
    """The notes :func:`imukit.io.read` gives for the samples' units neither the
    ``# units:`` line states nor the caller was ``given`` (judged as that reader judges
    them; the samples stay raw, the calibration judges them again from its fit).
    """
    stated: set[str] = set(given)
    for ln in lines:
        m = _UNITS_LINE.match(ln)
        if m is not None:
            stated |= {name.lower() for name, _ in _UNIT_ITEM.findall(m.group(1))}
    notes: list[str] = []
    accel_unit = None
    if not stated & {"accel", "ax", "ay", "az"}:
        accel_unit, why = guess_accel_unit(accel)
        notes.append(unit_not_given("accel", why))
    if gyro is not None and not stated & {"gyro", "gx", "gy", "gz"}:
        notes.append(unit_not_given("gyro", guess_gyro_unit(gyro, accel_unit)[1]))
    return notes


def _stated_time_unit(path: Path, lines: list[str]) -> str | None:
    """The time unit a ``# units: t=ns, accel=g, ...`` comment line states, or None.

    The comment lines above the header are read (where imukit.io.read reads them).
    """
    for ln in lines:
        if ln.strip() and not ln.lstrip().startswith("#"):
            break  # the header
        m = _UNITS_LINE.match(ln)
        if m is None:
            continue
        for name, text in _UNIT_ITEM.findall(m.group(1)):
            if name.lower() in ("t", "time"):
                u = parse_unit(text, "t")
                if u is None or u.name not in TIME_UNITS:
                    raise BadInputError(
                        f"{path}: the # units: line gives the time unit {text!r}; "
                        f"use one of {', '.join(TIME_UNITS)}"
                    )
                return u.name
    return None


def _implausible(rec: Recording) -> str | None:
    """Why a Recording's time stamps (as read) cannot be seconds, or None."""
    if rec.t_ns is not None:
        return implausible_seconds(rec.t_ns.astype(np.float64) * 1e-9)
    return None if rec.t is None else implausible_seconds(rec.t)


BINARY_SUFFIXES = (".bag", ".db3", ".mcap", ".ulg")
"""Files that are no text (ROS bags, PX4 ULog): read by :func:`imukit.io.read` alone."""

TEXT_FORMATS = ("csv", "euroc", "imu_tk", "imucal")
"""Formats read through the CSV reader, which judges the time unit itself (the one
judgement, :func:`imukit.units.judgement.likely_time_unit`, or the declared unit checked)."""


def _read_other(
    path: Path, header: list[str] | None, rate: float | None, time_unit: str | None
) -> FieldRecording:
    """A recording of another layout or format (``header``: the text file's, None for
    a bag, a ULog or a folder) through :func:`imukit.io.read`.
    """
    from imukit.io.streaming import detect_format, read

    options: dict[str, Any] = {}
    if rate is not None:
        options["rate"] = rate
    if time_unit is not None:
        options["time_unit"] = time_unit
    try:
        fmt = detect_format(path)
        rec = read(path, fmt, **options)
    except (ValueError, TypeError) as exc:
        if header is None:
            where = "" if str(exc).startswith(str(path)) else f"{path}: "  # named once
            raise BadInputError(f"cannot read {where}{exc}") from None
        raise BadInputError(
            f"{path}: the header must be t,ax,ay,az,gx,gy,gz (got {','.join(header)}), "
            f"and no other reader understood it ({exc})"
        ) from None
    # The text formats' time unit was judged (or the declared one checked) as it was
    # read; the binary formats (bags, ULog) state theirs, so stamps that cannot be
    # seconds there are a broken file, not a unit to guess.
    why = None if rate is not None or fmt in TEXT_FORMATS else _implausible(rec)
    if why is not None:
        raise BadInputError(
            f"{path}: the {fmt} time stamps cannot be seconds ({why}): check the file"
        )
    if rec.accel is None or rec.accel.shape[1] != 3:
        raise BadInputError(f"{path}: no 3-axis accelerometer found")
    if rec.t_ns is not None:
        t = (rec.t_ns - rec.t_ns[0]).astype(np.float64) * 1e-9
    elif rec.t is not None:
        t = np.asarray(rec.t - rec.t[0], dtype=np.float64)
    elif rate is not None:
        t = np.arange(len(rec.accel)) / rate
    else:
        raise BadInputError(f"{path}: no time stamps; pass rate= (Hz)")
    gyro = rec.gyro if rec.gyro is not None and rec.gyro.shape[1] == 3 else None
    return FieldRecording(t, np.asarray(rec.accel, dtype=np.float64), gyro, tuple(rec.warnings))
