"""Chunked reading of delimited text into :class:`~imukit.io.recording.Recording` s."""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray
from imukit._core import TextError, TextLayout, TextRows, parse_text
from imukit.errors import BadInputError
from imukit.io.csv.sniff import Column, CsvLayout, quantity_of, sniff, squash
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
from imukit.units.judgement import (
    LARGEST_VALUE,
    temperature_unit_not_given,
    time_unit_doubt,
    time_unit_not_given,
    unit_not_given,
)

DEFAULT_CHUNK_ROWS = 200_000
"""Rows per chunk: about 30 MB of float64 for 7 columns plus the text it came from."""

Progress = Callable[[int, int], None]
"""Called with (bytes done, bytes total) after each chunk."""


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


def _ordered(path: Path, cols: list[Column], role: str) -> list[int]:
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


def _single(path: Path, cols: list[Column], role: str) -> int | None:
    ks = [k for k, c in enumerate(cols) if c.role == role]
    if len(ks) > 1:
        raise ReadError(path, f"more than one {role} column: {[cols[k].name for k in ks]}")
    return ks[0] if ks else None


def _group_unit(path: Path, cols: list[Column], ks: list[int], quantity: str) -> Unit | None:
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
    by_name = {squash(c.name): c for c in layout.columns}
    for m in re.finditer(r"([\w.\[\]]+)\s*=\s*([^\s,;]+)", units):
        c = by_name.get(squash(m.group(1)))
        if c is None or c.unit_text is not None:
            continue
        c.unit_text = m.group(2)
        c.unit = parse_unit(c.unit_text, quantity_of(c.role))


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
            "gx, gy, gz; acc_x, gyr_x ...) or give columns=",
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


def _int_time_col(layout: CsvLayout) -> int | None:
    if not layout.int_time:
        return None
    return next(k for k, c in enumerate(layout.columns) if c.role == "t")


@dataclass
class _Rows:
    """The rows of one chunk as the core parsed them."""

    floats: FloatArray
    ints: npt.NDArray[np.int64]
    texts: list[list[str]]
    end: int  # byte offset just after the chunk


def _merge(pieces: list[TextRows], end: int) -> _Rows:
    if len(pieces) == 1:
        c = pieces[0]
        return _Rows(c.floats, c.ints, c.texts, end)
    texts = [
        list(itertools.chain.from_iterable(c.texts[k] for c in pieces))
        for k in range(len(pieces[0].texts))
    ]
    return _Rows(
        np.concatenate([c.floats for c in pieces]),
        np.concatenate([c.ints for c in pieces]),
        texts,
        end,
    )


_ROW_BYTES_GUESS = 64
"""Bytes per row assumed for the first read, until the first parse measures them."""


def _text_chunks(
    f: IO[bytes], path: Path, layout: TextLayout, chunk_rows: int, line: int, offset: int
) -> Iterator[_Rows]:
    """Chunks of ``chunk_rows`` rows (the last one shorter) parsed by the core.

    Python reads the bytes, into one buffer reused from chunk to chunk, enough for
    a whole chunk of lines (so that one parse gives it); the core splits and parses
    whole lines and says how many bytes it consumed, so that a block may end
    mid-line: the partial line waits for the next block. Lines are numbered from
    ``line`` (the first data line), byte offsets from ``offset`` (where ``f`` stands).
    """
    buf = np.empty(0, dtype=np.uint8)
    lo = hi = 0  # buf[lo:hi]: read, not parsed yet
    at_end = False
    per_line = float(_ROW_BYTES_GUESS)  # bytes per line, measured by the first parse
    measured = False
    short = False  # the last parse stopped short of its rows: read before the next
    pieces: list[TextRows] = []
    got = 0
    while True:
        want = chunk_rows - got
        have = hi - lo
        need = int(1.05 * want * per_line) + 4096
        if not at_end and (short or have < need):
            # after a short parse at least the partial line again: a line longer
            # than the block (or garbage without line breaks) doubles the read
            size = max(need - have, have + (1 << 16) if short else 1 << 16)
            if buf.size < have + size:
                bigger = np.empty(have + size + (have + size) // 4, dtype=np.uint8)
                bigger[:have] = buf[lo:hi]
                buf = bigger
            elif lo:
                buf[:have] = buf[lo:hi]
            lo, hi = 0, have
            n = f.readinto(buf[hi : hi + size].data)  # type: ignore[attr-defined]
            hi += n or 0
            at_end = not n
        try:
            c = parse_text(buf[lo:hi], layout, line, want, at_end)
        except TextError as exc:
            message, at_line, at_byte = exc.args
            raise ReadError(
                path, message, line=at_line, offset=None if at_byte is None else offset + at_byte
            ) from None
        if c.lines and c.consumed and not measured:
            per_line, measured = c.consumed / c.lines, True
        line += c.lines
        offset += c.consumed
        lo += c.consumed
        short = c.rows < want  # then every whole line of the buffer is consumed
        if c.rows:
            pieces.append(c)
            got += c.rows
        if got == chunk_rows:
            yield _merge(pieces, offset)
            pieces, got = [], 0
        elif at_end:
            if pieces:
                yield _merge(pieces, offset)
            return


_AHEAD_BYTES = 1 << 22
"""Files at least this large are read and parsed a chunk ahead, on a worker thread."""


def _ahead(chunks: Iterator[_Rows]) -> Iterator[_Rows]:
    """``chunks``, each read and parsed on a worker thread while the caller works on the
    one before (the read and the core's parse release the GIL): on two cores the
    parse leaves the caller's path. One chunk ahead bounds the memory.
    """
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="csv-read")
    pending: Future[_Rows | None] = pool.submit(next, chunks, None)
    try:
        while (rows := pending.result()) is not None:
            pending = pool.submit(next, chunks, None)
            yield rows
    finally:
        # stopped early, failed or interrupted: the chunk in flight is finished (and
        # its error dropped) before the file closes
        pending.cancel()
        with contextlib.suppress(Exception):
            pending.result()
        pool.shutdown(wait=True)
        close = getattr(chunks, "close", None)
        if close is not None:
            close()


def _time_unit(
    path: Path, plan: _Plan, layout: CsvLayout, t_raw: npt.NDArray[Any]
) -> tuple[Unit, str | None]:
    """The time column's unit: the declared one (refused when the stamps contradict it),
    else the one judgement of :func:`imukit.units.judgement.likely_time_unit`.

    Float nanoseconds (1.7e18) read as seconds would make every rate, integral and
    noise density wrong by 1e9, so the judgement looks at the stamps, not at the type.
    """
    unit = plan.units.get("t")
    if unit is not None:
        if unit.name in ("s", "ms", "us", "ns"):
            doubt = time_unit_doubt(t_raw, unit.name, integer=layout.int_time, slow=False)
            if doubt is not None:
                raise ReadError(
                    path,
                    f"{doubt}; give the right unit with time_unit= "
                    "(or correct the file's # units: line)",
                )
        return unit, None
    name, note = time_unit_not_given(t_raw, integer=layout.int_time)
    u = parse_unit(name, "t")
    assert u is not None
    return u, note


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
        raise BadInputError(f"chunk_rows must be >= 1; got {chunk_rows}")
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
                "are with kind='accelerometer' or kind='gyroscope'",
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
    kinds = [
        "skip"
        if c.role == "skip"
        else "text"
        if k in layout.string_columns
        else "int"
        if k == int_t
        else "float"
        for k, c in enumerate(layout.columns)
    ]
    try:
        text_layout = TextLayout(kinds, [c.name for c in layout.columns], layout.delimiter)
    except ValueError as exc:
        raise ReadError(p, str(exc)) from None
    carry = _Carry()
    start = layout.data_offset
    with open(p, "rb") as f:
        if start == 0 and f.read(3) == b"\xef\xbb\xbf":
            start = 3  # a byte order mark before a first data row (no header)
        f.seek(start)
        text_pos = {k: j for j, k in enumerate(sorted(layout.string_columns))}
        chunks = _text_chunks(f, p, text_layout, chunk_rows, layout.data_line, start)
        for rows in _ahead(chunks) if total - start >= _AHEAD_BYTES else chunks:
            strs = {k: np.array(rows.texts[j]) for k, j in text_pos.items()}
            t_int = rows.ints[:, 0] if int_t is not None else None
            rec = _chunk(
                p,
                layout,
                plan,
                rows.floats,
                pos,
                t_int,
                strs,
                units_final,
                warnings,
                source,
                out_field,
                rate,
                carry,
            )
            carry.sample_base += len(rec)
            if progress is not None:
                progress(rows.end, total)
            yield rec
    if carry.sample_base == 0:
        raise ReadError(p, "holds a header but no data rows", line=layout.data_line)


@dataclass
class _Carry:
    """What one chunk passes to the next: samples so far, the last finite time (s)."""

    sample_base: int = 0
    last_t: float | None = None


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
    carry: _Carry,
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
    for name, x in (("accelerometer", accel), ("gyroscope", gyro)):
        # checked on every chunk: values whose squares overflow would pass the unit
        # judgement (its norm is inf) and come out as 1e300-scale "compensated" data
        if x is None or x.size == 0:
            continue
        # the extremes first (two passes, no temporary arrays); only when they are not
        # finite (nan, inf) the largest finite magnitude, which needs the masks
        top = max(-float(np.min(x)), float(np.max(x)))
        if not math.isfinite(top):
            top = float(np.max(np.abs(x), initial=0.0, where=np.isfinite(x)))
        if top > LARGEST_VALUE:
            raise ReadError(
                p,
                f"the {name} holds values up to {top:.3g}, beyond any sensor's output in "
                "any unit (their squares overflow): check the file",
            )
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
                warnings.append(unit_not_given(q, why))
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
                name, note = temperature_unit_not_given(vals[:, pos[plan.temperature]])
                u = parse_unit(name, "temperature")
                assert u is not None
                warnings.append(note)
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
            if first:
                source.setdefault("units_in_file", {})["t"] = tu.name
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
            t = (carry.sample_base + np.arange(vals.shape[0])) / rate
        units["t"] = "s"
        source["time_from"] = f"sample number / rate ({rate} Hz)"
    if t is not None:
        # time that runs backwards is a corrupt or unsorted file, never a recording: every
        # rate, integral and rest found from it would be wrong
        # (across chunks too: the last time of the previous chunk comes first)
        finite = np.flatnonzero(np.isfinite(t))
        seq = t[finite]
        if carry.last_t is not None and finite.size:
            seq = np.concatenate([[carry.last_t], seq])
        back = np.flatnonzero(np.diff(seq) < 0)
        if back.size:
            b = back[0]
            before = float(seq[b])
            # seq[b + 1] is the later sample: finite[b + 1], or finite[b] after the carry
            j = finite[b] if carry.last_t is not None else finite[b + 1]
            raise ReadError(
                p,
                f"time runs backwards at sample {carry.sample_base + j + 1} "
                f"(t = {before:.9g} s, then {float(t[j]):.9g} s): the time column is "
                "corrupt or the rows are not in time order; sort or repair the file",
            )
        if finite.size:
            carry.last_t = float(t[finite[-1]])
    temperature = None
    if plan.temperature is not None:
        t_unit = units_final["temperature"]
        temperature = t_unit.to_si(vals[:, pos[plan.temperature]])
        units["temperature"] = COUNTS if t_unit.scale is None else "K"  # counts stay counts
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
