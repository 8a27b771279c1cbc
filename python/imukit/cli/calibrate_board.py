"""``imukit calibrate board REC -o board.json``: a board of k IMUs calibrated as
one cluster from a hand-held session (:func:`imukit.redundancy.board.calibrate_board`).

The recording holds 3k accelerometer columns and 3k gyroscope columns, IMU by
IMU (CSV ``t,a1..aN,g1..gN`` as ``imukit simulate --layout triads:K`` writes).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from imukit.cli.groups import calibrate_app
from imukit.cli.outputs import CalibrationOutputOption, check_outputs, write_calibration
from imukit.cli.recording_options import ImusOption, read_imus
from imukit.cli.root import EXIT_USAGE, fail, warn
from imukit.cli.site_options import HeightOption, LatitudeOption


@calibrate_app.command("board")
def board(
    recording: Annotated[
        Path, typer.Argument(help="Hand-held session of the board: t, a1..aN, g1..gN (N = 3k).")
    ],
    output: CalibrationOutputOption,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    imus: ImusOption = False,
) -> None:
    """Field-calibrate a board of several IMUs as one cluster per kind."""
    from imukit.io import read
    from imukit.redundancy.board import calibrate_board

    check_outputs({"-o": output}, [recording])
    ulog = recording.suffix.lower() == ".ulg"
    rec = read_imus(recording) if imus else read(recording)
    if ulog and not imus:
        fail(
            f"{recording}: a ULog is read as sensor_combined, one IMU; pass --imus to take "
            "every sensor_accel / sensor_gyro instance as one IMU of the board",
            EXIT_USAGE,
        )
    if rec.accel is None or rec.t is None:
        fail(f"{recording}: a board calibration needs time and accelerometer columns")
    if rec.accel.shape[1] % 3 or rec.accel.shape[1] < 6:
        fail(
            f"{recording}: {rec.accel.shape[1]} accelerometer columns; a board needs 3 per IMU "
            "and at least 2 IMUs"
        )
    if rec.gyro is not None and rec.gyro.shape != rec.accel.shape:
        fail(
            f"{recording}: {rec.accel.shape[1]} accelerometer and {rec.gyro.shape[1]} gyroscope "
            "columns: a board has as many of each"
        )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = calibrate_board(rec.t, rec.accel, rec.gyro, latitude=latitude, height=height)
    for w in {str(w.message) for w in caught}:
        warn(w)
    k = res.rotations.shape[0]
    typer.echo(f"board of {k} IMUs, body frame = IMU 0's accelerometer frame")
    for i in range(1, k):
        angle = np.degrees(np.arccos(np.clip((np.trace(res.rotations[i]) - 1) / 2, -1, 1)))
        typer.echo(
            f"  IMU {i}: turned {angle:.3f} deg from IMU 0; aligned rests differ by "
            f"{np.degrees(res.rotation_residual_rad[i]) * 3600:.1f} arcsec RMS"
        )
    write_calibration(
        res.to_file(),
        output,
        f" ({3 * k} accelerometers" + (f", {3 * k} gyroscopes)" if res.gyroscope else ")"),
    )
