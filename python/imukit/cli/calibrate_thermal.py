"""``imukit calibrate thermal``: bias change with temperature from a static run.

``imukit calibrate thermal REC -o thermal.json [--kind accelerometer|gyroscope|both]
[--model auto|polynomial|lag|rate|branch|gradient|lag+gradient|...] [--order p]
[--reference T0] [--temperature-column NAME] [--temperature-unit degC|counts]
[--temperature-scale A,B | --temperature-reference COLUMN] [--lag]
[--base cal.json]`` fits the temperature model of a soak or ramp recorded at rest in
one pose (:func:`imukit.calibrate.thermal`, :func:`imukit.thermal.dynamics_fit.fit_dynamics`),
chosen among the candidates by leaving out whole sweeps (:mod:`imukit.cli.thermal_models`),
and writes a calibration file with a ``temperature`` block (format version 2,
``requires: ["temperature"]``, and ``"temperature-dynamics"`` with dynamic terms).
"""

from __future__ import annotations

import csv
import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from imukit._arrays import FloatArray
from imukit.cli.groups import calibrate_app
from imukit.cli.options import finite
from imukit.cli.outputs import CalibrationOutputOption, check_outputs, write_calibration
from imukit.cli.recording_options import (
    ColumnsOption,
    TemperatureTopicOption,
    TopicOption,
    refuse_option,
)
from imukit.cli.root import EXIT_DATA, EXIT_USAGE, fail, plain, read_calibration, warn
from imukit.cli.thermometer_scale import (
    check_reference_option,
    fitted_scale,
    given_scale,
    refuse_impossible,
)
from imukit.errors import BadInputError, FileFormatError, ImukitError
from imukit.io.field import TEMPERATURE_NAMES  # the names the field reader looks for too
from imukit.io.recording import KIND_FIELD
from imukit.units.registry import ZERO_CELSIUS


class ThermalKind(StrEnum):
    """Which sensor kinds to fit."""

    accelerometer = "accelerometer"
    gyroscope = "gyroscope"
    both = "both"
    magnetometer = "magnetometer"


class TemperatureUnit(StrEnum):
    """Unit of the temperature column."""

    degC = "degC"
    counts = "counts"


def read_temperature_column(path: Path, name: str | None) -> tuple[FloatArray, str]:
    """The values of the temperature column ``name`` (or the first known name) as
    written in the file, and the column's name. ValueError naming what was found.
    """
    with path.open(encoding="utf-8-sig", newline="") as fh:
        rows = (ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#"))
        reader = csv.reader(rows)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise FileFormatError(f"{path} is empty") from None
        lowered = [h.lower() for h in header]
        wanted = [name.lower()] if name else list(TEMPERATURE_NAMES)
        idx = next((lowered.index(w) for w in wanted if w in lowered), None)
        if idx is None:
            what = f"no column {name!r}" if name else "no temperature column"
            raise BadInputError(
                f"{path}: {what} among {', '.join(header)}; name it with --temperature-column"
            )
        values = []
        for k, row in enumerate(reader, start=2):
            try:
                values.append(float(row[idx]))
            except (IndexError, ValueError):
                raise FileFormatError(
                    f"{path}: line {k}: temperature {row[idx : idx + 1]} is not a number"
                ) from None
    return np.asarray(values, dtype=np.float64), header[idx]


def input_sha256(path: Path, file_sha256: Any) -> str:
    """SHA-256 of a recording: of the file, or for a folder (a ROS 2 bag) of its
    files' names and digests in name order.
    """
    if not path.is_dir():
        return str(file_sha256(path))
    import hashlib

    h = hashlib.sha256()
    for q in sorted(x for x in path.rglob("*") if x.is_file()):
        h.update(f"{q.relative_to(path).as_posix()}\0{file_sha256(q)}\n".encode())
    return h.hexdigest()


def _fmt(value: float, std: float) -> str:
    return f"{value:+.4g}" if not math.isfinite(std) else f"{value:+.4g} +/- {std:.2g}"


def reference_covariance(m: Any) -> FloatArray:
    """(4N, 4N) covariance of theta = [m_11, m_12, m_13, b_1, ...] at T_0 from the
    model's b_0 and M_0 entries; NaN when they were not estimated.
    """
    n = m.n_sensors
    if m.covariance is None or m.fixed:
        return np.full((4 * n, 4 * n), math.nan)
    nb = n * (m.bias_order + 1)
    idx = np.array(
        [nb + 3 * i + j if j < 3 else i for i in range(n) for j in range(4)], dtype=np.intp
    )
    return np.asarray(m.covariance[np.ix_(idx, idx)])


def _at_reference(fit: Any, path: Path, sha: str) -> Any:
    """The ordinary calibration block at T_0 for a file without --base."""
    from imukit.calibration.result import Calibration, Provenance

    m = fit.model
    n = m.n_sensors
    cov = reference_covariance(m)
    return Calibration(
        M=np.asarray(m.matrix[0]),
        b=np.asarray(m.bias[0]),
        covariance=cov,
        residuals=np.zeros((0, n)),
        sigma=fit.sigma,
        dof=max(fit.n_samples - (m.bias_order + 1), 0),
        condition_number=math.nan,
        kind=m.kind,
        method="thermal-static",
        provenance=Provenance(
            input_sha256=sha,
            source=path.name,
            method_info={"note": "the constant part at T_0 of a temperature model"},
        ),
        residual_rms=fit.residual_rms,
        n_rows=fit.n_samples,
    )


def pairs_with_temperature(
    path: Path,
    z_in: FloatArray,
    z_out: FloatArray,
    kind: str,
    input_unit: str,
    output_unit: str,
    raw: bytes,
    output: Path | None,
    *,
    column: str,
    order: int,
    scale_order: int,
    reference: float | None,
) -> None:
    """``imukit calibrate pairs --temperature-column``: M(T), b(T) from known inputs."""
    import hashlib
    from dataclasses import replace

    from imukit.calibration.result import ImuCalibration
    from imukit.calibration.temperature import ThermalRecord
    from imukit.thermal.known import fit_known_inputs

    try:
        temp, _ = read_temperature_column(path, column)
    except OSError as exc:
        fail(f"cannot read {path}: {exc.strerror or exc}")
    if temp.shape[0] != z_in.shape[0]:
        fail(f"{path}: {temp.shape[0]} temperatures for {z_in.shape[0]} rows")
    fit = fit_known_inputs(
        z_in,
        z_out,
        temp,
        order=order,
        scale_order=scale_order,
        reference=reference,
        kind=kind,
    )
    _print(kind, fit, output_unit)
    sha = hashlib.sha256(raw).hexdigest()
    base = _at_reference(fit, path, sha)
    base = replace(base, input_unit=input_unit, output_unit=output_unit)
    cal = ImuCalibration(**{kind: base}, temperature={kind: ThermalRecord.from_fit(fit)})
    if output is not None:
        write_calibration(cal, output)


SI_OUTPUT = {"accelerometer": "m/s^2", "gyroscope": "rad/s", "magnetometer": "T"}
"""The unit of a kind's samples without a base calibration (the readers' SI)."""


def _refuse_sensor_column(path: Path, column: str, source: Any) -> None:
    """Refuse a --temperature-column that the reader took as a sensor or time column."""
    axes = source.get("axes", {}) if isinstance(source, dict) else {}
    for q, names in axes.items():
        if column.strip().lower() in (str(n).strip().lower() for n in names):
            what = "accelerometer" if q == "accel" else "gyroscope"
            fail(
                f"--temperature-column {column!r} is a {what} column of {path}: a sensor "
                "fitted against itself is no temperature model; name the thermometer's "
                "column"
            )


def _magnetometer_base(base_cal: Any, base: Path | None) -> None:
    """``--kind magnetometer`` needs ``--base`` with a magnetometer block (exit 2)."""
    if base_cal is None:
        fail(
            "--kind magnetometer needs --base, a calibration with a magnetometer block made at "
            "T_0 (imukit calibrate magnetometer): at rest in one pose the constant output holds "
            "the Earth's field, so the hard iron b_0 and the soft iron M_0 come from the base"
        )
    if base_cal.magnetometer is None:
        fail(
            f"--base {base} holds no magnetometer block (calibrate it with imukit calibrate "
            "magnetometer)"
        )


def _samples(rec: Any, kind: str, path: Path) -> tuple[FloatArray, str]:
    """The samples of ``kind`` (K, N) and their unit: the accelerometer or gyroscope as
    read, the magnetometer's mx,my,mz columns in T (or counts).
    """
    if kind != "magnetometer":
        z = rec.accel if kind == "accelerometer" else rec.gyro
        if z is None:
            fail(f"{path} has no {kind} columns", EXIT_USAGE)
        return z, str(rec.units.get(KIND_FIELD[kind], ""))
    from imukit.io.magnetometer import columns_of, decide_unit
    from imukit.units import COUNTS, MAG_UNITS

    found = columns_of(rec)
    if found is None:
        fail(f"{path} has no magnetometer columns (mx,my,mz or mag_x,mag_y,mag_z)", EXIT_USAGE)
    mag = np.column_stack([np.asarray(rec.extra[c], dtype=np.float64) for c in found.keys])
    try:
        unit, notes = decide_unit(mag, None, found.stated, str(path))
    except ImukitError as exc:
        fail(str(exc), EXIT_USAGE)
    for n in notes:
        typer.echo(f"imukit: note: {n}", err=True)
    if unit == COUNTS:
        return mag, COUNTS
    return mag * MAG_UNITS[unit], "T"


def _refuse_motion(path: Path, rec: Any) -> None:
    """Refuse a recording that shows motion: a static fit reads a turn as a bias."""
    from imukit.units.judgement import motion_evidence

    norms = None
    if rec.gyro is not None and rec.units.get("gyro") == "rad/s":
        norms = np.linalg.norm(np.asarray(rec.gyro, dtype=np.float64), axis=1)
    why = motion_evidence(rec.accel, norms)
    if why is not None:
        fail(
            f"{path} shows motion ({why}): calibrate thermal fits a sensor at rest in one "
            "pose, and would read the motion as a change with temperature; record a "
            "static soak, or cut the recording to one rest",
            EXIT_DATA,
        )


def _print(kind: str, fit: Any, output_unit: str) -> None:
    echo = typer.echo
    m = fit.model
    unit = m.temperature_unit
    echo(
        f"{kind}: T_0 = {m.reference:.6g} {unit}, fitted range [{m.low:.6g}, {m.high:.6g}] "
        f"{unit}, {fit.n_samples} samples, order {m.bias_order}, weights: {fit.weighting}"
    )
    std = fit.change_std
    for k in range(fit.change_coefficients.shape[0]):
        vals = ", ".join(
            _fmt(float(v), float(s))
            for v, s in zip(fit.change_coefficients[k], std[k], strict=True)
        )
        per = unit if k == 0 else f"{unit}^{k + 1}"
        echo(f"  b_{k + 1} [{output_unit}/{per}]: {vals}")
    if m.tau is not None:
        echo(f"  thermal lag tau = {_fmt(m.tau, fit.tau_std or math.nan)} s")
    if m.dynamics is not None:
        d = m.dynamics
        all_std = m.std
        tail = all_std[-d.n_params :] if all_std is not None else np.full(d.n_params, math.nan)
        per = {
            "gradient": f"{output_unit}/{unit}",
            "rate": f"{output_unit}/({unit}/s)",
            "branch": output_unit,
        }
        n = m.n_sensors
        for j, term in enumerate(d.terms):
            vals = ", ".join(
                _fmt(float(d.coefficients[j, i]), float(tail[j * n + i])) for i in range(n)
            )
            echo(f"  {term} [{per[term]}]: {vals}")
        consts = [
            f"{name} = {v:.4g} {u}"
            for name, v, u in (
                ("tau_slow", d.tau_slow, "s"),
                ("tau_rate", d.tau_rate, "s"),
                ("threshold", d.threshold, f"{unit}/s"),
            )
            if v is not None
        ]
        echo(f"  dynamic terms' constants: {', '.join(consts)}")
    rms = ", ".join(f"{x:.3g}" for x in fit.residual_rms)
    worst = ", ".join(f"{x:.3g}" for x in fit.residual_worst)
    band = ", ".join(f"{x:.3g}" for x in fit.band_residual_worst)
    echo(f"  residual RMS per axis [{output_unit}]: {rms}; worst: {worst}")
    echo(f"  temperature residual (worst band mean) per axis [{output_unit}]: {band}")
    for w in fit.undetermined:  # the fit's words name the API's keywords: shown as flags
        echo(f"  not determined: {plain(w)}")
    for note in fit.notes:
        echo(f"imukit: note: {plain(note)}", err=True)


@calibrate_app.command("thermal")
def thermal_command(
    recording: Annotated[
        Path, typer.Argument(help="Recording at rest in one pose through a temperature change.")
    ],
    output: CalibrationOutputOption,
    kind: Annotated[ThermalKind, typer.Option("--kind", help="Sensor kind(s).")] = (
        ThermalKind.gyroscope
    ),
    order: Annotated[
        int | None,
        typer.Option(
            "--order",
            min=0,
            help="Degree p of the bias polynomial (default: chosen with --model auto, else 3).",
        ),
    ] = None,
    model: Annotated[
        str,
        typer.Option(
            "--model",
            help="auto (default: the candidates judged by leaving out whole heating or "
            "cooling sweeps, the table printed), polynomial, or a '+'-joined combination "
            "of lag, rate, branch, gradient (e.g. lag+gradient).",
        ),
    ] = "auto",
    reference: Annotated[
        float | None,
        typer.Option(
            "--reference",
            help="T_0 [degC] (default: middle of the range; required with --base).",
        ),
    ] = None,
    temperature_column: Annotated[
        str | None, typer.Option("--temperature-column", help="Name of the temperature column.")
    ] = None,
    temperature_unit: Annotated[
        TemperatureUnit, typer.Option("--temperature-unit", help="degC or raw counts.")
    ] = TemperatureUnit.degC,
    temperature_scale: Annotated[
        str | None,
        typer.Option(
            "--temperature-scale",
            help="A,B: the thermometer's scale, degC = A * counts + B (with "
            "--temperature-unit counts); stored in the file, so that the PX4 and "
            "ArduPilot exports can take the model in degC.",
        ),
    ] = None,
    temperature_reference: Annotated[
        str | None,
        typer.Option(
            "--temperature-reference",
            help="COLUMN: a reference temperature [degC] logged beside a thermometer in "
            "counts; A,B of --temperature-scale are fitted to it (refused when the fit is poor).",
        ),
    ] = None,
    lag: Annotated[
        bool,
        typer.Option(
            "--lag", help="Estimate a thermal lag tau [s] (with --model auto: --model lag)."
        ),
    ] = False,
    base: Annotated[
        Path | None,
        typer.Option(
            "--base", help="Ordinary calibration made at T_0 (its M and b become M_0, b_0)."
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot", help="PNG of bias against temperature (data, fit, 95 % band).", dir_okay=False
        ),
    ] = None,
    columns: ColumnsOption = None,
    topic: TopicOption = None,
    temperature_topic: TemperatureTopicOption = None,
) -> None:
    """Fit bias (and, with --base, its calibration at T_0) against temperature."""
    from imukit import io
    from imukit.calibration.result import ImuCalibration
    from imukit.calibration.stream import file_sha256
    from imukit.calibration.temperature import ThermalRecord
    from imukit.cli.thermal_models import best_cubic, choose_model, representable, selection_record
    from imukit.thermal.fit import thermal
    from imukit.thermal.selection import fit_candidate

    plots = (
        [plot.with_name(f"{plot.stem}_{k}{plot.suffix}") for k in ("accelerometer", "gyroscope")]
        if plot is not None and kind is ThermalKind.both
        else plot
    )
    check_outputs({"-o": output, "--plot": plots}, [recording, base], plots=["--plot"])
    finite("--reference", reference, temperature_unit.value)
    if order is not None and (order < 0 or order > 6):
        fail(f"--order must be between 0 and 6; got {order}")
    from imukit.cli.thermal_models import parse_model

    spec = parse_model(model, lag)
    scale = given_scale(temperature_scale, temperature_unit.value)
    check_reference_option(temperature_reference, temperature_unit.value, temperature_scale)
    base_cal = read_calibration(base) if base is not None else None
    read_options: dict[str, Any] = {
        k: v
        for k, v in (
            ("columns", columns),
            ("topic", topic),
            ("temperature_topic", temperature_topic),
        )
        if v is not None
    }
    if kind is ThermalKind.magnetometer:
        _magnetometer_base(base_cal, base)
        if recording.suffix.lower() == ".csv":
            read_options["require_imu"] = False  # t, mx, my, mz and the temperature
    try:
        rec = io.read(recording, **read_options)
    except OSError as exc:
        fail(f"cannot read {recording}: {exc.strerror or exc}")
    except TypeError as exc:  # a reader refused an option (e.g. --topic for a CSV)
        refuse_option(recording, exc)
    is_text = rec.source.get("format") == "csv"
    for w in rec.warnings:
        if is_text and str(w).startswith("temperature unit not given"):
            continue  # this command reads the column itself, in --temperature-unit
        warn(w)
    if rec.t is None:
        fail(f"{recording} has no time column: a thermal fit needs time (give --columns)")
    if not is_text and temperature_column is not None:
        fail(
            f"--temperature-column names a column of a CSV recording; {recording} is "
            f"{rec.source.get('format')} (for a ROS bag give --temperature-topic)"
        )
    if not is_text and temperature_unit is TemperatureUnit.counts:
        fail(
            f"{recording} ({rec.source.get('format')}) states its temperature in deg C, not counts"
        )
    if not is_text:
        if rec.temperature is None:
            why = rec.source.get("temperature", {})
            fail(
                f"{recording} has no temperature"
                + (f" ({why['why']})" if isinstance(why, dict) and why.get("why") else "")
            )
        temp = np.asarray(rec.temperature) - ZERO_CELSIUS  # readers give K
    elif temperature_column is None and temperature_unit is TemperatureUnit.degC:
        if rec.temperature is None:
            fail(f"{recording} has no temperature column: name it with --temperature-column")
        try:
            # The column's own numbers: K - ZERO_CELSIUS would move them by an ulp.
            temp, _ = read_temperature_column(recording, None)
        except (OSError, ImukitError):
            temp = np.asarray(rec.temperature) - ZERO_CELSIUS  # readers give K
        if temp.shape[0] != rec.t.shape[0] or np.max(
            np.abs(temp - (np.asarray(rec.temperature) - ZERO_CELSIUS))
        ) > 1e-6 * max(1.0, float(np.abs(temp).max())):
            temp = np.asarray(rec.temperature) - ZERO_CELSIUS
    else:
        try:
            temp, _ = read_temperature_column(recording, temperature_column)
        except OSError as exc:
            fail(f"cannot read {recording}: {exc.strerror or exc}")
    if temp.shape[0] != rec.t.shape[0]:
        fail(
            f"{recording}: {temp.shape[0]} temperature values for {rec.t.shape[0]} samples "
            "(rows the reader skipped?); clean the file or give --columns"
        )
    if temperature_column is not None:
        _refuse_sensor_column(recording, temperature_column, rec.source)
    refuse_impossible(recording, temp, temperature_unit.value)
    scale_note = None
    if temperature_reference is not None:
        _refuse_sensor_column(recording, temperature_reference, rec.source)
        try:
            ref_temp, ref_name = read_temperature_column(recording, temperature_reference)
        except (OSError, ImukitError) as exc:
            fail(str(exc))
        own = temperature_column or read_temperature_column(recording, None)[1]
        if ref_name.lower() == own.strip().lower():
            fail(f"--temperature-reference {ref_name!r} is the thermometer's own column")
        scale, scale_note = fitted_scale(recording, ref_name, temp, ref_temp)
    if scale is not None:
        refuse_impossible(recording, scale[0] * temp + scale[1], "degC", scaled=True)
    _refuse_motion(recording, rec)
    kinds = ["accelerometer", "gyroscope"] if kind is ThermalKind.both else [kind.value]
    sha = input_sha256(recording, file_sha256)
    records = {}
    blocks: dict[str, Any] = {}
    for k in kinds:
        z, unit = _samples(rec, k, recording)
        k_base = None
        if base_cal is None and unit == "counts":
            fail(
                f"the {k} samples are raw counts: without --base (a calibration in counts made "
                "at T_0) the model would call them SI; give --base or data in SI"
            )
        if base_cal is not None:
            if k not in base_cal.kinds and k != "magnetometer":
                fail(f"--base {base} holds no {k} calibration (it holds {base_cal.kinds})")
            k_base = base_cal.magnetometer if k == "magnetometer" else base_cal[k]
            assert k_base is not None  # _magnetometer_base refused a base without one
            if k_base.output_unit != unit:
                fail(
                    f"--base {base}: its {k} calibration maps to {k_base.output_unit}, but "
                    f"{recording} gives the {k} in {unit}: the base and the data must share "
                    f"one unit (read the data in {k_base.output_unit}, e.g. with "
                    f"--columns or the unit options, or give a base made in {unit})"
                )
        out_unit = k_base.output_unit if k_base is not None else SI_OUTPUT[k]
        options: dict[str, Any] = {
            "kind": k,
            "reference": reference,
            "base": k_base,
            "temperature_unit": temperature_unit.value,
        }
        chosen, sel = choose_model(
            rec.t, temp, z, k, spec=spec, order=order, unit=temperature_unit.value,
            output_unit=out_unit,
        )  # fmt: skip
        fit = fit_candidate(rec.t, temp, z, chosen, **options)
        cubic = None
        if not representable(chosen):
            best = best_cubic(sel)
            cubic = thermal(rec.t, temp, z, order=best.order if best else 3, **options)
        _print(k, fit, out_unit)
        if plot is not None:
            from imukit.thermal.plot import plot_fit

            target = plot if len(kinds) == 1 else plot.with_name(f"{plot.stem}_{k}{plot.suffix}")
            try:
                plot_fit(fit, temp, z, target, unit=unit)
            except (ImportError, OSError) as exc:
                fail(f"cannot write the plot {target}: {exc}")
            typer.echo(f"wrote {target}")
        from dataclasses import replace

        records[k] = replace(
            ThermalRecord.from_fit(fit),
            selection=selection_record(sel, chosen, out_unit),
            cubic=None if cubic is None else cubic.model,
        )
        if scale is not None:
            records[k] = records[k].with_model(replace(fit.model, celsius=scale))
            if cubic is not None:
                records[k] = replace(records[k], cubic=replace(cubic.model, celsius=scale))
            if scale_note is not None:
                records[k] = replace(records[k], notes=(*records[k].notes, scale_note))
            c = records[k].model.in_celsius()
            typer.echo(
                f"  in degC (degC = {scale[0]:.6g} * counts + {scale[1]:.6g}): T_0 = "
                f"{c.reference:.6g} degC, fitted range [{c.low:.6g}, {c.high:.6g}] degC"
            )
        blocks[k] = k_base if k_base is not None else _at_reference(fit, recording, sha)
    if base_cal is not None:
        blocks = {**{k: base_cal[k] for k in base_cal.kinds}, **blocks}
    cal = ImuCalibration(
        accelerometer=blocks.get("accelerometer"),
        gyroscope=blocks.get("gyroscope"),
        g_sensitivity=base_cal.g_sensitivity if base_cal is not None else None,
        noise=base_cal.noise if base_cal is not None else None,
        body_frame=base_cal.body_frame if base_cal is not None else None,
        temperature=records,
        magnetometer=base_cal.magnetometer if base_cal is not None else None,
        magnetometer_provenance=(
            base_cal.magnetometer_provenance if base_cal is not None else None
        ),
    )
    if output is not None:
        write_calibration(cal, output)
