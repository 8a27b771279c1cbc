"""``imukit calibrate field`` and ``imukit calibrate turns``.

``imukit calibrate field RECORDING.csv -o cal.json`` calibrates accelerometer and
gyroscope from a hand-held session (CSV ``t,ax,ay,az,gx,gy,gz``; the gyroscope
columns are optional) without known orientations: rests are found automatically,
units inferred, and the diagnostics say what the data can and cannot support.
``imukit calibrate turns`` is the known-angle (six positions + turns) protocol on
an imucal-style recording.
"""

# No ``from __future__ import annotations`` here: typer reads the commands'
# annotations at every run, and evaluated once at import (from the bytecode cache)
# they cost nothing then, where strings are compiled and evaluated each time (4 ms).
import dataclasses
import math
import warnings
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from imukit._arrays import FloatArray
from imukit.calibrate.field import (
    M_ENTRIES,
    FieldCalibration,
    FieldCalibrationError,
    calibrate_field,
)
from imukit.calibration.result import Calibration
from imukit.cli.groups import calibrate_app
from imukit.cli.options import finite, nonnegative, nonzero, positive
from imukit.cli.outputs import CalibrationOutputOption, check_outputs, write_calibration
from imukit.cli.recording_options import (
    AccelUnitOption,
    GyroUnitOption,
    RateOption,
    TimeUnitOption,
)
from imukit.cli.root import EXIT_DATA, EXIT_USAGE, fail, warn
from imukit.cli.site_options import GravityOption, HeightOption, LatitudeOption
from imukit.earth import local_gravity
from imukit.errors import ImukitError
from imukit.io.field import FieldRecording, read_field_recording


def read_recording(
    path: Path,
    *,
    rate: float | None = None,
    time_unit: str | None = None,
    unit_flags: bool = True,
    given: tuple[str, ...] = (),
) -> FieldRecording:
    """:func:`imukit.io.field.read_field_recording`, its notes printed as warnings (in
    the command line's words, as every command that reads a recording prints them).

    ``unit_flags`` False: the command has no ``--accel-unit``/``--gyro-unit`` (the
    calibration's raw unit decides), so the judged units' notes do not offer them.
    ``given``: the quantities whose unit flag the user gave (``"accel"``, ``"gyro"``):
    not judged, no "unit not given" note for them.
    """
    from imukit.units.judgement import override_hint

    rec = read_field_recording(path, rate=rate, time_unit=time_unit, given=given)
    for note in rec.notes:
        if not unit_flags:
            for q in ("accel", "gyro"):
                note = note.removesuffix(override_hint(q))
        warn(note)
    return rec


def _fmt(v: float, s: float) -> str:
    return f"{v:.9g} +/- {s:.2g}" if math.isfinite(s) else f"{v:.9g} +/- (unknown)"


def matrix_lines(
    cal: Calibration, name: str, free: list[tuple[int, int]] | None = None
) -> list[str]:
    """M and b of ``cal`` with their std (entries not in ``free`` are fixed by convention)."""
    lines = [
        f"{name}: raw = M z + b, M in {cal.output_unit} per {cal.input_unit}, "
        f"b in {cal.output_unit}"
    ]
    for i in range(3):
        cells = []
        for j in range(3):
            if free is not None and (i, j) not in free:
                cells.append("0 (convention)")
            else:
                cells.append(_fmt(cal.M[i, j], cal.std_M[i, j]))
        lines.append(
            f"  m_{i + 1}* = [{'; '.join(cells)}]   b_{i + 1} = {_fmt(cal.b[i], cal.std_b[i])}"
        )
    return lines


def print_matrix(cal: Calibration, name: str, free: list[tuple[int, int]] | None = None) -> None:
    """Print :func:`matrix_lines`."""
    typer.echo("\n".join(matrix_lines(cal, name, free)))


def _print_field(res: FieldCalibration) -> None:
    """The summary of a field calibration, written at once (one write, not one a line)."""
    st = res.statics
    lines = [
        f"rests: {st.count} (threshold {st.threshold:g} x initial-rest level); "
        f"saturated samples excluded: {st.n_saturated}; gaps: {len(st.gaps)}",
        *matrix_lines(res.accelerometer, "accelerometer", list(M_ENTRIES)),
        f"  gravity norm {res.accelerometer_fit.g:.6g} m/s^2; 3 rotations unobservable, fixed by "
        "convention (x along accel x, y in its xy plane)",
    ]
    if res.gyroscope is not None:
        lines += matrix_lines(res.gyroscope, "gyroscope")
        gs = res.g_sensitivity
        if gs is not None and gs.std is not None:
            lines.append(f"  g-sensitivity S_g ({gs.output_unit} per m/s^2):")
            for i in range(3):
                lines.append(
                    "    [" + "; ".join(_fmt(gs.S[i, j], gs.std[i, j]) for j in range(3)) + "]"
                )
    lines += _noise_lines(res)
    lines += _residual_lines(res)
    lines.append("diagnostics:")
    lines += [f"  {d}" for d in res.diagnostics]
    typer.echo("\n".join(lines))


def _noise_lines(res: FieldCalibration) -> list[str]:
    """What b is, where its std came from, and (with noise terms) the drift after an hour."""
    from imukit.calibrate.field.drift import drift_since

    src = res.noise
    where = (
        "the rests (white noise within them, drift from their scatter)"
        if src.source == "rests"
        else f"noise file {src.file}"
    )
    lines = [
        "biases: the mean bias over the recording; gyroscope b_g and S_g std (white noise, "
        f"drift, Earth rate) from {where}; accelerometer from its rests"
    ]
    gyro = res.gyroscope
    if src.gyroscope is not None and gyro is not None:
        gain = np.linalg.norm(gyro.M, axis=1)
        hour = drift_since(src.gyroscope, 3600.0) * gain
        lines.append(
            "  gyroscope bias drift 1 h after the session: +/- "
            + ", ".join(f"{v:.3g}" for v in hour)
            + f" {gyro.output_unit} (1 sigma, add to std_b in quadrature; imukit report)"
        )
    elif src.gyroscope is None:
        lines.append("  drift after the session: give --noise (imukit allan) to know it")
    return lines


def _residual_lines(res: FieldCalibration) -> list[str]:
    """Per rest: span, samples, |a| - g with its std; per motion: the direction error."""
    st, acc = res.statics, res.accelerometer_fit
    lines = ["residuals per rest (|a| - g, mm/s^2, and its std from the noise):"]
    for k, (span, e, s) in enumerate(
        zip(st.group_spans().tolist(), acc.norm_residuals, acc.norm_std, strict=True)
    ):
        lines.append(
            f"  rest {k:3d}  samples {span[0]:7d}-{span[1]:7d}  {1e3 * e:+8.3f} +/- {1e3 * s:.3f}"
        )
    if res.gyroscope_fit is not None:
        gy = res.gyroscope_fit
        lines.append("residuals per motion (gravity direction error, deg; angle turned, deg):")
        ang = np.degrees(np.linalg.norm(gy.motion_residuals, axis=1))
        for k, (span, a, turn) in enumerate(
            zip(gy.spans.tolist(), ang, np.degrees(gy.motion_angles), strict=True)
        ):
            lines.append(
                f"  motion {k:3d}  samples {span[0]:7d}-{span[1]:7d}  {a:8.4f}  {turn:6.1f}"
            )
    return lines


@calibrate_app.command("field")
def field(
    recording: Annotated[
        Path,
        typer.Argument(help="Hand-held session: CSV t,ax,ay,az,gx,gy,gz (the gyroscope optional)."),
    ],
    output: CalibrationOutputOption,
    accel_unit: AccelUnitOption = None,
    gyro_unit: GyroUnitOption = None,
    rate: RateOption = None,
    time_unit: TimeUnitOption = None,
    g: GravityOption = None,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    g_sensitivity: Annotated[
        bool,
        typer.Option(
            "--g-sensitivity/--no-g-sensitivity",
            help="Estimate the gyro g-sensitivity S_g when the rests determine it.",
        ),
    ] = True,
    initial_rest: Annotated[
        bool,
        typer.Option(
            "--initial-rest/--no-initial-rest", help="Require the recording to start at rest."
        ),
    ] = True,
    use_fraction: Annotated[
        float,
        typer.Option(
            help="Calibrate on this leading fraction of the recording (the rest is held out)."
        ),
    ] = 1.0,
    window: Annotated[float, typer.Option(help="Static-detection window [s].")] = 0.5,
    threshold_factor: Annotated[
        float, typer.Option(help="Static threshold, multiples of the initial-rest level.")
    ] = 10.0,
    min_rest: Annotated[float, typer.Option(help="Shortest rest [s].")] = 1.0,
    plot_statics: Annotated[
        Path | None, typer.Option(help="Write the static-interval plot (PNG).")
    ] = None,
    plot_residuals: Annotated[
        Path | None, typer.Option(help="Write the residual plot (PNG).")
    ] = None,
    mag_unit: Annotated[
        str | None,
        typer.Option(help="Unit of the mx,my,mz columns (T, mT, uT, nT, G, mG, counts)."),
    ] = None,
    field_norm: Annotated[
        float | None, typer.Option(help="Magnetometer: the field's magnitude, uT.")
    ] = None,
    longitude: Annotated[
        float | None,
        typer.Option(help="Longitude, deg (the World Magnetic Model, with --latitude)."),
    ] = None,
    date: Annotated[
        str | None, typer.Option(help="Date of the session, YYYY-MM-DD (World Magnetic Model).")
    ] = None,
    noise: Annotated[
        Path | None,
        typer.Option(
            "--noise",
            help="Noise file (imukit allan on a static recording of this IMU): the gyroscope "
            "bias and S_g std from its terms (white noise and drift) instead of the rests.",
        ),
    ] = None,
) -> None:
    """Calibrate accelerometer, gyroscope (and magnetometer: mx,my,mz columns) from a session.

    A hand-held session without known orientations.
    """
    noise_file = None
    if noise is not None:
        from imukit.noise.noise_file import NoiseFileError, load_noise

        try:
            noise_file = load_noise(noise)
        except (OSError, NoiseFileError, ValueError) as exc:
            fail(f"--noise {noise}: {exc}", EXIT_USAGE)
    check_outputs(
        {"-o": output, "--plot-statics": plot_statics, "--plot-residuals": plot_residuals},
        [recording, noise],
        plots=["--plot-statics", "--plot-residuals"],
    )
    for flag, value in (("--window", window), ("--threshold-factor", threshold_factor)):
        positive(flag, value)
    positive("--field-norm", field_norm, "uT")  # the magnetometer's, checked before any work
    finite("--longitude", longitude, "deg")
    nonnegative("--min-rest", min_rest, "s")
    if not 0.1 <= use_fraction <= 1.0:
        fail(f"--use-fraction must be in [0.1, 1]; got {use_fraction}", EXIT_USAGE)
    given = tuple(q for q, u in (("accel", accel_unit), ("gyro", gyro_unit)) if u is not None)
    rec = read_recording(recording, rate=rate, time_unit=time_unit, given=given)
    t, accel, gyro = rec.t, rec.accel, rec.gyro
    gnorm = local_gravity(g, latitude=latitude, height=height)
    if gyro is None:  # an accelerometer-only file is legal, but the user should know
        typer.echo(
            f"imukit: warning: {recording} has no gyroscope columns (gx, gy, gz): "
            "calibrating the accelerometer only",
            err=True,
        )
    n = max(round(use_fraction * len(t)), 2)
    t, accel = t[:n], accel[:n]
    gyro = None if gyro is None else gyro[:n]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = calibrate_field(
                t,
                accel,
                gyro,
                g=gnorm,
                latitude=latitude,
                height=height,
                gyro_unit=None if gyro_unit in (None, "counts") else gyro_unit,
                g_sensitivity=g_sensitivity,
                require_initial_rest=initial_rest,
                source=str(recording),
                noise=noise_file,
                static_options={
                    "window": window,
                    "threshold_factor": threshold_factor,
                    "min_rest": min_rest,
                },
            )
    except FieldCalibrationError as exc:
        if plot_statics is not None:  # a refused fit is when the picture of the rests helps
            _refused_statics_plot(
                t,
                accel,
                gyro,
                plot_statics,
                {"window": window, "threshold_factor": threshold_factor, "min_rest": min_rest},
            )
        fail(str(exc) + _six_position_hint(t, accel, gyro), EXIT_DATA)
    if noise is not None:  # the provenance names the file the terms were read from
        res = dataclasses.replace(res, noise=dataclasses.replace(res.noise, file=str(noise)))
    if accel_unit is not None and accel_unit != res.accelerometer_fit.raw_unit:
        typer.echo(
            f"warning: --accel-unit {accel_unit} but the data look like "
            f"{res.accelerometer_fit.raw_unit} "
            f"({res.accelerometer_fit.unit_message})",
            err=True,
        )
    gfit = res.gyroscope_fit
    if gyro_unit is not None and gfit is not None and gyro_unit != gfit.raw_unit:
        typer.echo(f"warning: --gyro-unit {gyro_unit}: {gfit.unit_message}", err=True)
    _print_field(res)
    _plots(t, accel, res, plot_statics, plot_residuals)
    out = res.to_file(rec.temperature_summary())
    from imukit.io.magnetometer import file_has_magnetometer

    if file_has_magnetometer(recording):
        out = _with_magnetometer(
            out,
            res,
            recording,
            t,
            accel,
            gyro,
            mag_unit,
            time_unit,
            (field_norm, latitude, longitude, height, date),
            until=float(t[-1]) if use_fraction < 1.0 else None,
        )
    write_calibration(out, output)


def _with_magnetometer(
    out: Any,
    res: FieldCalibration,
    recording: Path,
    t: FloatArray,
    accel: FloatArray,
    gyro: FloatArray | None,
    mag_unit: str | None,
    time_unit: str | None,
    site: tuple[Any, ...],
    *,
    until: float | None = None,
) -> Any:
    """The file with the recording's magnetometer, aligned to the IMU when it has a gyro
    (the samples up to ``until`` s only, when the IMU's fit stops there).
    """
    import dataclasses

    from imukit.cli.calibrate_magnetometer import (
        earth_field,
        imu_rests_of,
        print_magnetometer,
        run_magnetometer,
    )

    earth = earth_field(*site)
    imu = None if gyro is None else imu_rests_of(t, accel, gyro, out, res.statics.intervals)
    cal, prov = run_magnetometer(
        recording, mag_unit=mag_unit, time_unit=time_unit, earth=earth, imu=imu, until=until
    )
    print_magnetometer(cal)
    return dataclasses.replace(out, magnetometer=cal, magnetometer_provenance=prov)


def _six_position_hint(t: FloatArray, accel: FloatArray, gyro: FloatArray | None) -> str:
    """When the rests are the axis-aligned faces of the known-angle protocol, say which
    command calibrates such a recording (the orientation-free fit needs many poses).
    """
    from imukit.statics import static_intervals

    try:
        rests = static_intervals(t, accel, gyro)
    except ImukitError:
        return ""
    faces = set()
    for s, e in rests.intervals:
        u = accel[s : e + 1].mean(axis=0)
        norm = float(np.linalg.norm(u))
        if not norm > 0:
            continue
        k = int(np.argmax(np.abs(u)))
        if abs(u[k]) / norm > math.cos(math.radians(15)):  # within 15 deg of an axis
            faces.add((k, bool(u[k] > 0)))
    if len(faces) < 5:
        return ""
    return (
        f". The rests look like the six axis-aligned positions ({len(faces)} of 6 faces) of "
        "the known-angle protocol: calibrate such a recording with `imukit calibrate turns`"
    )


def _refused_statics_plot(
    t: FloatArray,
    accel: FloatArray,
    gyro: FloatArray | None,
    png: Path,
    options: dict[str, float | None],
) -> None:
    """The rests found, drawn when the fit was refused (they show why: too few, too short)."""
    from imukit.field_plots import plot_static_intervals
    from imukit.statics import static_intervals

    try:
        rests = static_intervals(
            t, accel, gyro, **{k: v for k, v in options.items() if v is not None}
        )
        plot_static_intervals(t, accel, rests, png)
    except (ImportError, OSError, ValueError) as exc:
        typer.echo(f"imukit: note: the static-interval plot could not be drawn: {exc}", err=True)
        return
    typer.echo(f"wrote {png} ({rests.count} rests found: the fit was refused, see below)", err=True)


def _plots(
    t: FloatArray,
    accel: FloatArray,
    res: FieldCalibration,
    statics_png: Path | None,
    resid_png: Path | None,
) -> None:
    if statics_png is None and resid_png is None:
        return
    from imukit.field_plots import plot_field_residuals, plot_static_intervals

    try:
        if statics_png is not None:
            plot_static_intervals(t, accel, res.statics, statics_png)
            typer.echo(f"wrote {statics_png}")
        if resid_png is not None:
            plot_field_residuals(res, resid_png)
            typer.echo(f"wrote {resid_png}")
    except (ImportError, OSError) as exc:
        fail(f"cannot write the plot: {exc}", EXIT_USAGE)


@calibrate_app.command("turns")
def turns(
    recording: Annotated[
        Path,
        typer.Argument(
            help="imucal recording: continuous (with --sections) or annotated (a part column).",
        ),
    ],
    output: CalibrationOutputOption,
    sections: Annotated[
        Path | None,
        typer.Option(help="JSON section list {part: {start, end}} for a continuous recording."),
    ] = None,
    rate: RateOption = None,
    g: GravityOption = None,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    angle: Annotated[
        float,
        typer.Option(help="Known turn angle [deg] (the imucal protocol turns clockwise: -360)."),
    ] = -360.0,
    angle_std: Annotated[
        float,
        typer.Option(
            help="Standard uncertainty of each turn angle [deg] (a hand turn back to a mark: "
            "2; 0 only for an exact angle, a dividing head or a rate table)."
        ),
    ] = 2.0,
    gyro_unit: GyroUnitOption = None,
    g_sensitivity: Annotated[
        bool,
        typer.Option(
            "--g-sensitivity/--no-g-sensitivity", help="Estimate S_g from the six positions."
        ),
    ] = True,
) -> None:
    """Known-angle protocol: six static positions and a turn about each axis."""
    check_outputs({"-o": output}, [recording, sections])
    nonzero("--angle", angle, "deg")
    if rate is None:  # no default: a guessed rate scales the gyro's M by the error
        fail(
            f"{recording}: give --rate (Hz): the recording numbers its samples but has no "
            "time stamps, and the gyroscope's scale factor is only as right as the rate"
        )
    nonnegative("--angle-std", angle_std, "deg")
    # here, not at the top: the known-angle fit needs least squares (scipy), the field fit not
    from imukit.calibrate.turns import (
        calibrate_turns,
        read_annotated_session,
        read_ferraris_session,
    )

    try:
        if sections is not None:
            session = read_ferraris_session(recording, sections, rate_hz=rate)
        else:
            session = read_annotated_session(recording, rate_hz=rate)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = calibrate_turns(
                session,
                g=local_gravity(g, latitude=latitude, height=height),
                angle_deg=angle,
                angle_std_deg=angle_std,
                gyro_unit=None if gyro_unit == "counts" else gyro_unit,
                g_sensitivity=g_sensitivity,
            )
    except KeyError as exc:
        fail(str(exc), EXIT_USAGE)
    print_matrix(res.accelerometer, "accelerometer")
    typer.echo(
        "  calibrated static norms: "
        + ", ".join(f"{k} {v:.4f}" for k, v in res.static_norms.items())
    )
    for m in res.accelerometer_messages:
        typer.echo(f"  {m}")
    print_matrix(res.gyroscope, "gyroscope")
    for m in res.gyroscope_messages:
        typer.echo(f"  {m}")
    write_calibration(res.to_file(), output)
