"""Simulation files: the samples as CSV and the truth as JSON, written atomically.

CSV layout (one documented form that plain readers handle)::

    # units: t=s, accel=m/s^2, gyro=rad/s
    t,ax,ay,az,gx,gy,gz
    0.0,0.0123,...

Line 1 is a comment stating the units (``t`` in s; ``accel`` for columns
ax, ay, az in m/s^2 or counts; ``gyro`` for gx, gy, gz in rad/s or counts);
line 2 is the header; then one row per sample, numbers in Python's shortest
round-trip form (so reading gives back the exact float64). Readers:
``pandas.read_csv(path, comment="#")``, ``numpy.loadtxt(path, delimiter=",",
skiprows=2)``, :func:`imukit.io.read` (which understands the units line), or
:func:`read_csv` here, which insists on exactly this layout.

The truth JSON (:func:`write_truth`) holds ``"format": "imukit-sim-truth"``,
``"version": 1``, the scenario, seed, sample rate, site, every truth parameter
with its unit and the known orientations / rates with sample index ranges into
the CSV rows; on request (``imukit simulate device --truth``) also
``"bias_by_sample"``, the true bias of every row, its drift included.

Both are written through :mod:`imukit.io.atomic` (a temporary file in the target
directory renamed into place), so a failure never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.errors import BadInputError, error_source
from imukit.io.atomic import atomic_text
from imukit.io.csv import pairs as io_pairs
from imukit.sim.scenarios import Simulation
from imukit.sim.truth import TRUTH_FORMAT, TRUTH_VERSION, ImuTruth, SensorTruth
from imukit.units import are_whole_numbers

CSV_COLUMNS = ("t", "ax", "ay", "az", "gx", "gy", "gz")
UNITS_PREFIX = "# units:"
KNOWN_UNITS = {"t": ("s",), "accel": ("m/s^2", "counts"), "gyro": ("rad/s", "counts")}
"""Units a simulation CSV may state for each quantity."""


def _atomic_write(path: str | os.PathLike[str], write: Callable[[IO[str]], None]) -> Path:
    with atomic_text(path) as f:
        write(f)
    return Path(path)


def _units_line(accel_unit: str, gyro_unit: str) -> str:
    return f"{UNITS_PREFIX} t=s, accel={accel_unit}, gyro={gyro_unit}"


def _output_columns(st: SensorTruth, y: FloatArray) -> list[list[Any]]:
    """The columns of outputs ``y`` (K, N); raw counts as integers, as a
    sensor's registers give them.
    """
    whole = st.units == "counts" and are_whole_numbers(y)
    return [(c.astype(np.int64) if whole else c).tolist() for c in y.T]


def _csv_writer(sim: Simulation) -> Callable[[IO[str]], None]:
    names = sim.csv_columns()
    columns: list[list[Any]] = [sim.t.tolist()]
    for st, y in ((sim.truth.accelerometer, sim.accel), (sim.truth.gyroscope, sim.gyro)):
        columns += _output_columns(st, y)
    header = _units_line(sim.truth.accelerometer.unit, sim.truth.gyroscope.unit)

    def write(f: IO[str]) -> None:
        f.write(header + "\n" + ",".join(names) + "\n")
        # repr is the shortest string that reads back as the same float64
        f.writelines(",".join(map(repr, row)) + "\n" for row in zip(*columns, strict=True))

    return write


def bias_by_sample(sim: Simulation) -> dict[str, Any]:
    """The true bias of every sample of ``sim``, JSON-ready: ``accel`` and ``gyro``
    (K, N) lists, the cluster ``b`` plus the realised drift (``sim.accel_drift``,
    ``sim.gyro_drift``), in the output units (``units``); one row per sample, in the
    order of ``sim.t``.
    """
    out: dict[str, Any] = {"units": {}}
    for name, s, drift in (
        ("accel", sim.truth.accelerometer, sim.accel_drift),
        ("gyro", sim.truth.gyroscope, sim.gyro_drift),
    ):
        b = np.broadcast_to(s.model.cluster.b, (sim.t.shape[0], s.model.cluster.b.size))
        out[name] = (b if drift is None else b + drift).tolist()
        out["units"][name] = s.unit
    return out


def _truth_writer(sim: Simulation, with_bias: bool = False) -> Callable[[IO[str]], None]:
    doc = sim.truth_dict()
    if with_bias:
        doc["bias_by_sample"] = bias_by_sample(sim)
    text = json.dumps(doc, indent=2, allow_nan=False)

    def write(f: IO[str]) -> None:
        f.write(text + "\n")

    return write


def write_csv(path: str | os.PathLike[str], sim: Simulation) -> Path:
    """Write the samples of ``sim`` as CSV ``t,ax,ay,az,gx,gy,gz`` (module docstring)."""
    return _atomic_write(path, _csv_writer(sim))


def write_truth(
    path: str | os.PathLike[str], sim: Simulation, *, bias_by_sample: bool = False
) -> Path:
    """Write the truth JSON of ``sim`` (format ``imukit-sim-truth``, version 1).

    ``bias_by_sample``: add ``"bias_by_sample"``, the true bias of every sample (the
    bias drift included, :func:`bias_by_sample`).
    """
    return _atomic_write(path, _truth_writer(sim, bias_by_sample))


def write_pairs(path: str | os.PathLike[str], sim: Simulation, kind: str) -> Path:
    """Write the known-input pairs of one sensor kind, for ``imukit calibrate pairs``.

    Columns ``in_x,in_y,in_z,out_1..out_N,condition``: the known input of every
    sample (specific force in m/s^2 or angular rate in rad/s, body axes), the
    simulated outputs (the truth's output unit) and the index of the position
    (tumble) or segment (rate table) it belongs to, when the known input is
    constant over it (on a rate table the Earth rate's horizontal part turns with
    the table, so its rows carry no condition). A first comment line states the
    units.
    """
    if kind not in ("accelerometer", "gyroscope"):
        raise BadInputError(f"kind must be 'accelerometer' or 'gyroscope'; got {kind!r}")
    group = getattr(sim, "position", None)
    if group is None:
        group = getattr(sim, "segment", None)
    if group is None:
        raise BadInputError(
            f"a {sim.scenario} simulation has no known conditions to pair: write pairs from "
            "a tumble (accelerometer) or rate-table (gyroscope) run"
        )
    st = sim.truth.accelerometer if kind == "accelerometer" else sim.truth.gyroscope
    known = sim.true_accel if kind == "accelerometer" else sim.true_gyro
    out = sim.accel if kind == "accelerometer" else sim.gyro
    si = "m/s^2" if kind == "accelerometer" else "rad/s"
    labels = np.asarray(group)
    constant = all(np.ptp(known[labels == g], axis=0).max() == 0.0 for g in np.unique(labels))
    whole = st.units == "counts" and are_whole_numbers(out)
    return io_pairs.write_pairs(
        path,
        known,
        out.astype(np.int64) if whole else out,
        labels if constant else None,
        comment=f"{kind} pairs: in_* in {si} (known input), out_* in {st.unit}",
    )


def write_outputs(
    csv_path: str | os.PathLike[str], truth_path: str | os.PathLike[str], sim: Simulation
) -> tuple[Path, Path]:
    """Write CSV and truth JSON; both are fully prepared before either file is
    replaced, so a bad simulation leaves neither behind.
    """
    csv_w, truth_w = _csv_writer(sim), _truth_writer(sim)
    return _atomic_write(csv_path, csv_w), _atomic_write(truth_path, truth_w)


@dataclass(frozen=True, eq=False)
class CsvRecording:
    """Samples read from a simulation CSV: ``t`` (K,) s, ``accel`` and ``gyro``
    (K, 3) in the units ``accel_unit``, ``gyro_unit`` the file states.
    """

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray
    accel_unit: str
    gyro_unit: str


def _parse_units(line: str, path: str) -> dict[str, str]:
    if not line.startswith(UNITS_PREFIX):
        raise BadInputError(
            f"{path}: line 1 must be the units comment '{UNITS_PREFIX} t=s, accel=..., "
            f"gyro=...'; got {line[:60]!r}"
        )
    units: dict[str, str] = {}
    for item in line[len(UNITS_PREFIX) :].split(","):
        name, sep, unit = item.strip().partition("=")
        if not sep:
            raise BadInputError(f"{path}: malformed units item {item.strip()!r} (want name=unit)")
        units[name.strip()] = unit.strip()
    for q, allowed in KNOWN_UNITS.items():
        if units.get(q) not in allowed:
            raise BadInputError(
                f"{path}: the units line must give {q} in {' or '.join(allowed)}; "
                f"got {units.get(q)!r}"
            )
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
            raise BadInputError(
                f"{p}: line 2 must be the header {','.join(CSV_COLUMNS)}; got {header!r}"
            )
        try:
            data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
        except ValueError as exc:
            raise BadInputError(f"{p}: the rows must be 7 numbers each ({exc})") from None
    if data.shape[0] == 0 or data.shape[1] != 7:
        raise BadInputError(f"{p}: need rows of 7 numbers t,ax,ay,az,gx,gy,gz; got {data.shape}")
    return CsvRecording(
        t=np.ascontiguousarray(data[:, 0]),
        accel=np.ascontiguousarray(data[:, 1:4]),
        gyro=np.ascontiguousarray(data[:, 4:7]),
        accel_unit=units["accel"],
        gyro_unit=units["gyro"],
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
        raise BadInputError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != TRUTH_FORMAT:
        raise BadInputError(f'{p}: not an {TRUTH_FORMAT} file (no "format": "{TRUTH_FORMAT}")')
    version = doc.get("version")
    if not isinstance(version, int) or not 1 <= version <= TRUTH_VERSION:
        raise BadInputError(
            f"{p}: truth format version {version!r} is not supported (this imukit reads "
            f"1..{TRUTH_VERSION}; upgrade imukit for newer files)"
        )
    try:
        with error_source(p):
            truth = ImuTruth.from_dict(doc["imu"])
    except (KeyError, TypeError) as exc:
        raise BadInputError(f"{p}: malformed imu section ({exc!r})") from None
    return truth, doc
