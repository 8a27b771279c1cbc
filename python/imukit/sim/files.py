"""Simulation files: the samples as CSV and the truth as JSON, written atomically.

CSV layout (one documented form that plain readers handle)::

    # units: t=s, ax=m/s^2, ay=m/s^2, az=m/s^2, gx=rad/s, gy=rad/s, gz=rad/s
    t,ax,ay,az,gx,gy,gz
    0.0,0.0123,...

Line 1 is a comment stating each column's unit (``counts`` for raw outputs);
line 2 is the header; then one row per sample, numbers in Python's shortest
round-trip form (so reading gives back the exact float64). Readers:
``pandas.read_csv(path, comment="#")``, ``numpy.loadtxt(path, delimiter=",",
skiprows=2)``, or :func:`read_csv` here, which also checks the units.

The truth JSON (:func:`write_truth`) holds ``"format": "imukit-sim-truth"``,
``"version": 1``, the scenario, seed, sample rate, site, every truth parameter
with its unit and the known orientations / rates with sample index ranges into
the CSV rows.

Both are written to a temporary file in the target directory and moved into
place with :func:`os.replace`, so a failure never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.sim.scenarios import Simulation
from imukit.sim.truth import TRUTH_FORMAT, TRUTH_VERSION, ImuTruth

CSV_COLUMNS = ("t", "ax", "ay", "az", "gx", "gy", "gz")
UNITS_PREFIX = "# units:"
KNOWN_UNITS = {"t": ("s",), "accel": ("m/s^2", "counts"), "gyro": ("rad/s", "counts")}


def _atomic_write(path: str | os.PathLike[str], write: Callable[[IO[str]], None]) -> Path:
    target = Path(path)
    # a fresh name beside the target (same file system, so os.replace is atomic),
    # opened with mode 0o666 so the umask applies as for any other new file
    tmp = target.parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            write(f)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def _units_line(accel_unit: str, gyro_unit: str) -> str:
    cols = [("t", "s")] + [(c, accel_unit) for c in CSV_COLUMNS[1:4]]
    cols += [(c, gyro_unit) for c in CSV_COLUMNS[4:]]
    return UNITS_PREFIX + " " + ", ".join(f"{c}={u}" for c, u in cols)


def _csv_writer(sim: Simulation) -> Callable[[IO[str]], None]:
    if sim.accel.shape[1] != 3 or sim.gyro.shape[1] != 3:
        raise ValueError(
            "the CSV t,ax,ay,az,gx,gy,gz holds 3 accelerometers and 3 gyroscopes; this "
            f"simulation has {sim.accel.shape[1]} and {sim.gyro.shape[1]} (write the arrays "
            "yourself for redundant clusters)"
        )
    data = np.column_stack([sim.t, sim.accel, sim.gyro])
    header = _units_line(sim.truth.accelerometer.unit, sim.truth.gyroscope.unit)

    def write(f: IO[str]) -> None:
        f.write(header + "\n" + ",".join(CSV_COLUMNS) + "\n")
        # repr is the shortest string that reads back as the same float64
        f.writelines(",".join(map(repr, row)) + "\n" for row in data.tolist())

    return write


def _truth_writer(sim: Simulation) -> Callable[[IO[str]], None]:
    text = json.dumps(sim.truth_dict(), indent=2, allow_nan=False)

    def write(f: IO[str]) -> None:
        f.write(text + "\n")

    return write


def write_csv(path: str | os.PathLike[str], sim: Simulation) -> Path:
    """Write the samples of ``sim`` as CSV ``t,ax,ay,az,gx,gy,gz`` (module docstring)."""
    return _atomic_write(path, _csv_writer(sim))


def write_truth(path: str | os.PathLike[str], sim: Simulation) -> Path:
    """Write the truth JSON of ``sim`` (format ``imukit-sim-truth``, version 1)."""
    return _atomic_write(path, _truth_writer(sim))


def write_outputs(
    csv_path: str | os.PathLike[str], truth_path: str | os.PathLike[str], sim: Simulation
) -> tuple[Path, Path]:
    """Write CSV and truth JSON; both are fully prepared before either file is
    replaced, so a bad simulation leaves neither behind."""
    csv_w, truth_w = _csv_writer(sim), _truth_writer(sim)
    return _atomic_write(csv_path, csv_w), _atomic_write(truth_path, truth_w)


@dataclass(frozen=True, eq=False)
class CsvRecording:
    """Samples read from a simulation CSV: ``t`` (K,) s, ``accel`` and ``gyro``
    (K, 3) in the units ``accel_unit``, ``gyro_unit`` the file states."""

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray
    accel_unit: str
    gyro_unit: str


def _parse_units(line: str, path: str) -> dict[str, str]:
    if not line.startswith(UNITS_PREFIX):
        raise ValueError(
            f"{path}: line 1 must be the units comment '{UNITS_PREFIX} t=s, ax=..., ...'; "
            f"got {line[:60]!r}"
        )
    units: dict[str, str] = {}
    for item in line[len(UNITS_PREFIX) :].split(","):
        name, sep, unit = item.strip().partition("=")
        if not sep:
            raise ValueError(f"{path}: malformed units item {item.strip()!r} (want column=unit)")
        units[name.strip()] = unit.strip()
    if set(units) != set(CSV_COLUMNS):
        raise ValueError(f"{path}: the units line must name {', '.join(CSV_COLUMNS)}")
    return units


def read_csv(path: str | os.PathLike[str]) -> CsvRecording:
    """Read a simulation CSV, checking its units line and header.

    Raises ValueError (naming the file and what is wrong) for a missing or
    unknown unit, a different header, or non-numeric rows.
    """
    p = str(path)
    with open(path, encoding="utf-8") as f:
        units = _parse_units(f.readline().rstrip("\n"), p)
        header = f.readline().strip()
        if header != ",".join(CSV_COLUMNS):
            raise ValueError(f"{p}: line 2 must be the header {','.join(CSV_COLUMNS)}; got {header!r}")
        try:
            data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
        except ValueError as exc:
            raise ValueError(f"{p}: the rows must be 7 numbers each ({exc})") from None
    if data.shape[0] == 0 or data.shape[1] != 7:
        raise ValueError(f"{p}: need rows of 7 numbers t,ax,ay,az,gx,gy,gz; got {data.shape}")
    accel_units = {units[c] for c in CSV_COLUMNS[1:4]}
    gyro_units = {units[c] for c in CSV_COLUMNS[4:]}
    if units["t"] != "s":
        raise ValueError(f"{p}: t must be in s; the file says {units['t']!r}")
    if len(accel_units) != 1 or not accel_units <= set(KNOWN_UNITS["accel"]):
        raise ValueError(f"{p}: ax, ay, az must share one unit of m/s^2 or counts; got {accel_units}")
    if len(gyro_units) != 1 or not gyro_units <= set(KNOWN_UNITS["gyro"]):
        raise ValueError(f"{p}: gx, gy, gz must share one unit of rad/s or counts; got {gyro_units}")
    return CsvRecording(
        t=np.ascontiguousarray(data[:, 0]),
        accel=np.ascontiguousarray(data[:, 1:4]),
        gyro=np.ascontiguousarray(data[:, 4:7]),
        accel_unit=accel_units.pop(),
        gyro_unit=gyro_units.pop(),
    )


def read_truth(path: str | os.PathLike[str]) -> tuple[ImuTruth, dict[str, Any]]:
    """Read a truth JSON: the :class:`ImuTruth` and the whole document.

    Refuses other formats and versions newer than this code knows.
    """
    p = str(path)
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != TRUTH_FORMAT:
        raise ValueError(f"{p}: not an {TRUTH_FORMAT} file (no \"format\": \"{TRUTH_FORMAT}\")")
    version = doc.get("version")
    if not isinstance(version, int) or not 1 <= version <= TRUTH_VERSION:
        raise ValueError(
            f"{p}: truth format version {version!r} is not supported (this imukit reads "
            f"1..{TRUTH_VERSION}; upgrade imukit for newer files)"
        )
    try:
        truth = ImuTruth.from_dict(doc["imu"])
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{p}: malformed imu section ({exc!r})") from None
    return truth, doc
