"""``imukit rezero cal.json REST -o new.json``: a new bias from a new rest.

Reads a recording at rest (any readable format: CSV, ROS bag, ULog, ...),
re-estimates the bias at T_0 of the calibration's kinds (:mod:`imukit.calibration.rezero`:
the gyroscope on every axis, the accelerometer along the gravity direction of
each pose found), keeps M, M(T) and the temperature shape, and writes the
calibration with the new bias, its covariance and the rezero in its provenance.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from imukit.cli.options import nonnegative
from imukit.cli.outputs import CalibrationOutputOption, check_outputs, write_calibration
from imukit.cli.recording_options import (
    AccelUnitOption,
    ColumnsOption,
    GyroUnitOption,
    RateOption,
    TemperatureTopicOption,
    TimeUnitOption,
    TopicOption,
    refuse_option,
)
from imukit.cli.root import EXIT_DATA, app, fail, read_calibration, warn
from imukit.cli.site_options import GravityOption, HeightOption, LatitudeOption
from imukit.earth import EARTH_RATE
from imukit.errors import NotDeterminedError, error_source


class Kind(StrEnum):
    """Sensor kinds."""

    accelerometer = "accelerometer"
    gyroscope = "gyroscope"


@app.command("rezero")
def rezero_command(
    calibration: Annotated[
        Path, typer.Argument(help="Calibration file (imukit.calibration JSON) to re-zero.")
    ],
    rest: Annotated[
        Path,
        typer.Argument(help="Recording at rest (CSV, EuRoC, imu_tk, imucal, ROS bag, ULog)."),
    ],
    output: CalibrationOutputOption,
    kind: Annotated[
        list[Kind] | None,
        typer.Option(
            "--kind",
            help="Re-zero only this kind (repeatable). Default: every kind of the calibration "
            "the recording has.",
        ),
    ] = None,
    g: GravityOption = None,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    earth_rate: Annotated[
        float,
        typer.Option(
            "--earth-rate",
            help="Earth's rate [rad/s], counted in the gyro bias's uncertainty (0: leave it out).",
        ),
    ] = EARTH_RATE,
    accel_unit: AccelUnitOption = None,
    gyro_unit: GyroUnitOption = None,
    time_unit: TimeUnitOption = None,
    columns: ColumnsOption = None,
    rate: RateOption = None,
    topic: TopicOption = None,
    temperature_topic: TemperatureTopicOption = None,
) -> None:
    """Re-zero the bias from a new rest; keep M, M(T) and the temperature shape."""
    from imukit.calibration.match import require_kinds
    from imukit.calibration.rezero import rezero_recording
    from imukit.calibration.stream import file_sha256
    from imukit.cli.calibrate_thermal import input_sha256
    from imukit.earth import local_gravity
    from imukit.io import read

    check_outputs({"-o": output}, [calibration, rest])
    nonnegative("--earth-rate", earth_rate, "rad/s")
    gravity = local_gravity(g, latitude=latitude, height=height)
    cal = read_calibration(calibration)
    options: dict[str, Any] = {
        k: v
        for k, v in (
            ("accel_unit", accel_unit),
            ("gyro_unit", gyro_unit),
            ("time_unit", time_unit),
            ("columns", columns),
            ("rate", rate),
            ("topic", topic),
            ("temperature_topic", temperature_topic),
        )
        if v is not None
    }
    try:
        rec = read(rest, **options)
    except TypeError as exc:  # a reader refused an option (e.g. --topic for a CSV)
        refuse_option(rest, exc)
    for w in rec.warnings:
        warn(w)
    kinds = [k.value for k in kind] if kind else None
    require_kinds(cal, kinds or (), prefix="--kind: ")
    with error_source(rest):  # the rest does not go with the calibration, or has no rest
        try:
            result = rezero_recording(
                cal,
                rec,
                kinds,
                gravity=gravity,
                earth_rate=earth_rate,
                source=rest.name,
                input_sha256=input_sha256(rest, file_sha256),
            )
        except NotDeterminedError as exc:  # the calibration's M senses some directions not
            fail(f"{calibration}: {exc}", EXIT_DATA)
    for k, s in result.kinds.items():
        unit = cal[k].output_unit
        where = "" if s.temperature is None else f" at a mean {s.temperature:.4g}"
        if s.temperature is not None and cal.temperature:
            where += f" {cal.temperature[k].model.temperature_unit}"
        typer.echo(
            f"{k}: {s.n_rests} rest{'s' if s.n_rests != 1 else ''}, {s.n_samples} samples"
            f"{where}; bias re-estimated along {s.determined.shape[0]} of "
            f"{s.new_bias.size} directions"
        )
        for i in range(s.new_bias.size):
            typer.echo(
                f"  b_{i + 1}: {s.old_bias[i]:+.6g} -> {s.new_bias[i]:+.6g} {unit} "
                f"(shift {s.shift[i]:+.3g} +/- {s.std[i]:.2g})"
            )
        for note in s.notes:
            typer.echo(f"imukit: note: {k}: {note}", err=True)
    write_calibration(result.calibration, output)
