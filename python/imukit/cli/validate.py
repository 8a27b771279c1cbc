"""``imukit validate cal.json RECORDING.csv``: held-out figures of a calibration.

Prints the RMS of (norm of calibrated rest mean - g) and the RMS angle between the
gravity direction predicted by integrating the calibrated gyroscope from one rest
to the next and the one measured there, over the rests after ``--from-fraction``.
With a magnetometer block: the held-out calibrated norm's spread against its noise
floor and, when the file has the alignment to the IMU, the dip at every held-out rest
against the calibration's (the magnetometer's columns in the recording, or its own
stream with ``--magnetometer``).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from imukit._arrays import FloatArray
from imukit.calibration.result import ImuCalibration
from imukit.calibration.validate import validate
from imukit.cli.calibrate_field import read_recording
from imukit.cli.options import finite
from imukit.cli.recording_options import MagUnitOption, RateOption, TimeUnitOption
from imukit.cli.root import EXIT_DATA, EXIT_USAGE, app, fail, read_calibration, warn
from imukit.cli.site_options import GravityOption, HeightOption, LatitudeOption
from imukit.earth import local_gravity


def _check_units(cal: ImuCalibration, accel: np.ndarray, recording: Path) -> None:
    """Refuse (exit 2) a recording whose accelerometer is not in the calibration's raw
    unit family, as ``imukit apply`` does: counts against a physical unit gives
    figures that look like a bad calibration but are a unit mistake.
    """
    from imukit.units import likely_accel_unit

    if cal.accelerometer is None:
        return
    want = cal.accelerometer.output_unit
    looks, why = likely_accel_unit(np.linalg.norm(accel, axis=1))
    if want == "counts" and looks is not None:
        fail(
            f"the calibration maps to raw counts but {recording}'s accelerometer reads like "
            f"{looks} ({why}): validate it on the raw recording of the same sensor"
        )
    if want in ("m/s^2", "g") and looks is None:
        fail(
            f"the calibration maps to {want} but {recording}'s accelerometer is neither g nor "
            f"m/s^2 ({why}): raw counts? validate with a calibration made from counts"
        )


def _temperature(
    cal: ImuCalibration, recording: Path, n: int, *, rate: float | None, time_unit: str | None
) -> FloatArray | None:
    """(n,) the recording's temperature as ``imukit apply`` reads it: in K, by the unit
    its ``# units:`` line or column header states (judged, with a note, when neither
    does), in counts when the calibration's models read counts; None when the
    calibration has no temperature model of the accelerometer or the gyroscope, or the
    recording no temperature.
    """
    from imukit.cli.apply import counts_temperature
    from imukit.io import read

    models = [r.model for k, r in (cal.temperature or {}).items() if k != "magnetometer"]
    if not models:
        return None
    options: dict[str, Any] = {
        k: v for k, v in (("rate", rate), ("time_unit", time_unit)) if v is not None
    }
    counts_temperature(  # models in counts: the column read as apply reads it
        cal,
        recording,
        None,
        options,
        "validate on a recording whose temperature column is the thermometer's counts",
    )
    whole = read(recording, **options)
    for w in whole.warnings:
        if "temperature" in w:  # the reader's other notes were said with the samples
            warn(w)
    if whole.temperature is None:
        return None
    if whole.temperature.shape != (n,):
        fail(
            f"{recording}: {whole.temperature.shape[0]} temperature values for {n} samples "
            "(rows a reader skipped?): clean the file"
        )
    out: FloatArray = np.asarray(whole.temperature, dtype=np.float64)
    return out


OFF_PLANE = 3.0
"""Spread of a level-turn's held-out field along the turn axis, in noise floors, beyond
which the samples left the plane the calibration was fitted in."""


@app.command("validate")
def validate_command(
    calibration: Annotated[
        Path, typer.Argument(help="Calibration file (imukit.calibration JSON).")
    ],
    recording: Annotated[
        Path, typer.Argument(help="Recording with rests: CSV t,ax,ay,az,gx,gy,gz.")
    ],
    from_fraction: Annotated[
        float, typer.Option(help="Evaluate only rests after this fraction of the recording.")
    ] = 0.0,
    rate: RateOption = None,
    time_unit: TimeUnitOption = None,
    g: GravityOption = None,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    magnetometer: Annotated[
        Path | None,
        typer.Option(
            "--magnetometer",
            help="The magnetometer's own stream (CSV t,mx,my,mz on the IMU's clock), when "
            "RECORDING does not hold its columns.",
        ),
    ] = None,
    mag_unit: MagUnitOption = None,
) -> None:
    """Judge a calibration on (held-out) rests and the motions between them."""
    finite("--from-fraction", from_fraction)
    if not 0.0 <= from_fraction < 1.0:
        fail(f"--from-fraction must be in [0, 1); got {from_fraction:g}")
    cal = read_calibration(calibration)
    mag_rec = None
    if cal.magnetometer is not None:
        from imukit.io.magnetometer import file_has_imu

        mag_rec = _validate_magnetometer(
            cal.magnetometer, magnetometer or recording, time_unit, from_fraction, mag_unit
        )
        if (cal.accelerometer is None and cal.gyroscope is None) or not file_has_imu(recording):
            typer.echo(
                "note: only the magnetometer is validated (no IMU in the calibration or the "
                "recording)"
            )
            return
    rec = read_recording(recording, rate=rate, time_unit=time_unit, unit_flags=False)
    t, accel, gyro = rec.t, rec.accel, rec.gyro
    gnorm = local_gravity(g, latitude=latitude, height=height)
    _check_units(cal, accel, recording)
    if gyro is None and cal.gyroscope is not None:  # said, as calibrate field says it
        typer.echo(
            f"imukit: warning: {recording} has no gyroscope columns (gx, gy, gz): the "
            "calibration's gyroscope is not validated (no gravity-direction angles)",
            err=True,
        )
    temperature = _temperature(cal, recording, len(t), rate=rate, time_unit=time_unit)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        v = validate(
            cal,
            t,
            accel,
            gyro,
            g=gnorm,
            start_fraction=from_fraction,
            temperature=temperature,
            kelvin=True,
        )

    if not (math.isfinite(v.norm_rms) and np.all(np.isfinite(v.norm_errors))):
        fail(
            "the calibrated rest norms are not finite numbers (values beyond floating point): "
            "check the recording's units and the calibration",
            EXIT_DATA,
        )
    typer.echo(
        f"evaluated {len(v.norm_errors)} rests after {100 * from_fraction:.0f} % of the recording"
    )
    for k, (span, e) in enumerate(zip(v.rest_spans, v.norm_errors, strict=True)):
        typer.echo(f"  rest {k:3d} samples {span[0]}-{span[1]}: |a| - g = {1e3 * e:+.3f} mm/s^2")
    typer.echo(f"RMS(|a| - g) = {v.norm_rms:.6g} m/s^2")
    if v.angle_errors.size:
        for k, a in enumerate(np.degrees(v.angle_errors)):
            typer.echo(f"  motion {k:3d}: gravity direction error {a:.4f} deg")
        typer.echo(f"RMS gravity-direction angle = {v.angle_rms_deg:.6g} deg")
    elif not math.isnan(v.angle_rms_deg):
        typer.echo("no motions between the evaluated rests")
    if mag_rec is not None and cal.magnetometer is not None:
        _validate_dip(cal.magnetometer, mag_rec, t, v)


def _validate_dip(mag: Any, rec: Any, t: Any, v: Any) -> None:
    """The dip at the held-out rests against the calibration's (needs the alignment)."""
    from imukit.calibrate.magnetometer.validation import dip_residuals

    if mag.alignment is None:
        typer.echo(
            "note: the magnetometer block has no alignment to the IMU: the dip at the rests "
            "is not validated (calibrate the magnetometer with the IMU)"
        )
        return
    if rec.t is None:
        typer.echo("note: the magnetometer has no time stamps: the dip is not validated")
        return
    tt = np.asarray(t, dtype=np.float64)
    times = np.column_stack([tt[v.rest_spans[:, 0]], tt[v.rest_spans[:, 1] - 1]])
    d = dip_residuals(mag, rec.t, rec.mag, times, v.rest_means, unit=rec.unit)
    for k, (r, n) in enumerate(zip(d.residuals, d.samples, strict=True)):
        if math.isfinite(r):
            typer.echo(
                f"  rest {k:3d}: dip {math.degrees(d.dips[k]):.4f} deg, residual "
                f"{math.degrees(r):+.4f} deg ({n} magnetometer samples)"
            )
        else:
            typer.echo(f"  rest {k:3d}: {n} magnetometer samples, too few for a dip")
    model = (
        ""
        if math.isnan(d.model)
        else f"; the World Magnetic Model's {math.degrees(d.model):.3f} deg"
    )
    used = int(np.isfinite(d.residuals).sum())
    typer.echo(
        f"magnetometer dip at {used} held-out rests: RMS residual {math.degrees(d.rms):.4g} deg "
        f"against the calibration's {math.degrees(d.expected):.4f} +/- "
        f"{math.degrees(d.expected_std):.4f} deg{model}"
    )


def _validate_magnetometer(
    mag: Any, recording: Path, time_unit: str | None, frac: float, mag_unit: str | None
) -> Any:
    """The magnetometer's held-out norm spread, when the recording has mx,my,mz; the
    magnetometer recording read (None when it has none).
    """
    from imukit.calibrate.magnetometer.validation import validate_magnetometer
    from imukit.io.magnetometer import file_has_magnetometer, read_magnetometer

    if not file_has_magnetometer(recording):
        typer.echo(
            f"note: {recording} has no magnetometer columns: the magnetometer is not validated"
        )
        return None
    try:
        rec = read_magnetometer(recording, unit=mag_unit, time_unit=time_unit)
        v = validate_magnetometer(mag, rec.mag, unit=rec.unit, start_fraction=frac)
    except ValueError as exc:
        fail(str(exc), EXIT_USAGE)
    err = (
        ""
        if math.isnan(v.norm_error)
        else f", mean norm {100 * v.norm_error:+.3f} % of the field's"
    )
    what = "norm" if v.measure == "norm" else f"{v.measure} (a level-turn calibration)"
    typer.echo(
        f"magnetometer: {v.samples} held-out samples, calibrated {what} spread (std/mean) "
        f"{v.spread:.4g} = {v.ratio:.3f} x its noise floor {v.floor:.4g}{err}; "
        f"{v.outliers} beyond 5 stds (disturbed)"
    )
    if math.isfinite(v.off_plane) and v.off_plane > OFF_PLANE:
        typer.echo(
            f"note: the held-out field along the turn axis spreads {v.off_plane:.3g} x the "
            "noise floor: the samples left the turn plane, where the level-turn fit does not "
            "determine the calibration (its null directions); calibrate on a session that "
            "turns through the sphere"
        )
    return rec
