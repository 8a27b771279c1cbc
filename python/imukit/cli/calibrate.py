"""``imukit calibrate``: calibration commands.

``imukit calibrate pairs PAIRS.csv --kind accelerometer -o cal.json`` fits
``z_out = M z_in + b`` to known-input pairs (CSV columns ``in_x,in_y,in_z,
out_1..out_N``, optional ``condition`` grouping raw samples of one condition)
by least squares (or the Kalman filter with ``--method kalman``), prints the
parameters with their std and the residual table, and writes the calibration
file. Other calibration commands register on :data:`calibrate_app`.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import replace
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from imukit._arrays import FloatArray
from imukit.calibrate.errors import CalibrationWarning
from imukit.calibration.result import DEFAULT_UNITS, Calibration
from imukit.cli.groups import calibrate_app
from imukit.cli.options import finite, nonnegative, positive
from imukit.cli.outputs import CalibrationOutputOption, check_outputs, write_calibration
from imukit.cli.root import EXIT_DATA, EXIT_USAGE, fail, warn
from imukit.errors import NotDeterminedError
from imukit.io.csv import read_pairs
from imukit.units import (
    ACCEL_SI,
    ACCEL_UNITS,
    GYRO_SI,
    GYRO_UNITS,
    RAW_NORM,
    are_whole_numbers,
    likely_accel_unit,
    likely_gyro_unit,
)


class Kind(StrEnum):
    """Sensor kind."""

    accelerometer = "accelerometer"
    gyroscope = "gyroscope"


class Method(StrEnum):
    """Estimator."""

    least_squares = "least-squares"
    kalman = "kalman"


class SigmaFrom(StrEnum):
    """Where the least-squares noise estimate comes from."""

    samples = "samples"
    conditions = "conditions"


def _unit(flag: str, unit: str, *, must_know: bool) -> tuple[str, float]:
    """(SI unit, factor to it) of an accelerometer or gyro unit; others are kept as given."""
    for si_name, factors in ((ACCEL_SI, ACCEL_UNITS), (GYRO_SI, GYRO_UNITS)):
        if unit in factors:
            return si_name, factors[unit]
    if must_know:
        fail(f"{flag} {unit!r} is not one of {', '.join((*ACCEL_UNITS, *GYRO_UNITS))}", EXIT_USAGE)
    return unit, 1.0


def _check_input_units(kind: str, z_in: FloatArray, unit: str) -> None:
    """Refuse known inputs that look like g or deg/s (the judgement: :mod:`imukit.units`)."""
    norms = np.linalg.norm(z_in, axis=1)
    if kind == "accelerometer" and unit == "m/s^2":
        likely, why = likely_accel_unit(norms)
        if likely == "g":
            fail(
                f"the known inputs have norms near 1 ({why}): that looks like g units, not "
                "m/s^2; pass --input-unit g",
                EXIT_USAGE,
            )
    if kind == "gyroscope" and unit == "rad/s":
        likely, why = likely_gyro_unit(norms, context="table")
        if likely == "deg/s":
            fail(f"known rates look like deg/s ({why}); pass --input-unit deg/s", EXIT_USAGE)


def _check_given_units(
    kind: str, z_in: FloatArray, z_out: FloatArray, input_unit: str | None, output_unit: str | None
) -> None:
    """Say when the data contradict a unit given by flag (before any conversion)."""
    if kind != "accelerometer":
        return
    if input_unit in ("g", "m/s^2"):
        likely, why = likely_accel_unit(np.linalg.norm(z_in, axis=1))
        if likely is not None and likely != input_unit:
            fail(
                f"--input-unit {input_unit}, but the known inputs look like {likely} ({why}); "
                f"pass --input-unit {likely}",
                EXIT_USAGE,
            )
    if output_unit in ("g", "m/s^2") and z_out.shape[1] == 3:
        likely, why = likely_accel_unit(np.linalg.norm(z_out, axis=1))
        if likely != output_unit:
            looks = likely or "neither g nor m/s^2 (raw counts?)"
            typer.echo(
                f"imukit: warning: --output-unit {output_unit}, but the outputs look like "
                f"{looks} ({why}); the calibration file will state {output_unit}",
                err=True,
            )


def _fmt(value: float, std: float) -> str:
    if not math.isfinite(std):
        return f"{value:.9g} +/- (unknown)"
    return f"{value:.9g} +/- {std:.2g}"


def print_calibration(cal: Calibration, labels: list[str] | None, z_in: FloatArray) -> None:
    """Print parameters with std, quality figures and the residual table."""
    echo = typer.echo
    echo(f"{cal.kind} calibration, {cal.method}: z_out = M z_in + b (raw from true)")
    echo(f"  input unit {cal.input_unit}, output unit {cal.output_unit}, frame {cal.frame}")
    echo("parameters (std):")
    for i in range(cal.n_sensors):
        for j in range(3):
            echo(f"  m_{i + 1}{j + 1} = {_fmt(cal.M[i, j], cal.std_M[i, j])}")
        echo(f"  b_{i + 1}  = {_fmt(cal.b[i], cal.std_b[i])}")
    if cal.sensor_terms is not None:
        echo("sensor-level terms (std):")
        for i, t in enumerate(cal.sensor_terms):
            for name in t.fitted:
                echo(f"  {name}_{i + 1} = {_fmt(getattr(t, name), getattr(t, name + '_std'))}")
    sig = ", ".join(f"{s:.4g}" for s in cal.sigma)
    echo(f"sigma ({'given' if cal.sigma_given else 'estimated'}): [{sig}] {cal.output_unit}")
    echo(f"dof {cal.dof}, condition number {cal.condition_number:.4g}, rows {cal.n_rows}")
    if cal.downweighted:
        # Without a condition column the labels are 0-based row indices; the table is 1-based.
        flagged = (
            list(cal.downweighted)
            if labels is not None
            else [f"row {int(x) + 1}" for x in cal.downweighted]
        )
        echo(f"down-weighted by the robust fit: {', '.join(flagged)}")
    res = cal.residuals
    heads = [f"{f'res_{i + 1}':>11s}" for i in range(cal.n_sensors)]
    ins = [f"{c:>10s}" for c in ("in_x", "in_y", "in_z")]
    if labels is not None:
        echo("residuals per condition (mean, output units):")
        echo("  " + " ".join(["condition".ljust(12), "n".rjust(7), *ins, *heads]))
        order: dict[str, list[int]] = {}
        for k, lab in enumerate(labels):
            order.setdefault(lab, []).append(k)
        for lab, rows in order.items():
            mean = res[rows].mean(axis=0)
            zin = z_in[rows[0]]
            cells = [f"{v:10.5g}" for v in zin] + [f"{v:11.3e}" for v in mean]
            echo("  " + " ".join([lab[:12].ljust(12), str(len(rows)).rjust(7), *cells]))
    else:
        shown = min(len(res), 50)
        echo(f"residuals (output units){'' if shown == len(res) else f', first {shown} rows'}:")
        echo("  " + " ".join(["row".rjust(6), *ins, *heads]))
        for k in range(shown):
            cells = [f"{v:10.5g}" for v in z_in[k]] + [f"{v:11.3e}" for v in res[k]]
            echo("  " + " ".join([str(k + 1).rjust(6), *cells]))
    rms = ", ".join(f"{v:.4g}" for v in cal.residual_rms)
    echo(f"residual RMS: [{rms}] {cal.output_unit}")


@calibrate_app.command("pairs")
def pairs(
    pairs_csv: Annotated[
        Path,
        typer.Argument(
            metavar="pairs",
            help="CSV with columns in_x,in_y,in_z,out_1..out_N and optionally condition.",
        ),
    ],
    output: CalibrationOutputOption,
    kind: Annotated[Kind, typer.Option("--kind", help="Sensor kind.")] = Kind.accelerometer,
    input_unit: Annotated[
        str | None,
        typer.Option(
            "--input-unit",
            help=f"Unit of in_x..in_z: {', '.join((*ACCEL_UNITS, *GYRO_UNITS))} (default SI of the "
            "kind); converted to SI.",
        ),
    ] = None,
    output_unit: Annotated[
        str | None,
        typer.Option(
            "--output-unit",
            help="Unit of out_1..out_N (default SI of the kind). Units listed for "
            "--input-unit are converted to SI; anything else (counts, V) is kept as is.",
        ),
    ] = None,
    method: Annotated[Method, typer.Option("--method", help="Estimator.")] = (Method.least_squares),
    sigma: Annotated[
        float | None,
        typer.Option("--sigma", help="Known output noise std per row (output units)."),
    ] = None,
    robust: Annotated[
        bool, typer.Option("--robust", help="Huber M-estimator (down-weights outliers).")
    ] = False,
    sensor_terms: Annotated[
        str | None,
        typer.Option(
            "--sensor-terms",
            help="Comma list of sensor-level terms to fit: asymmetry,k2,k3,dead_zone,quantum.",
        ),
    ] = None,
    sigma_from: Annotated[
        SigmaFrom,
        typer.Option(
            "--sigma-from",
            help="Estimate the noise from every sample (white noise) or from the scatter "
            "of the condition means (honest when the noise is correlated within a "
            "condition, e.g. MEMS bias instability over a static position).",
        ),
    ] = SigmaFrom.samples,
    process_std: Annotated[
        float | None,
        typer.Option("--process-std", help="Kalman: parameter random-walk std per step."),
    ] = None,
    temperature_column: Annotated[
        str | None,
        typer.Option(
            "--temperature-column",
            help="Temperature [degC] column: fit M(T), b(T) (imukit calibrate thermal's model).",
        ),
    ] = None,
    order: Annotated[
        int, typer.Option("--order", min=0, help="With temperature: degree of b(T).")
    ] = 3,
    scale_order: Annotated[
        int, typer.Option("--scale-order", min=0, help="With temperature: degree of M(T).")
    ] = 1,
    reference: Annotated[
        float | None, typer.Option("--reference", help="With temperature: T_0 [degC].")
    ] = None,
) -> None:
    """Fit z_out = M z_in + b to known-input pairs; print parameters, std and residuals."""
    check_outputs({"-o": output}, [pairs_csv])
    positive("--sigma", sigma)
    nonnegative("--process-std", process_std)
    finite("--reference", reference, "deg C")
    k = kind.value
    in_unit, in_factor = _unit("--input-unit", input_unit or DEFAULT_UNITS[k], must_know=True)
    if in_unit != DEFAULT_UNITS[k]:
        fail(f"--input-unit {input_unit} is not a {k} unit", EXIT_USAGE)
    out_unit, out_factor = _unit("--output-unit", output_unit or DEFAULT_UNITS[k], must_know=False)
    pairs = read_pairs(pairs_csv)
    z_in, z_out, labels, raw = pairs.z_in, pairs.z_out, pairs.condition, pairs.raw
    flat = [
        j + 1 for j in range(z_out.shape[1]) if np.nanmax(z_out[:, j]) == np.nanmin(z_out[:, j])
    ]
    centred = z_in - np.nanmean(z_in, axis=0)
    if flat and np.linalg.matrix_rank(np.nan_to_num(centred)) == 3:
        # inputs in every direction and a sensor that reads the same for all: M = 0
        fail(
            f"{pairs_csv}: out_{', out_'.join(map(str, flat))} read the same value in every row "
            "whatever the input: the sensor did not respond (or the column is wrong); "
            "there is nothing to calibrate",
            EXIT_DATA,
        )
    if (
        output_unit is None
        and are_whole_numbers(z_out)
        and float(np.nanmax(np.abs(z_out))) > RAW_NORM
    ):
        # Raw ADC codes labelled m/s^2 would make a calibration file that lies
        # about its units; the values are used as they are either way.
        out_unit, out_factor = "counts", 1.0
        typer.echo(
            f"imukit: note: --output-unit not given and out_1..out_{z_out.shape[1]} are whole "
            f"numbers up to {np.nanmax(np.abs(z_out)):.6g}: taken as raw counts (pass "
            f"--output-unit {DEFAULT_UNITS[k]} if they are not)",
            err=True,
        )
    _check_given_units(k, z_in, z_out, input_unit, output_unit)
    z_in = z_in * in_factor
    z_out = z_out * out_factor
    _check_input_units(k, z_in, in_unit)
    if temperature_column is not None:
        from imukit.cli.calibrate_thermal import pairs_with_temperature

        pairs_with_temperature(
            pairs_csv,
            z_in,
            z_out,
            k,
            in_unit,
            out_unit,
            raw,
            output,
            column=temperature_column,
            order=order,
            scale_order=scale_order,
            reference=reference,
        )
        return
    terms = [t.strip() for t in sensor_terms.split(",") if t.strip()] if sensor_terms else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        try:
            cal = _estimate(
                method,
                z_in,
                z_out,
                labels,
                k,
                in_unit,
                out_unit,
                sigma,
                robust,
                terms,
                process_std,
                sigma_from.value,
            )
        except NotDeterminedError as exc:
            fail(f"the data cannot determine the parameters: {exc}", EXIT_DATA)
    for w in caught:
        warn(w.message)
    cal = replace(
        cal,
        provenance=replace(
            cal.provenance,
            input_sha256=hashlib.sha256(raw).hexdigest(),
            source=pairs_csv.name,
        ),
    )
    print_calibration(cal, labels, z_in)
    write_calibration(cal, output)


def _estimate(
    method: Method,
    z_in: FloatArray,
    z_out: FloatArray,
    labels: list[str] | None,
    kind: str,
    in_unit: str,
    out_unit: str,
    sigma: float | None,
    robust: bool,
    terms: list[str] | None,
    process_std: float | None,
    sigma_from: str = "samples",
) -> Calibration:
    if method is Method.least_squares:
        from imukit.calibrate.least_squares import least_squares

        return least_squares(
            z_in,
            z_out,
            sigma=sigma,
            robust=robust,
            condition=labels,
            sensor_terms=terms,
            kind=kind,
            input_unit=in_unit,
            output_unit=out_unit,
            sigma_from=sigma_from,
        )
    try:
        from imukit.calibrate import kalman
    except ImportError:
        fail("the kalman method is not available in this build", EXIT_USAGE)
    if robust or terms:
        fail("--robust and --sensor-terms go with --method least-squares", EXIT_USAGE)
    opts: dict[str, Any] = {}
    if sigma is not None:
        opts["sigma"] = sigma
    if process_std is not None:
        opts["process_std"] = process_std
    cal = kalman(z_in, z_out, kind=kind, input_unit=in_unit, output_unit=out_unit, **opts)
    if not isinstance(cal, Calibration):
        fail("the kalman method returned no Calibration", EXIT_USAGE)
    return cal
