"""Text lines of samples (CSV or whitespace), as microcontrollers print them.

The columns are named by a header line or by ``--columns``: ``t``, ``ax``, ``ay``,
``az``, ``gx``, ``gy``, ``gz`` and optionally ``temperature`` (``temp``), each
with an optional unit after a colon (``t:ms,ax:g,...,gz:deg/s,temperature:degC``);
``_`` skips a column. A ``# units:`` comment line (the one imukit's files carry:
``# units: t=s, accel=m/s^2, gyro=rad/s, temperature=K``) states units as well.
Values without a stated unit are SI (s, m/s^2, rad/s, K). Without a ``t``
column the time of arrival is used.

The rows themselves are parsed by the core (:func:`imukit._core.parse_text`);
this module finds the layout, skips the lines that do not parse (counting them:
garbage at a wrong baud rate) and converts to SI.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass

import numpy as np

from imukit._core import TextError, TextLayout, parse_text
from imukit.errors import BadInputError
from imukit.io.field import TEMPERATURE_NAMES
from imukit.live.samples import ArrivalClock, Block
from imukit.units import Unit, parse_unit, si

AXES = ("ax", "ay", "az", "gx", "gy", "gz")
_ALIASES = {
    "time": "t",
    "timestamp": "t",
    "t": "t",
    **{n: "temperature" for n in TEMPERATURE_NAMES},  # the CSV reader's names (temp_c, ...)
    "_": "_",
    "skip": "_",
    **{a: a for a in AXES},
}
_UNITS_LINE = re.compile(r"^\s*#\s*units\s*:(.*)$", re.IGNORECASE)
_UNIT_ITEM = re.compile(r"([\w.\[\]]+)\s*=\s*([^\s,;]+)")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
MAX_LINE = 4096
"""Bytes without a newline after which the buffer is dropped as garbage."""


def quantity(name: str) -> str:
    """The quantity (``t``, ``accel``, ``gyro``, ``temperature``) of a column name."""
    if name in ("t", "temperature"):
        return name
    return "accel" if name.startswith("a") else "gyro"


@dataclass(frozen=True)
class Columns:
    """The layout of the lines: one name per field (``_`` skipped) and the units.

    Attributes
    ----------
    names
        Canonical name of each field: ``t``, ``ax`` .. ``gz``, ``temperature`` or ``_``.
    units
        Unit of each named column (SI when none was stated).
    """

    names: tuple[str, ...]
    units: dict[str, Unit]

    @classmethod
    def parse(cls, text: str, stated: dict[str, str] | None = None) -> Columns:
        """Columns from ``--columns`` or a header line (comma or whitespace separated).

        Raises
        ------
        ValueError
            Unknown names, a missing axis, a unit that does not fit its quantity.
        """
        items = [s for s in re.split(r"[,\s;]+", text.strip()) if s]
        names: list[str] = []
        units: dict[str, Unit] = {}
        for item in items:
            name, _, unit = item.partition(":")
            m = re.match(r"^(.*?)\s*\[(.+)\]$", name)  # ax[g]
            if m:
                name, unit = m.group(1), m.group(2)
            canon = _ALIASES.get(name.strip().lower())
            if canon is None:
                raise BadInputError(
                    f"column {name!r} unknown: name them t, ax, ay, az, gx, gy, gz, temperature "
                    "(_ to skip one), each with an optional unit (ax:g, gx:deg/s, t:ms)"
                )
            if canon != "_" and canon in names:
                raise BadInputError(f"column {canon!r} appears twice")
            names.append(canon)
            if canon != "_" and unit:
                units[canon] = _unit(canon, unit)
        missing = [a for a in AXES if a not in names]
        if missing:
            raise BadInputError(
                f"columns {', '.join(missing)} missing among {', '.join(names)}: the lines need "
                "ax, ay, az, gx, gy, gz (give --columns, e.g. t,ax,ay,az,gx,gy,gz)"
            )
        for stated_name, unit_text in (stated or {}).items():
            # a column's own name (temp_c=degC) or a quantity's (accel=g, temperature=K)
            name = _ALIASES.get(stated_name, stated_name)
            targets = [name] if name in names else [n for n in names if quantity(n) == name]
            for target in targets:
                units.setdefault(target, _unit(target, unit_text))
        for n in names:
            if n != "_":
                units.setdefault(n, si(quantity(n)))
        return cls(tuple(names), units)

    def layout(self, delimiter: str | None) -> TextLayout:
        """The core's layout of these columns."""
        kinds = ["skip" if n == "_" else "float" for n in self.names]
        return TextLayout(kinds, [f"{n}{i}" for i, n in enumerate(self.names)], delimiter)


def _unit(name: str, text: str) -> Unit:
    q = quantity(name)
    unit = parse_unit(text, q)
    if unit is None or unit.scale is None:
        raise BadInputError(
            f"column {name}: unit {text!r} is not a {q} unit imukit converts to SI "
            "(accel m/s^2, g, mg; gyro rad/s, deg/s, mrad/s; t s, ms, us, ns; "
            "temperature K, degC)"
        )
    return unit


def stated_units(line: str) -> dict[str, str] | None:
    """The items of a ``# units: t=s, accel=g`` comment line, or None for another line."""
    m = _UNITS_LINE.match(line)
    if m is None:
        return None
    return {k.lower(): v for k, v in _UNIT_ITEM.findall(m.group(1))}


def _is_numeric_row(line: str) -> bool:
    fields = [f for f in re.split(r"[,\s;]+", line.strip()) if f]
    return bool(fields) and all(_NUMBER.match(f) for f in fields)


class TextDecoder:
    """Bytes in, :class:`Block` out: lines parsed, bad ones skipped and counted.

    Parameters
    ----------
    columns
        The ``--columns`` text, or None to take the layout from the first header line.

    Raises
    ------
    ValueError
        ``columns`` does not name the columns (:meth:`Columns.parse`).
    """

    def __init__(self, columns: str | None = None) -> None:
        self._spec = columns
        self.columns = None if columns is None else Columns.parse(columns)
        self._given = columns is not None
        self._stated: dict[str, str] = {}
        self._header_error: str | None = None  # why a header-like line was not one
        self._layout: TextLayout | None = None
        self._delimiter: str | None = None
        self._buffer = b""
        self._line = 1
        self.rows = 0
        """Rows decoded so far."""
        self.bad_lines = 0
        """Lines that did not parse (garbage, truncated lines, wrong field counts)."""
        self.garbage_bytes = 0
        """Bytes dropped as overlong lines."""
        self.header: str | None = None
        """The header line the columns came from, if any."""
        self._clock = ArrivalClock()

    def feed(self, data: bytes, arrival: float | None = None, at_end: bool = False) -> Block | None:
        """Decode the complete lines of ``data`` (a partial last line waits for more)."""
        arrival = time.monotonic() if arrival is None else arrival
        buf = self._buffer + data
        buf = self._take_preamble(buf)
        if self._layout is None:
            self._buffer = self._trim(buf)
            return None
        out: list[np.ndarray] = []
        while buf:
            try:
                rows = parse_text(buf, self._layout, self._line, len(buf) + 1, at_end)
            except TextError as exc:
                bad = int(exc.args[1]) if len(exc.args) > 1 and exc.args[1] else self._line
                good = max(bad - self._line, 0)
                rows = parse_text(buf, self._layout, self._line, good, False)
                if rows.rows:
                    out.append(np.array(rows.floats, dtype=np.float64))
                buf = buf[rows.consumed :]
                end = buf.find(b"\n")
                if end < 0:
                    if at_end:
                        self.bad_lines += 1
                        buf = b""
                    break
                line = buf[:end].decode("utf-8", "replace")
                if not self._given and not _is_numeric_row(line) and self._header_again(line):
                    pass  # a repeated header (a board that restarted): not garbage
                else:
                    self.bad_lines += 1
                self._line = bad + 1
                buf = buf[end + 1 :]
                continue
            if rows.rows:
                out.append(np.array(rows.floats, dtype=np.float64))
            self._line += rows.lines
            buf = buf[rows.consumed :]
            break
        self._buffer = self._trim(buf)
        if not out:
            return None
        values = np.concatenate(out) if len(out) > 1 else out[0]
        self.rows += values.shape[0]
        return self._block(values, arrival)

    def _header_again(self, line: str) -> bool:
        try:
            return Columns.parse(line).names == (self.columns.names if self.columns else None)
        except ValueError:
            return False

    def _trim(self, buf: bytes) -> bytes:
        if len(buf) > MAX_LINE and b"\n" not in buf:
            self.garbage_bytes += len(buf)
            self.bad_lines += 1
            return b""
        return buf

    def _take_preamble(self, buf: bytes) -> bytes:
        """Before the layout is known: read comment lines and the header line."""
        while self._layout is None:
            end = buf.find(b"\n")
            if end < 0:
                return buf
            line = buf[:end].decode("utf-8", "replace").strip()
            units = stated_units(line)
            if units is not None:
                self._stated.update(units)
            elif line and not line.startswith("#"):
                if _is_numeric_row(line):
                    if self._spec is None:
                        if self._header_error is not None:
                            raise BadInputError(
                                f"{self._header_error}; or give --columns "
                                "(e.g. t,ax,ay,az,gx,gy,gz)"
                            )
                        raise BadInputError(
                            f"the first line {line[:60]!r} is numbers, not a header naming the "
                            "columns: give --columns (e.g. t,ax,ay,az,gx,gy,gz)"
                        )
                    if self._stated:
                        self.columns = Columns.parse(self._spec, self._stated)
                    self._start(line)
                    return buf  # the line is a sample: leave it to the parser
                try:
                    cols = Columns.parse(line, self._stated)
                except ValueError as exc:
                    if self.columns is None:
                        self._header_error = f"the header line {line[:60]!r}: {exc}"
                        self.bad_lines += 1
                        buf = buf[end + 1 :]
                        self._line += 1
                        continue
                    cols = self.columns
                if self.columns is None:
                    self.columns = cols
                    self.header = line
                elif self._stated and self._spec is not None:
                    self.columns = Columns.parse(self._spec, self._stated)
                self._line += 1
                self._start(line)
                return buf[end + 1 :]
            self._line += 1
            buf = buf[end + 1 :]
        return buf

    def _start(self, line: str) -> None:
        assert self.columns is not None
        self._delimiter = "," if "," in line else ";" if ";" in line else None
        self._layout = self.columns.layout(self._delimiter)

    def _block(self, values: np.ndarray, arrival: float) -> Block:
        assert self.columns is not None
        named = [n for n in self.columns.names if n != "_"]
        col = {n: values[:, i] for i, n in enumerate(named)}
        units = self.columns.units

        def conv(name: str) -> np.ndarray:
            return np.ascontiguousarray(units[name].to_si(col[name]), dtype=np.float64)

        n = values.shape[0]
        t = conv("t") if "t" in col else self._clock.stamps(n)
        accel = np.column_stack([conv(a) for a in AXES[:3]])
        gyro = np.column_stack([conv(a) for a in AXES[3:]])
        temp = conv("temperature") if "temperature" in col else None
        return Block(t, accel, gyro, temp, arrival)


__all__ = ["AXES", "Columns", "TextDecoder", "quantity", "stated_units"]
