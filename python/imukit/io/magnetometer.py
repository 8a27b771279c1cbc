"""Magnetometer columns of a recording: ``mx,my,mz`` (or ``mag_x,mag_y,mag_z``) with time.

A recording may hold the magnetometer beside the IMU (``t,ax,...,gz,mx,my,mz``) or alone
(``t,mx,my,mz``, a stream at its own rate). The columns are read by :func:`imukit.io.read`
(as its other columns); their unit is the one given (``--mag-unit``), else the one a
``# units: mx=uT, ...`` line states, else judged from the samples' norm (the Earth's
field is 22 to 67 uT; a note says so). Units: ``T``, ``mT``, ``uT``, ``nT``, ``G``,
``mG`` (:data:`imukit.units.MAG_UNITS`) and ``counts``.

A PX4 ULog's ``sensor_mag`` topic (instance 0: ``x, y, z`` in gauss, ``timestamp_sample``
in us; ``vehicle_magnetometer`` when the log has no ``sensor_mag``) and a ROS bag's
``sensor_msgs/msg/MagneticField`` messages (``magnetic_field`` in tesla, the header's
stamp) are read too.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray
from imukit.errors import BadInputError
from imukit.units import MAG_UNITS, ZERO_CELSIUS, parse_unit

if TYPE_CHECKING:
    from collections.abc import Iterator

    from imukit.io.recording import Recording

NAMES: tuple[tuple[str, str, str], ...] = (
    ("mx", "my", "mz"),
    ("mag_x", "mag_y", "mag_z"),
    ("magx", "magy", "magz"),
    ("mag1x", "mag1y", "mag1z"),
)
"""Column names of the magnetometer's three axes, tried in this order (any case)."""

_ITEM = re.compile(r"([\w.\[\]]+)\s*=\s*([^\s,;]+)")
_HEADER_UNIT = re.compile(r"^(.*?)\s*[\[(]\s*([^\])]+?)\s*[\])]\s*$")
"""A header naming its unit: ``mag1x [T]``, ``mx (uT)``."""


def _split_header(name: str) -> tuple[str, str | None]:
    m = _HEADER_UNIT.match(name.strip())
    return (m.group(1).lower(), m.group(2)) if m else (name.strip().lower(), None)


@dataclass(frozen=True, eq=False)
class MagnetometerRecording:
    """``t`` (m,) s, ``mag`` (m, 3) in ``unit``, the reader's ``notes``."""

    t: FloatArray | None
    mag: FloatArray
    unit: str
    notes: tuple[str, ...] = ()


def has_magnetometer(columns: list[str]) -> bool:
    """True when ``columns`` hold a magnetometer's three axes."""
    low = {c.lower() for c in columns}
    return any(all(n in low for n in names) for names in NAMES)


def _header(path: str | Path) -> list[str]:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.strip() and not line.lstrip().startswith("#"):
                    return [c.strip().lower() for c in re.split(r"[,;\t ]+", line.strip())]
    except OSError:
        return []
    return []


def file_has_magnetometer(path: str | Path) -> bool:
    """True when the header of a delimited text file names magnetometer columns."""
    return has_magnetometer(_header(path))


def file_has_imu(path: str | Path) -> bool:
    """True when the header of a delimited text file has columns beyond time and the
    magnetometer's (an accelerometer or gyroscope for the IMU readers).
    """
    mag = {n for names in NAMES for n in names}
    return any(c not in mag and c not in ("t", "time", "timestamp") for c in _header(path))


def judge_unit(mag: FloatArray) -> str | None:
    """The unit in which the samples' median norm is an Earth field, or None."""
    ok = np.all(np.isfinite(mag), axis=1)
    if not ok.any():
        return None
    med = float(np.median(np.linalg.norm(mag[ok], axis=1)))
    for name, f in MAG_UNITS.items():
        if 15.0 <= med * f * 1e6 <= 150.0:
            return name
    return None


EARTH_NORM_UT = (20.0, 70.0)
"""The Earth's field magnitude at the surface spans about 22 to 67 uT."""

RAW_NORM_UT = (5.0, 2000.0)
"""Plausible raw norms, uT, hard iron included: outside, the unit is wrong."""


def _likely_unit(median_norm_si: float, stated: str) -> str | None:
    """The unit in which the raw norm would be an Earth field, if not the stated one."""
    scale = MAG_UNITS[stated]
    raw = median_norm_si / scale
    for name, f in MAG_UNITS.items():
        if EARTH_NORM_UT[0] * 0.5 <= raw * f * 1e6 <= EARTH_NORM_UT[1] * 2 and name != stated:
            return name
    return None


def check_raw_norm(z_si: FloatArray, unit: str) -> None:
    """Refuse raw samples whose median norm is no magnetometer's in ``unit``.

    ``z_si`` (n, 3) are the raw samples read in ``unit`` (a :data:`MAG_UNITS` name) and
    converted to tesla. Their median norm, hard iron included, must lie in
    :data:`RAW_NORM_UT`: outside, the unit is wrong (gauss read as uT gives a field of
    0.5 uT), and the message names the unit the samples look like. Samples without a
    finite row are not judged (their count is the caller's to say).

    Raises
    ------
    BadInputError
        The median norm is no Earth field's in ``unit``.
    """
    norms = np.linalg.norm(z_si[np.all(np.isfinite(z_si), axis=1)], axis=1)
    if norms.size == 0:
        return
    med = float(np.median(norms))
    if not RAW_NORM_UT[0] <= med * 1e6 <= RAW_NORM_UT[1]:
        guess = _likely_unit(med, unit)
        hint = f": the samples look like {guess}" if guess else ""
        raise BadInputError(
            f"the magnetometer's median norm is {med * 1e6:.4g} uT read as {unit}, not an Earth "
            f"field (22 to 67 uT){hint}; give the magnetometer unit "
            f"({', '.join(MAG_UNITS)} or counts) the samples are in"
        )


def read_magnetometer(
    path: str | Path, *, unit: str | None = None, time_unit: str | None = None
) -> MagnetometerRecording:
    """Read a recording's magnetometer columns.

    Parameters
    ----------
    path
        CSV (or any text layout :func:`imukit.io.read` reads) with ``mx,my,mz`` columns.
    unit
        The samples' unit; default: the file's ``# units:`` line, else judged.
    time_unit
        Unit of the ``t`` column (default: stated or judged, as for the IMU).

    Raises
    ------
    ValueError
        No magnetometer columns, an unknown unit, or no unit to be found.
    """
    from imukit.io import read

    suffix = Path(path).suffix.lower()
    if suffix == ".ulg":
        return _read_ulog(Path(path), unit)
    if suffix in (".bag", ".mcap", ".db3") or Path(path).is_dir():
        return _read_bag(Path(path), unit)
    rec = read(path, require_imu=False, time_unit=time_unit)
    found = columns_of(rec)
    if found is None:
        raise BadInputError(
            f"{path}: no magnetometer columns (mx,my,mz or mag_x,mag_y,mag_z); found "
            f"{', '.join(rec.source.get('columns', [])) or 'none'}"
        )
    mag = np.column_stack([np.asarray(rec.extra[k], dtype=np.float64) for k in found.keys])
    name, notes = decide_unit(mag, unit, found.stated, str(path))
    return MagnetometerRecording(rec.t, mag, name, notes)


@dataclass(frozen=True)
class MagnetometerColumns:
    """Where a recording's magnetometer is: the ``keys`` of its three axes in
    :attr:`~imukit.io.recording.Recording.extra` (as the file names them, e.g.
    ``mx [uT]``) and the unit the file ``stated`` (a ``# units:`` line or the header),
    or None.
    """

    keys: tuple[str, str, str]
    stated: str | None


def columns_of(rec: Recording) -> MagnetometerColumns | None:
    """The magnetometer columns among a recording's extra columns, or None."""
    by_name: dict[str, str] = {}
    header_units: dict[str, str | None] = {}
    for key in rec.extra:
        column, hu = _split_header(key)
        by_name[column] = key
        header_units[column] = hu
    found = next((names for names in NAMES if all(n in by_name for n in names)), None)
    if found is None:
        return None
    stated: str | None = None
    line = rec.source.get("metadata", {}).get("units")
    if isinstance(line, str):
        items = {k.lower(): v for k, v in _ITEM.findall(line)}
        stated = items.get(found[0])
    keys = (by_name[found[0]], by_name[found[1]], by_name[found[2]])
    return MagnetometerColumns(keys, stated or header_units.get(found[0]))


def decide_unit(
    mag: FloatArray, given: str | None, stated: str | None, where: str
) -> tuple[str, tuple[str, ...]]:
    """The samples' unit (a :data:`~imukit.units.MAG_UNITS` name or ``counts``) and the
    notes saying how it was decided: ``given`` (``--mag-unit``), else ``stated`` by the
    file, else judged from the median norm (an Earth field).

    Raises
    ------
    BadInputError
        An unknown unit, or none stated and no unit in which the norm is an Earth field.
    """
    notes: list[str] = []
    name = given or stated
    if name is None:
        name = judge_unit(mag)
        if name is None:
            raise BadInputError(
                f"{where}: the magnetometer's unit is not stated and its norm is no Earth field "
                "in any unit: give the magnetometer unit (T, mT, uT, nT, G, mG or counts)"
            )
        notes.append(f"magnetometer unit not stated: {name}, judged from the field's norm")
    u = parse_unit(name, "mag")
    if u is None:
        raise BadInputError(
            f"unknown magnetometer unit {name!r}: use one of {', '.join(MAG_UNITS)}, G, mG "
            "or counts"
        )
    return (u.name if u.scale is not None else "counts"), tuple(notes)


ULOG_TOPICS: tuple[tuple[str, tuple[str, str, str]], ...] = (
    ("sensor_mag", ("x", "y", "z")),
    ("vehicle_magnetometer", ("magnetometer_ga[0]", "magnetometer_ga[1]", "magnetometer_ga[2]")),
)
"""A ULog's magnetometer topics, tried in this order, with their field names (gauss)."""


@dataclass(frozen=True, eq=False)
class UlogMagnetometer:
    """A ULog's magnetometer stream at its own rate: ``t_ns`` (m,) int64 ns on the log's
    clock (the one ``sensor_combined``'s stamps are on), ``mag`` (m, 3) in gauss,
    ``temperature`` (m,) K or None (no finite reading), the ``topic`` and ``instance``
    read, and ``notes`` saying which and why.
    """

    t_ns: npt.NDArray[np.int64]
    mag: FloatArray
    temperature: FloatArray | None
    topic: str
    instance: int
    notes: tuple[str, ...]


def ulog_magnetometer(path: Path) -> UlogMagnetometer | None:
    """The magnetometer of a PX4 ULog: ``sensor_mag`` (instance 0, ``timestamp_sample``),
    else ``vehicle_magnetometer`` (``magnetometer_ga``: PX4's own calibration applied, so
    a calibration of it is a residual correction on top of PX4's); None when the log has
    neither topic.

    Raises
    ------
    ReadError
        pyulog is missing, the file is no readable ULog, or the topic's stamps run
        backwards.
    """
    from imukit.io.ulog_file import open_ulog, stamps_ns

    log = open_ulog(path, [name for name, _ in ULOG_TOPICS])
    for topic, fields in ULOG_TOPICS:
        found = sorted((d for d in log.data_list if d.name == topic), key=lambda d: d.multi_id)
        if not found or not all(f in found[0].data for f in fields):
            continue
        t_ns = stamps_ns(path, found[0])  # refused when they run backwards
        d = found[0].data
        mag = np.column_stack([np.asarray(d[f], dtype=np.float64) for f in fields])
        notes = [
            f"{topic} instance {found[0].multi_id}"
            + (f" of {len(found)}" if len(found) > 1 else "")
        ]
        if topic != "sensor_mag":
            notes.append(
                f"the log has no sensor_mag topic: read {topic}, the field after PX4's own "
                "calibration (a calibration of it is a correction on top of PX4's)"
            )
        temp = None
        if "temperature" in d:
            c = np.asarray(d["temperature"], dtype=np.float64)
            if np.all(np.isfinite(c)):
                temp = c + ZERO_CELSIUS  # PX4 logs deg C
        return UlogMagnetometer(t_ns, mag, temp, topic, int(found[0].multi_id), tuple(notes))
    return None


def no_ulog_magnetometer(path: Path) -> str:
    """The sentence for a ULog without a magnetometer topic."""
    names = " or ".join(name for name, _ in ULOG_TOPICS)
    return f"{path}: the ULog has no magnetometer ({names} topic)"


def _read_ulog(path: Path, unit: str | None) -> MagnetometerRecording:
    found = ulog_magnetometer(path)
    if found is None:
        raise BadInputError(no_ulog_magnetometer(path))
    t = (found.t_ns - found.t_ns[:1].sum()) * 1e-9
    return MagnetometerRecording(t, found.mag, unit or "Gauss", found.notes)


def ulog_chunks(found: UlogMagnetometer, path: Path, chunk_rows: int) -> Iterator[Recording]:
    """A ULog's magnetometer stream as recordings of ``chunk_rows`` samples (the notes
    of ``found`` are the caller's to say): ``t`` s and ``t_ns`` on the log's clock, the
    columns ``mx,my,mz`` in gauss (said in ``source["metadata"]["units"]``, as a CSV's
    ``# units:`` line says it), the temperature in K where the topic has finite
    readings. What :func:`imukit.calibration.stream.apply_chunks` takes, as a
    magnetometer-only CSV.
    """
    from imukit.io.recording import Recording

    source = {
        "path": str(path),
        "format": "ulog",
        "topic": found.topic,
        "multi_id": found.instance,
        "metadata": {"units": "mx=Gauss, my=Gauss, mz=Gauss"},
    }
    units = {"t": "s"} if found.temperature is None else {"t": "s", "temperature": "K"}
    n = len(found.t_ns)
    for start in range(0, n, chunk_rows):
        sl = slice(start, min(n, start + chunk_rows))
        yield Recording(
            t=found.t_ns[sl].astype(np.float64) * 1e-9,
            t_ns=found.t_ns[sl],
            temperature=None if found.temperature is None else found.temperature[sl],
            units=units,
            source=source,
            extra={a: found.mag[sl, i] for i, a in enumerate(("mx", "my", "mz"))},
        )


def _read_bag(path: Path, unit: str | None) -> MagnetometerRecording:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise BadInputError(
            "reading ROS bags needs the rosbags package: pip install 'imukit[ros]'"
        ) from None
    t: list[int] = []
    rows: list[tuple[float, float, float]] = []
    try:
        with AnyReader([path]) as reader:
            conns = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/MagneticField"]
            if not conns:
                raise BadInputError(f"{path}: no sensor_msgs/msg/MagneticField topic in the bag")
            conns = [c for c in conns if c.topic == conns[0].topic]
            for conn, _, raw in reader.messages(connections=conns):
                msg: Any = reader.deserialize(raw, conn.msgtype)
                t.append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))
                f = msg.magnetic_field
                rows.append((float(f.x), float(f.y), float(f.z)))
    except ValueError:
        raise
    except Exception as exc:  # rosbags' own errors on corrupt bags
        raise BadInputError(f"{path}: not a readable ROS bag ({exc})") from None
    ns = np.asarray(t, dtype=np.int64)
    return MagnetometerRecording((ns - ns[0]) * 1e-9, np.array(rows), unit or "T", ())
