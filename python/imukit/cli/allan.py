"""``imukit allan RECORDING -o noise.json``: Allan deviation and noise terms.

Reads the recording in chunks through :func:`imukit.io.iter_chunks` (any format
imukit reads: CSV, EuRoC, imucal, ROS bags, ULog; memory set by the longest tau,
not by the file), streams each sensor's axes through
:class:`imukit.noise.AllanStream`, fits the noise terms and writes the noise file
(:mod:`imukit.noise.noise_file`), and optionally a plot per sensor. The reader
finds the gyroscope, accelerometer, time and counter columns; other numeric
columns form the sensor ``sensor`` (its unit given with ``--unit``). ``--columns``
picks the columns to analyse by file name (or 0-based number); the time stamps
give the rate when ``--rate`` is not given, and are checked for even sampling.
Units the file does not state are rad/s and m/s^2 (not guessed: a static
recording is where a wrong unit must be named, see :mod:`imukit.units`).
"""

from __future__ import annotations

import contextlib
import itertools
import math
import sys
from collections.abc import Generator, Iterator
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, cast

import numpy as np
import typer

from imukit import units
from imukit._arrays import FloatArray
from imukit.cli.root import EXIT_DATA, EXIT_USAGE, app, fail
from imukit.io import ReadError, Recording, iter_chunks
from imukit.noise.allan import DEFAULT_MEMORY, ONE_SIGMA, AllanStream
from imukit.noise.allan import Method as AllanMethod
from imukit.noise.noise_file import NoiseFile, SensorNoise
from imukit.noise.plot import plot_allan
from imukit.noise.sampling import (
    ReaderProgress,
    check_even,
    count_rows,
    resample_even,
    seconds_since,
)
from imukit.units import likely_accel_unit, likely_gyro_unit, parse_unit

POOR_FIT_CHI2 = 5.0
"""Reduced chi-square above which the fit is reported as poor."""

_GROUP_FIELD = {"gyroscope": "gyro", "accelerometer": "accel"}
_DEFAULT_UNIT = {"gyro": "rad/s", "accel": "m/s^2"}


class Taus(StrEnum):
    """Which averaging times."""

    octave = "octave"
    decade = "decade"
    log = "log"
    all = "all"


class Method(StrEnum):
    """Member of the Allan family."""

    overlapping = "overlapping"
    modified = "modified"
    total = "total"


class Uneven(StrEnum):
    """What to do with uneven timestamps."""

    refuse = "refuse"
    resample = "resample"
    ignore = "ignore"


@dataclass(frozen=True)
class _Channel:
    """One analysable column: its name in the file, sensor group and place in a Recording."""

    name: str
    group: str  # "gyroscope", "accelerometer" or "sensor"
    field: str  # "gyro", "accel" or "extra"
    key: int | str  # axis number, or the extra column's name
    number: int | None  # 0-based column number in the file, when the format has columns


def _channels(rec: Recording) -> list[_Channel]:
    """The columns of ``rec`` that can be analysed, in file order where known."""
    file_cols = [str(c) for c in rec.source.get("columns", [])]
    axes = rec.source.get("axes", {})

    def number(name: str) -> int | None:
        return file_cols.index(name) if name in file_cols else None

    out: list[_Channel] = []
    for group, fld in _GROUP_FIELD.items():
        data = getattr(rec, fld)
        if data is None:
            continue
        names = list(axes.get(fld, []))
        for j in range(data.shape[1]):
            if j < len(names):
                name = str(names[j])
            else:
                name = f"{fld[0]}{'xyz'[j]}" if data.shape[1] == 3 else f"{fld[0]}{j + 1}"
            out.append(_Channel(name, group, fld, j, number(name)))
    counter = rec.source.get("sample_column")
    for key, v in rec.extra.items():
        if key != counter and v.dtype.kind in "fiu":
            out.append(_Channel(key, "sensor", "extra", key, number(key)))
    return out


def _select(rec: Recording, recording: Path, columns: str | None) -> dict[str, list[_Channel]]:
    """The channels to analyse by group: ``--columns`` (names or numbers) or all."""
    available = _channels(rec)
    if columns:
        chosen: list[_Channel] = []
        for word in (c.strip() for c in columns.split(",")):
            if not word:
                continue
            hit = next((c for c in available if c.name.strip() == word), None)
            if hit is None and word.isdigit():
                hit = next((c for c in available if c.number == int(word)), None)
            if hit is None:
                names = ", ".join(str(c) for c in rec.source.get("columns", [])) or ", ".join(
                    c.name for c in available
                )
                fail(
                    f"{recording}: no column {word!r} to analyse; the columns are {names} "
                    "(time and sample counters cannot be analysed)"
                )
            chosen.append(hit)
    else:
        chosen = available
    groups: dict[str, list[_Channel]] = {"gyroscope": [], "accelerometer": [], "sensor": []}
    for c in chosen:
        groups[c.group].append(c)
    return {k: v for k, v in groups.items() if v}


def _values(rec: Recording, order: list[_Channel]) -> FloatArray:
    """(K, len(order)) samples of the chosen channels, SI as the reader gives them."""
    cols = []
    for c in order:
        if c.field == "extra":
            cols.append(np.asarray(rec.extra[cast(str, c.key)], dtype=np.float64))
        else:
            data = getattr(rec, c.field)
            cols.append(data[:, cast(int, c.key)])
    return np.column_stack(cols) if cols else np.empty((len(rec), 0))


def _open(
    recording: Path, progress: ReaderProgress, options: dict[str, Any]
) -> tuple[Recording, Iterator[Recording]]:
    try:
        chunks = iter_chunks(recording, progress=progress, **options)
        first = next(chunks)
    except ReadError as exc:
        fail(str(exc), EXIT_USAGE)
    except StopIteration:
        fail(f"{recording}: no data rows")
    return first, chunks


class _NoBar:
    def update(self, n: int) -> None:
        pass


def _summary(name: str, terms: Any, axes: tuple[str, ...]) -> str:
    if terms.unit == "rad/s":
        show = {
            "noise_density": "deg/sqrt(h)",
            "bias_instability": "deg/h",
            "random_walk": "deg/h/sqrt(h)",
        }
    elif terms.unit == "m/s^2":
        show = {
            "noise_density": "m/s/sqrt(h)",
            "bias_instability": "ug",
            "random_walk": "m/s^2/sqrt(h)",
        }
    else:
        show = {k: terms.units()[k] for k in ("noise_density", "bias_instability", "random_walk")}
    lines = [f"{name} ({terms.unit or 'unit unknown'}):"]
    for a, ax in enumerate(axes):
        parts = []
        for term, u in show.items():
            v = getattr(terms, term)[a]
            s = getattr(terms, f"{term}_std")[a]
            if u != terms.units()[term]:
                v = float(units.convert(v, terms.units()[term], u))
                s = float(units.convert(s, terms.units()[term], u))
            parts.append(f"{term} {v:.4g} +/- {s:.2g} {u}")
        lines.append(f"  {ax}: " + ", ".join(parts))
    return "\n".join(lines)


@app.command("allan")
def allan_command(
    recording: Annotated[
        Path,
        typer.Argument(
            help="Recording of a static sensor: CSV (one row per sample), EuRoC, imucal, "
            "ROS bag or ULog (see imukit.io)."
        ),
    ],
    output: Annotated[
        Path,
        typer.Option(
            "-o", "--output", help="Noise file to write (imukit.noise JSON).", dir_okay=False
        ),
    ],
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            help="PNG of the Allan deviation (one per sensor: "
            "NAME.gyroscope.png, NAME.accelerometer.png when there are two).",
            dir_okay=False,
        ),
    ] = None,
    columns: Annotated[
        str | None,
        typer.Option(
            "--columns",
            help="Comma-separated column names (or 0-based numbers) to "
            "analyse; default all but time and counters. Gyroscope and accelerometer "
            "columns are recognised by name (gx, gyr_x, w_RS_S_x; ax, acc_x, ...).",
        ),
    ] = None,
    rate: Annotated[
        float | None,
        typer.Option("--rate", help="Sample rate in Hz (default: from the time column)."),
    ] = None,
    gyro_unit: Annotated[
        str | None,
        typer.Option(
            "--gyro-unit",
            help="Unit of the gyroscope columns: rad/s or deg/s "
            "(default: the unit the file states, else rad/s).",
        ),
    ] = None,
    accel_unit: Annotated[
        str | None,
        typer.Option(
            "--accel-unit",
            help="Unit of the accelerometer columns: m/s^2 or g "
            "(default: the unit the file states, else m/s^2).",
        ),
    ] = None,
    unit: Annotated[
        str | None,
        typer.Option(
            "--unit",
            help="Unit of columns that are neither gyroscope nor "
            "accelerometer by name (e.g. rad/s); they form the sensor 'sensor'.",
        ),
    ] = None,
    taus: Annotated[Taus, typer.Option("--taus", help="Averaging times.")] = Taus.octave,
    method: Annotated[Method, typer.Option("--method", help="Allan variance kind.")] = (
        Method.overlapping
    ),
    gauss_markov: Annotated[
        bool, typer.Option("--gauss-markov", help="Also fit a Gauss-Markov term.")
    ] = False,
    uneven: Annotated[
        Uneven,
        typer.Option(
            "--uneven",
            help="Uneven timestamps: refuse (exit 1), resample "
            "(linear interpolation onto 1/rate), or ignore (treat as even).",
        ),
    ] = Uneven.refuse,
    confidence: Annotated[
        float,
        typer.Option(
            "--confidence",
            min=0.01,
            max=0.999,
            help="Probability covered by the Allan deviation's band (default 1 sigma).",
        ),
    ] = ONE_SIGMA,
    memory_mib: Annotated[
        float,
        typer.Option(
            "--memory-mib",
            min=1.0,
            help="Memory (MiB) per sensor for the streaming sums; longer taus go "
            "through a temporary file.",
        ),
    ] = DEFAULT_MEMORY / 2**20,
    time_unit: Annotated[
        str | None,
        typer.Option(
            "--time-unit",
            help="Unit of the time column: s, ms, us or ns (default: from its name or the "
            "file, else s; integer stamps by their step).",
        ),
    ] = None,
) -> None:
    """Allan deviation of a static recording, fitted noise terms -> noise JSON."""
    if not recording.exists():
        fail(f"cannot read {recording}: no such file or folder", EXIT_USAGE)
    if gyro_unit is not None and gyro_unit not in ("rad/s", "deg/s"):
        fail(f"--gyro-unit must be rad/s or deg/s; got {gyro_unit!r}")
    if accel_unit is not None and accel_unit not in ("m/s^2", "g"):
        fail(f"--accel-unit must be m/s^2 or g; got {accel_unit!r}")
    if time_unit is not None and time_unit not in ("s", "ms", "us", "ns"):
        fail(f"--time-unit must be s, ms, us or ns; got {time_unit!r}")
    if method is Method.modified:
        fail(
            "--method modified: the noise terms are fitted to the Allan variance, which the "
            "modified variance is not; use --method overlapping or total (the modified "
            "curve is available from imukit.noise.allan(..., method='modified'))"
        )
    flags = {"accel_unit": accel_unit, "gyro_unit": gyro_unit, "time_unit": time_unit}
    options: dict[str, Any] = {k: v for k, v in flags.items() if v is not None}
    # a single-axis sensor (t, rate) is a recording too: its columns form "sensor"
    options["require_imu"] = False
    state = ReaderProgress()
    first, chunks = _open(recording, state, options)
    # Units the file does not state are rad/s and m/s^2, not the reader's guess: the
    # check after reading names the mistake and the flag that fixes it.
    decided = first.source.get("units_decided", {})
    defaults = {
        f"{q}_unit": _DEFAULT_UNIT[q]
        for q in ("accel", "gyro")
        if f"{q}_unit" not in options and str(decided.get(q, "")).startswith("guessed")
    }
    if defaults:
        if isinstance(chunks, Generator):
            chunks.close()  # the file of the first pass
        options.update(defaults)
        state = ReaderProgress()
        first, chunks = _open(recording, state, options)
        decided = first.source.get("units_decided", {})
    for w in first.warnings:
        typer.echo(f"imukit: warning: {w}", err=True)
    declared = {q: str(decided.get(q, first.units.get(q, ""))) for q in ("accel", "gyro")}
    groups = _select(first, recording, columns)
    if not groups:
        fail(f"{recording}: no data columns to analyse ({first!r})")
    for g in ("gyroscope", "accelerometer"):
        if g in groups and first.units.get(_GROUP_FIELD[g]) == "counts":
            fail(
                f"{recording}: the {g} is in raw counts; the noise terms need physical units: "
                "convert the recording first (imukit apply) or pick other --columns"
            )
    if "sensor" in groups and unit is None:
        names = ", ".join(c.name for c in groups["sensor"])
        fail(
            f"columns {names} are neither gyroscope nor accelerometer by name: give --unit "
            "(e.g. rad/s or m/s^2), or rename them (gyr_x, acc_x, ...), or pick --columns"
        )
    group_unit = {"gyroscope": "rad/s", "accelerometer": "m/s^2", "sensor": unit}
    order = [c for cs in groups.values() for c in cs]
    t0: Any = None
    if first.t_ns is not None:
        t0 = first.t_ns[0]
    elif first.t is not None:
        t0 = first.t[0]
    has_time = t0 is not None
    first_t = seconds_since(first, t0) if has_time else None

    if rate is None:
        if first_t is None or len(first_t) < 3:
            fail("give --rate (Hz): the file has no time column to take it from")
        med = float(np.median(np.diff(first_t)))
        if not med > 0:
            fail(f"{recording}: the time column does not increase (median step {med} s)")
        rate = 1.0 / med
    if not (math.isfinite(rate) and rate > 0):
        fail(f"--rate must be a positive sample rate in Hz; got {rate}")

    if uneven is Uneven.resample and not has_time:
        fail("--uneven resample needs a time column")
    try:
        n_rows, ahead = count_rows(first, chunks, state)
    except ReadError as exc:
        fail(str(exc), EXIT_USAGE)

    def all_chunks() -> Iterator[tuple[Any, Any]]:
        yield first_t, _values(first, order)
        for rec in itertools.chain(ahead, chunks):
            yield (seconds_since(rec, t0) if has_time else None), _values(rec, order)

    stream: Iterator[tuple[Any, Any]] = all_chunks()
    if uneven is Uneven.resample:
        stream = resample_even(stream, rate)

    try:
        streams = {
            g: AllanStream(
                rate,
                taus=taus.value,
                method=cast(AllanMethod, method.value),
                unit=group_unit[g],
                n_samples=n_rows,
                confidence=confidence,
                memory=memory_mib * 2**20,
            )
            for g in groups
        }
    except ValueError as exc:
        fail(f"{recording}: {exc}", EXIT_DATA)
    sums = {g: np.zeros(len(cols)) for g, cols in groups.items()}
    count = 0
    prev_t: Any = None
    nominal = 1.0 / rate
    show = n_rows >= 1_000_000 or sys.stderr.isatty()
    bar: Any = (
        typer.progressbar(length=max(state.total, 1), label="allan", file=sys.stderr)
        if show
        else contextlib.nullcontext(_NoBar())
    )
    shown = 0
    try:
        with bar as progress:
            for t, v in stream:
                if t is not None and uneven is Uneven.refuse:
                    check_even(t, prev_t, nominal, count)
                    prev_t = t[-1]
                pos = 0
                for g, cols in groups.items():
                    block = v[:, pos : pos + len(cols)]
                    pos += len(cols)
                    streams[g].update(block)
                    sums[g] += np.sum(block, axis=0)
                count += len(v)
                progress.update(state.done - shown)
                shown = state.done
    except ReadError as exc:
        fail(str(exc), EXIT_USAGE)
    except ValueError as exc:
        fail(f"{recording}: {exc}", EXIT_DATA)

    _check_units(groups, sums, count, declared)
    sensors: dict[str, SensorNoise] = {}
    for g, s in streams.items():
        try:
            res = s.result()
            terms = res.fit(gauss_markov=gauss_markov)
        except ValueError as exc:
            fail(f"{recording} ({g}): {exc}", EXIT_DATA)
        axes = tuple(c.name for c in groups[g])
        sensors[g] = SensorNoise(terms=terms, axes=axes, allan=res)
        worst = float(np.max(terms.chi2_reduced))
        if worst > POOR_FIT_CHI2:
            typer.echo(
                f"imukit: warning: {g}: the noise model fits poorly (reduced chi-square up "
                f"to {worst:.3g}): the recording may not be static (motion, temperature "
                "drift); the terms are not trustworthy",
                err=True,
            )
    noise = NoiseFile(sensors=sensors, source=recording.name)
    try:
        noise.save(output)
    except OSError as exc:
        fail(f"cannot write {output}: {exc.strerror or exc}")
    for g, sn in sensors.items():
        typer.echo(_summary(g, sn.terms, sn.axes))
    typer.echo(f"wrote {output}")
    if plot is not None:
        for g, sn in sensors.items():
            target = plot if len(sensors) == 1 else plot.with_name(f"{plot.stem}.{g}{plot.suffix}")
            display = {"gyroscope": "deg/h", "accelerometer": "ug"}.get(g)
            assert sn.allan is not None
            try:
                plot_allan(
                    sn.allan,
                    target,
                    terms=sn.terms,
                    unit=display,
                    axis_names=sn.axes,
                    title=f"{recording.name}: {g}",
                )
            except ImportError:
                fail("--plot needs matplotlib: pip install 'imukit[plot]'")
            except OSError as exc:
                fail(f"cannot write {target}: {exc.strerror or exc}")
            typer.echo(f"wrote {target}")


def _in_unit(si_value: float, quantity: str, unit: str) -> float:
    """``si_value`` expressed in the unit the data was read in (the reader converted it)."""
    u = parse_unit(unit, quantity)
    return si_value / u.scale if u is not None and u.scale else si_value


def _check_units(
    groups: dict[str, list[_Channel]], sums: dict[str, Any], count: int, declared: dict[str, str]
) -> None:
    """Name a unit mistake (:mod:`imukit.units`) on the mean of the static recording."""
    if count == 0:
        return
    acc = groups.get("accelerometer", [])
    au = declared["accel"]
    if len(acc) == 3 and au in ("m/s^2", "g"):
        norm = _in_unit(float(np.linalg.norm(sums["accelerometer"] / count)), "accel", au)
        likely, _ = likely_accel_unit([norm])
        if au == "m/s^2" and likely == "g":
            fail(
                f"the accelerometer's mean norm is {norm:.3g} m/s^2, about 1: the data looks "
                "like g, not m/s^2; pass --accel-unit g"
            )
        if au == "g" and likely == "m/s^2":
            fail(
                f"the accelerometer's mean norm is {norm:.3g} g, about 9.8: "
                "the data looks like m/s^2, not g; pass --accel-unit m/s^2"
            )
    if "gyroscope" in groups and declared["gyro"] == "rad/s":
        mean = float(np.linalg.norm(sums["gyroscope"] / count))
        if likely_gyro_unit([mean], context="resting")[0] == "deg/s":
            typer.echo(
                f"imukit: warning: the gyroscope's mean rate reaches {mean:.3g} rad/s: "
                "a static recording reads ~0; if the data is in deg/s pass --gyro-unit deg/s, "
                "and the Allan deviation assumes the sensor did not move",
                err=True,
            )
