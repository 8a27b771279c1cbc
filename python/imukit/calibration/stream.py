"""Apply a calibration file to recordings: chunk by chunk, units checked.

Compensation is :func:`imukit.calibration.apply.compensate` (``z_in = M^+ (z_out -
b)`` per kind; with a gyro g-sensitivity ``S_g`` in the file, ``w = M_g^+ (raw_g -
S_g a - b_g)`` with the compensated specific force).

The checks that the recording fits the calibration are :mod:`imukit.calibration.match`.
Units: a calibration maps true inputs in its ``input_unit`` to outputs in its
``output_unit``. The recording's samples of that kind must be in the same
output unit family: raw ``counts`` for a calibration in counts, a physical unit
(converted from the recording's SI) otherwise; anything else is refused, since
applying it would silently give wrong numbers. The compensated samples are SI.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.calibration.match import (
    CalibrationMismatchError,
    in_output_unit,
    output_unit,
    outputs_in_calibration_unit,
    require_kinds,
    require_sensor_count,
)
from imukit.errors import MismatchError
from imukit.io.magnetometer import columns_of
from imukit.io.recording import KIND_FIELD, Recording
from imukit.thermal.apply import StreamState, TemperatureRequiredError
from imukit.units import COUNTS, MAG_UNITS

if TYPE_CHECKING:
    from imukit.calibration.result import ImuCalibration
    from imukit.units import Unit


@dataclass(frozen=True)
class ApplyPlan:
    """What will be compensated in each chunk, decided once from the first chunk."""

    kinds: tuple[str, ...]
    untouched: tuple[str, ...]
    g_sensitivity: bool
    notes: tuple[str, ...]
    thermal: tuple[str, ...] = ()
    """Kinds compensated with their temperature model (the file's temperature block)."""
    state: StreamState | None = None
    """Lag states and clamped-sample counts carried from chunk to chunk."""
    units: Mapping[str, str] = field(default_factory=dict)
    """The first chunk's units, which the calibration's units were checked against."""
    outputs: Mapping[str, Unit] = field(default_factory=dict)
    """Each compensated kind's calibration ``output_unit``, checked against ``units``:
    a chunk in the same units is converted without checking again."""
    magnetometer: MagnetometerPlan | None = None
    """The recording's magnetometer columns and their unit, when compensated."""


@dataclass(frozen=True)
class MagnetometerPlan:
    """The magnetometer columns compensated in each chunk: their ``keys`` in the
    recording's extra columns, the ``unit`` they are read in (decided once, from the
    first chunk), the ``frame`` of the output (``imu`` or ``sphere``) and its ``unit``
    (``T``, or ``norm`` when the calibration does not know the field's magnitude).
    """

    keys: tuple[str, str, str]
    read_unit: str
    frame: str
    unit: str

    @property
    def names(self) -> tuple[str, str, str]:
        """The output columns, ``mx [T]`` ...: the unit in the header."""
        return (f"mx [{self.unit}]", f"my [{self.unit}]", f"mz [{self.unit}]")


def _magnetometer_plan(
    cal: ImuCalibration, first: Recording, asked: bool, mag_unit: str | None, notes: list[str]
) -> MagnetometerPlan | None:
    """The magnetometer's part of the plan (None: not compensated, a note says why)."""
    from imukit.io.magnetometer import decide_unit

    found = columns_of(first)
    m = cal.magnetometer
    if m is None:
        if asked:
            raise CalibrationMismatchError(
                "--kind magnetometer: the calibration has no magnetometer block (calibrate it "
                "with imukit calibrate magnetometer)"
            )
        if found is not None:
            notes.append(
                "magnetometer: the recording's mx,my,mz columns passed through uncompensated "
                "(the calibration has no magnetometer block)"
            )
        return None
    if found is None:
        if asked or not cal.kinds:
            raise CalibrationMismatchError(
                "the calibration has a magnetometer block but the recording has no magnetometer "
                "columns (mx,my,mz or mag_x,mag_y,mag_z)"
            )
        notes.append("magnetometer: in the calibration but not in the recording")
        return None
    mag = np.column_stack([np.asarray(first.extra[k], dtype=np.float64) for k in found.keys])
    read_unit, unit_notes = decide_unit(mag, mag_unit, found.stated, "the recording")
    notes.extend(f"magnetometer: {n}" for n in unit_notes)
    if (read_unit == COUNTS) != (m.raw_unit == COUNTS):
        raise CalibrationMismatchError(
            f"the recording's magnetometer is in {read_unit} but the calibration's raw unit is "
            f"{m.raw_unit}: apply a calibration made from samples in the same unit family "
            "(counts with counts, a physical unit with a physical unit), or give --mag-unit"
        )
    if read_unit != COUNTS:
        from imukit.io.magnetometer import check_raw_norm

        # a unit that is wrong (gauss stated as uT) would be compensated to a field 100
        # times off without a word: the first chunk's norm says so before any row is written
        check_raw_norm(mag * MAG_UNITS[read_unit], read_unit)
    frame = "sphere" if m.alignment is None else "imu"
    return MagnetometerPlan(found.keys, read_unit, frame, "T" if m.norm_known else "norm")


def plan(
    cal: ImuCalibration,
    first: Recording,
    kinds: Sequence[str] | None = None,
    *,
    mag_unit: str | None = None,
) -> ApplyPlan:
    """Decide which kinds to compensate from the calibration and the first chunk.

    ``kinds`` may name ``magnetometer`` (the recording's ``mx,my,mz`` columns, read
    in ``mag_unit`` when given, else the unit the file states or the one their norm
    shows).

    Raises CalibrationMismatchError when nothing fits (a calibration of the wrong
    kind for the data, a different number of sensors, magnetometer columns in a
    unit family other than the calibration's).
    """
    notes: list[str] = []
    asked_mag = bool(kinds) and "magnetometer" in (kinds or ())
    imu_kinds = tuple(k for k in kinds or () if k != "magnetometer")
    if kinds and not asked_mag:
        mp = None  # --kind names the IMU's kinds only: the magnetometer passes through
        if cal.magnetometer is not None and columns_of(first) is not None:
            notes.append("magnetometer: passed through uncompensated (not asked for)")
    else:
        mp = _magnetometer_plan(cal, first, asked_mag, mag_unit, notes)
    wanted = imu_kinds if kinds else cal.kinds
    require_kinds(cal, wanted)
    present = [k for k in wanted if getattr(first, KIND_FIELD[k]) is not None]
    if not present and mp is None:
        have = [k for k, f in KIND_FIELD.items() if getattr(first, f) is not None]
        raise CalibrationMismatchError(
            f"a calibration of the wrong kind for the data: it calibrates {', '.join(wanted)} "
            f"but the recording has only {', '.join(have) or 'other'} samples"
        )
    outputs: dict[str, Unit] = {}
    for k in present:
        c = cal[k]
        require_sensor_count(c, first.kind(k))
        outputs[k] = output_unit(c, first.units.get(KIND_FIELD[k], "?"))
    for k in wanted:
        if k not in present:
            notes.append(f"{k}: in the calibration but not in the recording")
    untouched = tuple(
        k for k, f in KIND_FIELD.items() if getattr(first, f) is not None and k not in present
    )
    for k in untouched:
        why = "not asked for" if k in cal.kinds else "not in the calibration"
        notes.append(f"{k}: passed through uncompensated ({why})")
    gs = cal.g_sensitivity is not None and "gyroscope" in present
    if gs:
        if first.accel is None:
            raise CalibrationMismatchError(
                "the calibration has a gyro g-sensitivity S_g, which needs the accelerometer "
                "samples, and the recording has none"
            )
        if "accelerometer" not in present and first.units.get("accel") == COUNTS:
            raise CalibrationMismatchError(
                "the gyro g-sensitivity S_g needs specific force in m/s^2; the accelerometer "
                "is in counts and the file has no accelerometer calibration to convert it"
            )
        if "accelerometer" not in present:
            notes.append("gyroscope g-sensitivity: used the uncompensated accelerometer (SI)")
    with_mag = (*present, "magnetometer") if mp is not None else tuple(present)
    thermal = tuple(k for k in with_mag if cal.temperature and k in cal.temperature)
    try:
        from imukit.thermal.apply import require_temperature

        require_temperature(thermal, first.temperature)
    except TemperatureRequiredError as exc:
        raise CalibrationMismatchError(str(exc)) from None
    for k in thermal:
        assert cal.temperature is not None
        m = cal.temperature[k].model
        if first.units.get("temperature") == COUNTS and m.temperature_unit != COUNTS:
            raise CalibrationMismatchError(
                f"the recording's temperature is in counts and the {k} temperature model in "
                f"{m.temperature_unit}: apply a model fitted in counts, or give the "
                "temperature in deg C"
            )
        if m.history and first.t is None:
            raise CalibrationMismatchError(
                f"the {k} temperature model has {m.history}, which needs "
                "time stamps, and the recording has none (give rate= or a time column)"
            )
        notes.append(
            f"{k}: temperature model, T_0 = {m.reference:.6g} {m.temperature_unit}, fitted "
            f"range [{m.low:.6g}, {m.high:.6g}] {m.temperature_unit}"
            + (f", lag tau = {m.tau:.4g} s" if m.tau else "")
            + (f", terms {'+'.join(m.dynamics.terms)}" if m.dynamics is not None else "")
            + f"; samples outside the range are clamped to its end and flagged in "
            f"{k}_temperature_flag (-1 below, +1 above)"
        )
    state = StreamState() if thermal else None
    return ApplyPlan(
        tuple(present),
        untouched,
        gs,
        tuple(notes),
        thermal,
        state,
        units=dict(first.units),
        outputs=outputs,
        magnetometer=mp,
    )


def compensate_chunk(cal: ImuCalibration, rec: Recording, p: ApplyPlan) -> Recording:
    """Compensate one chunk ``rec`` as ``p`` says; returns the chunk in SI.

    The compensation itself is :func:`imukit.calibration.apply.compensate`; this
    puts the recording's samples in the calibration's units first. Kinds with a
    temperature model (``p.thermal``) take the recording's temperature (K), the
    lag state carried in ``p.state`` from chunk to chunk, and add their range
    flags as ``{kind}_temperature_flag`` columns.
    """
    from imukit.calibration.apply import compensate as compensate_file

    units = dict(rec.units)
    # the units were checked on the first chunk: again only for a chunk that differs
    checked = units == p.units
    raw: dict[str, FloatArray | None] = {"accelerometer": None, "gyroscope": None}
    for kind in p.kinds:
        q = KIND_FIELD[kind]
        if checked and kind in p.outputs:
            raw[kind] = in_output_unit(p.outputs[kind], rec.kind(kind))
        else:
            raw[kind] = outputs_in_calibration_unit(cal[kind], rec.kind(kind), units.get(q, "?"))
    force = None
    if p.g_sensitivity and "accelerometer" not in p.kinds:
        # No accelerometer calibration applied: S_g gets the recording's own SI samples.
        force = rec.accel
    mp = p.magnetometer
    mag = None
    if mp is not None:
        mag = np.column_stack([np.asarray(rec.extra[k], dtype=np.float64) for k in mp.keys])
        if mp.read_unit != COUNTS:
            mag = mag * MAG_UNITS[mp.read_unit]  # the block's raw unit is then T
    try:
        out = compensate_file(
            cal,
            raw["accelerometer"],
            raw["gyroscope"],
            specific_force=force,
            temperature=rec.temperature if p.thermal else None,
            t=rec.t if p.thermal else None,
            state=p.state,
            kelvin=True,
            mag=mag,
        )
    except MismatchError as exc:  # units that cannot be applied, no temperature
        raise CalibrationMismatchError(str(exc)) from exc
    changes: dict[str, Any] = {}
    extra: dict[str, Any] = dict(rec.extra)
    if mp is not None and out.magnetometer is not None:
        # the compensated field where the raw columns were, named with its unit
        extra = {}
        for key, value in rec.extra.items():
            if key == mp.keys[0]:
                for i, name in enumerate(mp.names):
                    extra[name] = out.magnetometer[:, i]
            elif key not in mp.keys:
                extra[key] = value
        changes["extra"] = extra
    if out.accelerometer is not None:
        changes["accel"] = out.accelerometer
        units["accel"] = "m/s^2"
    if out.gyroscope is not None:
        changes["gyro"] = out.gyroscope
        units["gyro"] = "rad/s"
    if p.thermal and rec.temperature is not None:
        assert cal.temperature is not None
        model_units = {cal.temperature[k].model.temperature_unit for k in p.thermal}
        if model_units == {COUNTS}:
            # the models read the column as raw counts (no unit to convert): say so
            units["temperature"] = COUNTS
    changes["units"] = units
    if p.thermal:
        for kind in p.thermal:
            extra[f"{kind}_temperature_flag"] = out.temperature_flags[kind]
        changes["extra"] = extra
    return rec.replace(**changes)


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def header(
    cal_path: str | os.PathLike[str],
    cal: ImuCalibration,
    p: ApplyPlan,
    source: Mapping[str, Any],
) -> dict[str, str]:
    """The ``# key: value`` lines stating which calibration was applied, and how."""
    from imukit import __version__

    out = {
        "compensated_by": f"imukit {__version__} apply",
        "calibration": str(Path(cal_path).resolve()),
        "calibration_sha256": file_sha256(cal_path),
        "model": "z_out = M z_in + b (raw from true); applied z_in = M^+ (z_out - b)",
        "compensated": ", ".join(
            (*p.kinds, "magnetometer") if p.magnetometer is not None else p.kinds
        ),
        "g_sensitivity": (
            "applied: w = M_g^+ (raw_g - S_g a - b_g)"
            if p.g_sensitivity
            else ("in the file, not applied" if cal.g_sensitivity is not None else "none")
        ),
        "input": str(source.get("path", "?")),
        "input_format": str(source.get("format", "?")),
    }
    for k in p.kinds:
        c = cal[k]
        out[f"{k}_calibration"] = (
            f"{c.method}, {c.provenance.time}, input sha256 {c.provenance.input_sha256 or '?'}"
        )
    mp = p.magnetometer
    if mp is not None:
        m = cal.magnetometer
        assert m is not None
        where = (
            f"in the IMU's frame (the accelerometer/gyroscope axes; alignment C from "
            f"{m.alignment.rests} rests): h = (M C)^-1 (z - b)"
            if m.alignment is not None
            else "in the magnetometer's own (sphere) frame, no alignment to the IMU known: "
            "h = M^-1 (z - b)"
        )
        unit = (
            "T"
            if mp.unit == "T"
            else "units of the field's magnitude (the calibration does not know it)"
        )
        out["magnetometer"] = (
            f"applied ({m.mode}), columns {', '.join(mp.names)} in {unit}, {where}; "
            f"raw read in {mp.read_unit}"
        )
        out["magnetometer_frame"] = mp.frame
        prov = cal.magnetometer_provenance
        out["magnetometer_calibration"] = (
            f"{prov.get('method', '?')}, {prov.get('time', '?')}, input sha256 "
            f"{prov.get('input_sha256', '?')}"
            if prov
            else "provenance not recorded in the file"
        )
    if p.thermal:
        out["temperature"] = (
            "applied: z_in = M(T)^+ (z_out - b(T)) for "
            + ", ".join(p.thermal)
            + "; T clamped to the fitted range, flagged per sample (*_temperature_flag)"
        )
    if p.notes:
        out["notes"] = "\n".join(p.notes)
    return out


def apply_chunks(
    cal: ImuCalibration,
    chunks: Iterator[Recording],
    kinds: Sequence[str] | None = None,
    *,
    mag_unit: str | None = None,
) -> Iterator[tuple[Recording, ApplyPlan]]:
    """Compensate a stream of chunks; the plan is decided on the first."""
    p: ApplyPlan | None = None
    for rec in chunks:
        if p is None:
            p = plan(cal, rec, kinds, mag_unit=mag_unit)
        yield compensate_chunk(cal, rec, p), p


def apply_calibration(
    cal: ImuCalibration,
    recording: Recording,
    kinds: Sequence[str] | None = None,
    *,
    mag_unit: str | None = None,
) -> Recording:
    """Compensate a whole recording with a calibration file's contents.

    Parameters
    ----------
    cal
        The loaded file (:func:`imukit.load_calibration`).
    recording
        Raw samples (:func:`imukit.io.read`).
    kinds
        Restrict to these kinds (default: every kind the file holds that the
        recording has; ``magnetometer`` for its ``mx,my,mz`` columns).
    mag_unit
        Unit of the magnetometer columns (default: stated by the file, else judged).

    Returns
    -------
    Recording
        The compensated kinds in SI (m/s^2, rad/s; the field as extra columns
        ``mx [T]``, ``my [T]``, ``mz [T]``); everything else unchanged.
    """
    p = plan(cal, recording, kinds, mag_unit=mag_unit)
    return compensate_chunk(cal, recording, p)
