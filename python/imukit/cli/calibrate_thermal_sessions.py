"""``imukit calibrate thermal-sessions``: calibrations made at several temperatures
combined by their covariances into M(T), b(T) (:func:`imukit.thermal.sessions.combine_sessions`),
for the accelerometer, gyroscope and magnetometer (its block through
:func:`imukit.thermal.sessions.magnetometer_rows`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer

from imukit.cli.calibrate_thermal import ThermalKind, _fmt, reference_covariance
from imukit.cli.groups import calibrate_app
from imukit.cli.options import finite, numbers
from imukit.cli.outputs import CalibrationOutputOption, check_outputs, write_calibration
from imukit.cli.root import EXIT_DATA, EXIT_USAGE, fail, read_calibration
from imukit.errors import ImukitError, MismatchError

if TYPE_CHECKING:
    from imukit.calibration.result import ImuCalibration


def _session(cal: ImuCalibration, kind: str) -> Any:
    """One file's calibration of ``kind`` as :func:`combine_sessions` takes it (the
    magnetometer block in the layout of a kind's: :func:`magnetometer_rows`).
    """
    if kind != "magnetometer":
        return cal[kind]
    from imukit.thermal.sessions import magnetometer_rows

    return magnetometer_rows(cal.magnetometer)


@calibrate_app.command("thermal-sessions")
def thermal_sessions(
    calibrations: Annotated[
        list[Path], typer.Argument(help="Calibration files made at different temperatures.")
    ],
    output: CalibrationOutputOption,
    kind: Annotated[ThermalKind, typer.Option("--kind", help="Sensor kind(s).")] = (
        ThermalKind.both
    ),
    order: Annotated[int, typer.Option("--order", min=0, help="Degree of b(T).")] = 1,
    scale_order: Annotated[int, typer.Option("--scale-order", min=0, help="Degree of M(T).")] = 1,
    reference: Annotated[
        float | None, typer.Option("--reference", help="T_0 [degC] (default: middle).")
    ] = None,
    temperatures: Annotated[
        str | None,
        typer.Option(
            "--temperatures",
            help="Comma list of the sessions' temperatures [degC] (default: the "
            "session_temperature block calibrate field writes).",
        ),
    ] = None,
) -> None:
    """Combine calibrations at several temperatures by their covariances into M(T), b(T).

    The magnetometer (--kind magnetometer, or by default when every file has a
    magnetometer block): its hard iron b(T) and soft iron M(T), sphere frame, from
    full-sphere calibrations; the alignment is the session's nearest T_0.
    """
    from imukit.calibration.file import SESSION_TEMPERATURE_BLOCK
    from imukit.calibration.result import ImuCalibration
    from imukit.thermal.sessions import combine_sessions, magnetometer_at

    check_outputs({"-o": output}, calibrations)
    finite("--reference", reference, "deg C")
    cals = [read_calibration(p) for p in calibrations]
    if temperatures is not None:
        temps = numbers("--temperatures", temperatures)
        if len(temps) != len(cals):
            fail(f"--temperatures has {len(temps)} values for {len(cals)} calibrations")
    else:
        temps = []
        for p, c in zip(calibrations, cals, strict=True):
            block = c.extra.get(SESSION_TEMPERATURE_BLOCK)
            mean = block.get("mean") if isinstance(block, dict) else None
            if mean is None:
                fail(f"{p} states no session temperature: give --temperatures")
            if isinstance(mean, bool) or not isinstance(mean, int | float):
                fail(
                    f"{p}: its session_temperature mean {mean!r} is not a number (degC): "
                    "give --temperatures"
                )
            temps.append(float(mean))
    kinds = ["accelerometer", "gyroscope"] if kind is ThermalKind.both else [kind.value]
    kinds = [k for k in kinds if k != "magnetometer" and all(k in c.kinds for c in cals)]
    with_mag = all(c.magnetometer is not None for c in cals)
    if kind is ThermalKind.magnetometer and not with_mag:
        lacking = [
            str(p) for p, c in zip(calibrations, cals, strict=True) if c.magnetometer is None
        ]
        fail(
            f"--kind magnetometer: no magnetometer block in {', '.join(lacking)} "
            "(calibrate each session with imukit calibrate magnetometer or field)"
        )
    if with_mag and kind in (ThermalKind.both, ThermalKind.magnetometer):
        kinds.append("magnetometer")  # by default when every file has one, as the others
    if not kinds:
        fail("the calibrations share no sensor kind")
    models = {}
    for k in kinds:
        try:
            fit = combine_sessions(
                [_session(c, k) for c in cals],
                temps,
                order=order,
                scale_order=scale_order,
                reference=reference,
            )
        except ImukitError as exc:  # a unit mismatch is the usage's; the rest the data's
            if k == "magnetometer" and kind is ThermalKind.both:
                # asked for by default, not by name: the IMU's models are still made
                typer.echo(f"imukit: note: magnetometer not combined: {exc}", err=True)
                continue
            fail(f"{k}: {exc}", EXIT_USAGE if isinstance(exc, MismatchError) else EXIT_DATA)
        m = fit.model
        typer.echo(
            f"{k}: {len(cals)} sessions at {', '.join(f'{x:.4g}' for x in temps)} deg C, "
            f"T_0 = {m.reference:.4g}; chi2 {fit.chi2:.4g} for {fit.dof} dof"
        )
        std = m.std
        assert std is not None
        n = m.n_sensors
        for j in range(1, m.bias_order + 1):
            vals = ", ".join(_fmt(float(m.bias[j, i]), float(std[j * n + i])) for i in range(n))
            per = "degC" if j == 1 else f"degC^{j}"
            typer.echo(f"  b_{j} [{_session(cals[0], k).output_unit}/{per}]: {vals}")
        if k == "magnetometer":
            for j in range(1, m.scale_order + 1):
                per = "degC" if j == 1 else f"degC^{j}"
                idx = n * (m.bias_order + 1) + j * 3 * n
                vals = ", ".join(
                    _fmt(float(m.matrix[j, r, c]), float(std[idx + 3 * r + c]))
                    for r in range(3)
                    for c in range(r, 3)
                )
                typer.echo(f"  M_{j} (11, 12, 13, 22, 23, 33) [1/{per}]: {vals}")
        for note in fit.notes:
            typer.echo(f"imukit: note: {note}", err=True)
        models[k] = m
    typer.echo("  note: these models carry no per-sample residual figures (made from calibrations)")
    from imukit.calibration.temperature import ThermalRecord

    records = {}
    for k, m in models.items():
        nan = np.full(m.n_sensors, np.nan)
        records[k] = ThermalRecord(
            model=m,
            sigma=nan,
            residual_rms=nan,
            residual_worst=nan,
            band_residual_rms=nan,
            band_residual_worst=nan,
            tau_std=None,
            hysteresis_difference=nan,
            hysteresis_std=nan,
            undetermined=(),
            notes=("combined from calibrations at several temperatures",),
            n_samples=0,
            weighting="covariance",
        )
    from dataclasses import replace

    at_ref = {}
    nearest = {
        k: cals[int(np.argmin(np.abs(np.asarray(temps) - m.reference)))] for k, m in models.items()
    }
    for k, m in models.items():
        if k == "magnetometer":
            theta0 = np.column_stack([m.matrix[0], m.bias[0]]).ravel()
            at_ref[k] = magnetometer_at(nearest[k].magnetometer, theta0, reference_covariance(m))
            continue
        base = nearest[k][k]
        at_ref[k] = replace(
            base,
            M=np.asarray(m.matrix[0]),
            b=np.asarray(m.bias[0]),
            covariance=reference_covariance(m),
            residuals=np.zeros((0, m.n_sensors)),
            residual_rms=np.full(m.n_sensors, math.nan),
            method="thermal-sessions",
        )
    cal = ImuCalibration(
        accelerometer=at_ref.get("accelerometer"),
        gyroscope=at_ref.get("gyroscope"),
        temperature=records,
        magnetometer=at_ref.get("magnetometer"),
        magnetometer_provenance=(
            {
                **(nearest["magnetometer"].magnetometer_provenance or {}),
                "method": "thermal-sessions",
            }
            if "magnetometer" in at_ref
            else None
        ),
    )
    if output is not None:
        write_calibration(cal, output)
