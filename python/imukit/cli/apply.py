"""``imukit apply cal.json IN -o OUT``: compensate a recording of any readable format.

Streams the input chunk by chunk (memory bounded by ``--chunk-rows``) with a
progress bar on the terminal, writes CSV with units in the header and
``# key: value`` lines stating which calibration was applied, to a temporary
file renamed over OUT only when everything succeeded.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Generator, Iterator
from contextlib import nullcontext
from enum import StrEnum
from pathlib import Path
from typing import IO, TYPE_CHECKING, Annotated

import typer

from imukit.calibration.stream import ApplyPlan, apply_chunks, header
from imukit.cli.outputs import check_outputs
from imukit.cli.recording_options import (
    AccelUnitOption,
    ColumnsOption,
    GyroUnitOption,
    MagUnitOption,
    NoProgressOption,
    RateOption,
    TemperatureTopicOption,
    TimeUnitOption,
    TopicOption,
    refuse_option,
)
from imukit.cli.root import EXIT_DATA, app, fail, read_calibration, warn
from imukit.errors import DataError, ImukitError
from imukit.io import iter_chunks
from imukit.io.atomic import atomic_text
from imukit.io.csv import DEFAULT_CHUNK_ROWS, CsvWriter
from imukit.io.errors import ReadError
from imukit.io.recording import KIND_FIELD, Recording
from imukit.io.streaming import FORMATS
from imukit.units.registry import COUNTS, parse_unit

if TYPE_CHECKING:
    from imukit.calibration.result import ImuCalibration
    from imukit.io.magnetometer import UlogMagnetometer


class Kind(StrEnum):
    """Sensor kinds."""

    accelerometer = "accelerometer"
    gyroscope = "gyroscope"
    magnetometer = "magnetometer"


class ProgressBar:
    """A rich progress bar over bytes (or messages), only on a terminal."""

    def __init__(self, label: str, enabled: bool) -> None:
        self._progress = None
        self._task = None
        if enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TimeRemainingColumn, TransferSpeedColumn

            self._progress = Progress(
                "[progress.description]{task.description}",
                BarColumn(),
                "[progress.percentage]{task.percentage:>3.0f}%",
                TransferSpeedColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self._task = self._progress.add_task(label, total=None)

    def __enter__(self) -> ProgressBar:
        if self._progress is not None:
            self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()

    def update(self, done: int, total: int) -> None:
        """Move the bar to ``done`` of ``total``."""
        if self._progress is not None and self._task is not None:
            self._progress.update(self._task, completed=done, total=total)


def parse_format(value: str | None) -> str | None:
    """Validate ``--format``."""
    if value is None:
        return None
    if value not in FORMATS:
        fail(f"--format must be one of {', '.join(FORMATS)}; got {value!r}")
    return value


def _temperature_in_counts(cal: ImuCalibration) -> bool:
    """Whether the calibration's temperature models (one at least) all read counts."""
    models = [r.model for r in (cal.temperature or {}).values()]
    return bool(models) and all(m.temperature_unit == COUNTS for m in models)


def _first_chunk(data: Path, fmt: str | None, options: dict[str, object]) -> Recording | None:
    """The recording's first 2000 samples as the reader gives them with ``options`` (its
    units decided), or None when it cannot be read: the real pass reports that, with the
    context of the whole read.
    """
    try:
        probe = iter_chunks(data, fmt, chunk_rows=2000, progress=None, **options)
        first = next(probe, None)
        if isinstance(probe, Generator):
            probe.close()
    except (ImukitError, TypeError):
        return None
    return first


def counts_temperature(
    cal: ImuCalibration,
    data: Path,
    fmt: str | None,
    options: dict[str, object],
    fix: str = "name the thermometer's column with --columns (its role temp, _ for the other)",
) -> None:
    """For a calibration whose temperature models read a thermometer in counts: read the
    CSV recording's temperature column in counts (not judged as K or deg C) when the file
    states no unit for it; refuse (exit 2) a column the file states in another unit, which
    is not the thermometer the models were fitted on (``imukit simulate thermal
    --thermometer-scale`` writes ``temp_c`` in deg C beside ``thermometer_counts``);
    ``fix`` says what to do then.
    """
    if (
        not _temperature_in_counts(cal)
        or data.suffix.lower() != ".csv"
        or fmt not in (None, "csv")
        or "temperature_unit" in options
    ):
        return
    first = _first_chunk(data, fmt, options)
    if first is not None and first.temperature is not None:
        stated = not any(str(w).startswith("temperature unit not given") for w in first.warnings)
        unit = first.source.get("units_in_file", {}).get("temperature")
        if stated and unit not in (None, COUNTS):
            fail(
                f"the calibration's temperature models read the thermometer in counts, but "
                f"{data} states its temperature column in {unit}: that is not the thermometer "
                f"they were fitted on; {fix}"
            )
    options["temperature_unit"] = COUNTS


def _units_from_calibration(
    cal: ImuCalibration, data: Path, fmt: str | None, options: dict[str, object]
) -> list[str]:
    """Take the raw units the recording does not state from the calibration.

    A calibration states the unit of its sensor's raw outputs (``output_unit``).
    In raw ``counts`` it says the recording of its sensor is in counts: where
    neither a flag nor the file states the unit, that is used, in silence when the
    reader's judgement of the data agrees, with a warning (returned) when the
    values look like a physical unit. In a physical unit it confirms the reader's
    judgement when the two agree (the recording is then read in it, with no note
    that the unit was guessed: a field calibration applied to its own recording);
    when they differ the judgement stands (a calibration fitted to SI samples says
    m/s^2 or rad/s whatever the file held; the samples are converted through SI).
    """
    wanted = {
        q: cal[k].output_unit
        for k, q in KIND_FIELD.items()
        if k in cal.kinds
        and f"{q}_unit" not in options
        and parse_unit(cal[k].output_unit, q) is not None
    }
    if not wanted:
        return []
    first = _first_chunk(data, fmt, options)
    if first is None:
        return []
    decided = first.source.get("units_decided", {})
    notes = []
    for q, unit in wanted.items():
        if not str(decided.get(q, "")).startswith("guessed"):
            continue  # the file states its unit: the plan checks it against the calibration
        guess = first.units.get(q)
        if unit != COUNTS:
            read_as = str(decided[q]).removeprefix("guessed ").strip()
            if parse_unit(read_as, q) == parse_unit(unit, q):
                options[f"{q}_unit"] = unit  # the calibration confirms the guess
            continue
        options[f"{q}_unit"] = unit
        if guess is not None and guess != unit:
            notes.append(
                f"{q} unit: the calibration's raw outputs are in {unit}, so the recording is "
                f"read in {unit}; but its values look like {guess} (check that the recording "
                f"and the calibration are of the same sensor, or give --{q}-unit)"
            )
    return notes


def _magnetometer_only(cal: ImuCalibration, data: Path, options: dict[str, object]) -> None:
    """A magnetometer-only CSV (``t,mx,my,mz``): read without IMU columns when the
    calibration has a magnetometer block, refused with the reason when it has none.
    """
    from imukit.io.magnetometer import file_has_imu, file_has_magnetometer

    if cal.magnetometer is not None:
        options["require_imu"] = False
    elif file_has_magnetometer(data) and not file_has_imu(data):
        fail(
            f"{data} holds only a magnetometer (mx,my,mz) and the calibration has no "
            "magnetometer block: apply a calibration with one (imukit calibrate magnetometer)"
        )


def _beside(output: Path) -> Path:
    """Where a ULog's magnetometer stream goes by default: ``OUT.magnetometer.csv``."""
    return output.with_name(f"{output.stem}.magnetometer{output.suffix or '.csv'}")


def _ulog_magnetometer(
    cal: ImuCalibration, data: Path, fmt: str | None, kinds: list[str] | None
) -> UlogMagnetometer | None:
    """A ULog's magnetometer stream to compensate beside its IMU (None: none to).

    A ULog holds the magnetometer as a topic of its own (``sensor_mag``, its own rate and
    stamps), not as columns of ``sensor_combined``: it is compensated as a
    magnetometer-only CSV is, into a file of its own. A log without one is said: a
    refusal when only the magnetometer was to be compensated, a warning otherwise.
    """
    if cal.magnetometer is None or (kinds and "magnetometer" not in kinds):
        return None
    from imukit.io.streaming import detect_format

    if data.is_dir() or (fmt or detect_format(data)) != "ulog":
        return None
    from imukit.io.magnetometer import no_ulog_magnetometer, ulog_magnetometer

    found = ulog_magnetometer(data)
    if found is None:
        if not [k for k in (kinds or cal.kinds) if k != "magnetometer"]:
            fail(f"{no_ulog_magnetometer(data)}: nothing to compensate with this calibration")
        warn(f"{no_ulog_magnetometer(data)}: only the IMU is compensated")
        return None
    for note in found.notes:
        typer.echo(f"imukit: note: magnetometer: {note}", err=True)
    return found


def _write(
    f: IO[str],
    calibration: Path,
    cal: ImuCalibration,
    chunks: Iterator[Recording],
    kinds: list[str] | None,
    mag_unit: str | None,
    notes: list[str],
    more: dict[str, str],
) -> tuple[int, ApplyPlan | None]:
    """Compensate ``chunks`` into the CSV ``f`` (its header first, ``more`` added to it);
    (rows written, the plan).
    """
    writer: CsvWriter | None = None
    last: ApplyPlan | None = None
    try:
        for rec, p in apply_chunks(cal, chunks, kinds, mag_unit=mag_unit):
            last = p
            if writer is None:
                for w in (*notes, *rec.warnings):
                    warn(w)
                writer = CsvWriter(f, {**header(calibration, cal, p, rec.source), **more})
            writer.write(rec)
    finally:
        if writer is not None:
            writer.close()  # every row in the file before it is kept or removed
    return (0 if writer is None else writer.rows), last


@app.command("apply")
def apply_command(
    calibration: Annotated[
        Path, typer.Argument(help="Calibration file (imukit.calibration JSON).")
    ],
    data: Annotated[
        Path,
        typer.Argument(
            help="Recording to compensate (CSV, EuRoC, imu_tk, "
            "imucal, ROS bag, ULog), or a pairs-style table."
        ),
    ],
    output: Annotated[Path, typer.Option("-o", "--output", help="CSV to write (atomically).")],
    fmt: Annotated[
        str | None,
        typer.Option("--format", help=f"Input format: {', '.join(FORMATS)} (default: detected)."),
    ] = None,
    kind: Annotated[
        list[Kind] | None,
        typer.Option(
            "--kind",
            help="Compensate only this kind (repeatable); for a pairs table "
            "(out_1..out_N) the kind of its outputs. Default: every kind the file calibrates.",
        ),
    ] = None,
    accel_unit: AccelUnitOption = None,
    gyro_unit: GyroUnitOption = None,
    mag_unit: MagUnitOption = None,
    time_unit: TimeUnitOption = None,
    columns: ColumnsOption = None,
    delimiter: Annotated[str | None, typer.Option("--delimiter", help="Field delimiter.")] = None,
    rate: RateOption = None,
    topic: TopicOption = None,
    temperature_topic: TemperatureTopicOption = None,
    chunk_rows: Annotated[
        int, typer.Option("--chunk-rows", min=1, help="Samples per chunk.")
    ] = DEFAULT_CHUNK_ROWS,
    no_progress: NoProgressOption = False,
    exclude: Annotated[
        list[str] | None,
        typer.Option(
            "--exclude",
            help="Compensate without this sensor, a<i> or g<i> (0-based; repeatable): the "
            "pseudo-inverse of the remaining rows of a redundant cluster.",
        ),
    ] = None,
    exclude_faulty: Annotated[
        Path | None,
        typer.Option(
            "--exclude-faulty", help="Exclude the sensors a faults file (imukit monitor) names."
        ),
    ] = None,
    magnetometer_output: Annotated[
        Path | None,
        typer.Option(
            "--magnetometer-output",
            help="A ULog's magnetometer (sensor_mag, its own rate) compensated to this CSV "
            "(default: OUT.magnetometer.csv beside -o).",
        ),
    ] = None,
) -> None:
    """Compensate a recording with a calibration file: z_in = M^+ (z_out - b).

    The magnetometer (mx,my,mz columns, with a calibration's magnetometer block) is
    written as mx,my,mz [T], in the IMU's frame when the file knows the alignment.
    A ULog's magnetometer topic (sensor_mag, at its own rate and stamps) is written so
    to a CSV of its own (--magnetometer-output), or to OUT when it is all there is to
    compensate.
    """
    # Every module is loaded: its objects live until the process ends, and the
    # collector need not walk them again (at exit it would, ~0.1 s for the modules
    # of numpy, typer and rich; the streaming below makes no cycles worth collecting).
    gc.freeze()
    check_outputs({"-o": output}, [calibration, data, exclude_faulty])
    cal = read_calibration(calibration)
    drop: dict[str, list[int]] = {}
    if exclude or exclude_faulty is not None:
        from imukit.redundancy.exclude import parse_sensors, read_faulty, without_sensors

        drop = parse_sensors(exclude or [])
        if exclude_faulty is not None:
            for k, js in read_faulty(exclude_faulty).items():
                drop.setdefault(k, []).extend(js)
        cal = without_sensors(cal, drop)
        for k, js in drop.items():
            if js:
                typer.echo(
                    f"imukit: note: {k}: compensating without sensors {sorted(set(js))}", err=True
                )
    kinds = [k.value for k in kind] if kind else None
    options: dict[str, object] = {}
    for name, value in (
        ("accel_unit", accel_unit),
        ("gyro_unit", gyro_unit),
        ("time_unit", time_unit),
        ("columns", columns),
        ("delimiter", delimiter),
        ("rate", rate),
        ("topic", topic),
        ("temperature_topic", temperature_topic),
    ):
        if value is not None:
            options[name] = value
    imu_kinds = [k for k in kinds or () if k != "magnetometer"]
    pairs_kind = (
        imu_kinds[0] if len(imu_kinds) == 1 else (cal.kinds[0] if len(cal.kinds) == 1 else None)
    )
    if pairs_kind is not None:
        options["kind"] = pairs_kind
    if data.suffix.lower() == ".csv" and fmt in (None, "csv"):
        _magnetometer_only(cal, data, options)
    notes = _units_from_calibration(cal, data, parse_format(fmt), options)
    counts_temperature(cal, data, parse_format(fmt), options)
    stream = _ulog_magnetometer(cal, data, parse_format(fmt), kinds)
    imu_kinds_wanted = (
        [k for k in (kinds or cal.kinds) if k != "magnetometer"] if stream is not None else None
    )
    mag_out: Path | None = None
    if stream is not None:
        mag_out = output if not imu_kinds_wanted else (magnetometer_output or _beside(output))
        if mag_out != output:
            check_outputs({"-o": output, "--magnetometer-output": mag_out}, [calibration, data])
        elif magnetometer_output is not None:
            fail(
                "--magnetometer-output: only the magnetometer is compensated (the calibration "
                "or --kind has no accelerometer or gyroscope): it is written to -o"
            )
    elif magnetometer_output is not None:
        fail(
            "--magnetometer-output is for a ULog's magnetometer stream (sensor_mag) with a "
            "calibration that has a magnetometer block"
        )
    written = 0
    mag_written = 0
    last_plan: ApplyPlan | None = None
    with ProgressBar(f"apply {data.name}", not no_progress) as bar:
        try:
            with atomic_text(output) as f:
                if stream is None or imu_kinds_wanted:
                    chunks: Iterator[Recording] = iter_chunks(
                        data,
                        parse_format(fmt),
                        chunk_rows=chunk_rows,
                        progress=bar.update,
                        **options,
                    )
                    if drop:
                        from imukit.redundancy.exclude import drop_columns

                        chunks = drop_columns(chunks, drop)
                    more = (
                        {} if mag_out is None else {"magnetometer_stream": str(mag_out.resolve())}
                    )
                    written, last_plan = _write(
                        f,
                        calibration,
                        cal,
                        chunks,
                        imu_kinds_wanted or kinds,
                        mag_unit,
                        notes,
                        more,
                    )
                    if written == 0:
                        raise ReadError(data, "holds no samples")
                if stream is not None:
                    assert mag_out is not None
                    from imukit.io.magnetometer import ulog_chunks

                    # alone, the magnetometer is OUT itself; beside the IMU, a file of its own
                    same = mag_out == output
                    with nullcontext(f) if same else atomic_text(mag_out) as g:
                        mag_written, _ = _write(
                            g,
                            calibration,
                            cal,
                            ulog_chunks(stream, data, chunk_rows),
                            ["magnetometer"],
                            mag_unit,
                            [],
                            {},
                        )
        except TypeError as exc:  # a reader refused an option (e.g. --topic for a CSV)
            refuse_option(data, exc)
        except DataError as exc:  # the calibration cannot compensate (e.g. rank-deficient M)
            fail(f"{calibration}: {exc}", EXIT_DATA)
    if written or stream is None:
        typer.echo(f"compensated {written} samples -> {output}")
    if stream is not None:
        typer.echo(
            f"compensated {mag_written} magnetometer samples ({stream.topic}, at their own rate) "
            f"-> {mag_out}"
        )
    if last_plan is not None and last_plan.state is not None:
        for k in last_plan.thermal:
            below = last_plan.state.below.get(k, 0)
            above = last_plan.state.above.get(k, 0)
            if below or above:
                typer.echo(
                    f"imukit: note: {k}: {below + above} samples outside the fitted temperature "
                    f"range ({below} below, {above} above): clamped to the range end and flagged",
                    err=True,
                )
