"""Recordings for the field and turns calibrations: time, accelerometer, gyroscope.

The plain layout ``t,ax,ay,az[,gx,gy,gz]`` (header required, ``#`` comments,
comma-separated) is read here directly: the time column in ``time_unit``,
integer nanosecond or microsecond stamps parsed as int64 (a float64 cannot hold
1e18 ns exactly), the samples as they are (the calibration judges their unit).
Any other layout goes to :func:`imukit.io.read` (EuRoC, imu_tk, imucal, CSV with
other column names, bags, ULog), whose notes are passed back to the caller.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imukit._arrays import FloatArray
from imukit.units import TIME_UNITS


@dataclass(frozen=True, eq=False)
class FieldRecording:
    """Samples of one recording: ``t`` (K,) s from the first sample, ``accel`` (K, 3),
    ``gyro`` (K, 3) or None, and ``notes`` the reader has for the user.
    """

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray | None
    notes: tuple[str, ...] = ()


def read_field_recording(
    path: str | os.PathLike[str], *, rate: float | None = None, time_unit: str = "s"
) -> FieldRecording:
    """Read a recording for the field calibration (module docstring).

    Parameters
    ----------
    path
        The file.
    rate
        Sample rate (Hz) replacing the time column, or standing in for a missing one.
    time_unit
        Unit of the plain layout's ``t`` column: one of :data:`imukit.units.TIME_UNITS`.

    Returns
    -------
    FieldRecording

    Raises
    ------
    ValueError
        Unreadable or malformed file (naming what is wrong), no time without ``rate``.
    """
    path = Path(path)
    if time_unit not in TIME_UNITS:
        raise ValueError(f"time_unit must be one of {', '.join(TIME_UNITS)}; got {time_unit!r}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 2:
        raise ValueError(f"{path} has no data: expected a header t,ax,ay,az,gx,gy,gz and rows")
    header = [h.strip().lower() for h in next(csv.reader([lines[0]]))]
    need = ["ax", "ay", "az"]
    missing = [c for c in need if c not in header]
    if missing:
        # Not the plain layout: let the format readers (EuRoC, imu_tk, imucal, ...) try.
        return _read_other(path, header, rate)
    if "t" not in header and rate is None:
        raise ValueError(f"{path}: no t column; pass --rate (Hz)")
    try:
        values = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    except ValueError as exc:
        raise ValueError(f"{path}: a row is not numbers ({exc})") from None
    if values.shape[1] != len(header):
        raise ValueError(f"{path}: rows have {values.shape[1]} fields, the header {len(header)}")
    col = {name: i for i, name in enumerate(header)}
    accel = values[:, [col[c] for c in need]]
    gyro = (
        values[:, [col[c] for c in ("gx", "gy", "gz")]]
        if all(c in col for c in ("gx", "gy", "gz"))
        else None
    )
    if rate is not None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"--rate must be a positive sample rate in Hz; got {rate}")
        t = np.arange(len(values)) / rate
    elif time_unit in ("ns", "us"):
        # Integer stamps of 1e18 ns do not fit a float64 exactly: parse them as int64 and
        # keep only the offsets from the first (the project never holds float64 ns).
        i = col["t"]
        try:
            stamps = np.array(
                [next(csv.reader([ln]))[i].strip() for ln in lines[1:]], dtype=np.int64
            )
        except ValueError:
            stamps = np.round(values[:, i]).astype(np.int64)
        t = (stamps - stamps[0]).astype(np.float64) * TIME_UNITS[time_unit]
    else:
        t = values[:, col["t"]] * TIME_UNITS[time_unit]
    return FieldRecording(t, accel, gyro)


def _read_other(path: Path, header: list[str], rate: float | None) -> FieldRecording:
    from imukit.io import read

    try:
        rec = read(path) if rate is None else read(path, None, rate=rate)
    except (ValueError, TypeError) as exc:
        raise ValueError(
            f"{path}: the header must be t,ax,ay,az,gx,gy,gz (got {','.join(header)}), "
            f"and no other reader understood it ({exc})"
        ) from None
    if rec.accel is None or rec.accel.shape[1] != 3:
        raise ValueError(f"{path}: no 3-axis accelerometer found")
    if rec.t_ns is not None:
        t = (rec.t_ns - rec.t_ns[0]).astype(np.float64) * 1e-9
    elif rec.t is not None:
        t = np.asarray(rec.t, dtype=np.float64)
    elif rate is not None:
        t = np.arange(len(rec.accel)) / rate
    else:
        raise ValueError(f"{path}: no time stamps; pass --rate (Hz)")
    gyro = rec.gyro if rec.gyro is not None and rec.gyro.shape[1] == 3 else None
    return FieldRecording(t, np.asarray(rec.accel, dtype=np.float64), gyro, tuple(rec.warnings))
