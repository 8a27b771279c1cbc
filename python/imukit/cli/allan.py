"""``imukit allan RECORDING.csv -o noise.json``: Allan deviation and noise terms.

Reads the recording in chunks (memory set by the longest tau, not by the file),
streams each sensor's columns through :class:`imukit.noise.AllanStream`, fits the
noise terms and writes the noise file (:mod:`imukit.noise.noise_file`), and
optionally a plot per sensor. Columns are found by name (``gyr*``/``gyro*``/
``w*``/``omega*`` for the gyroscope, ``acc*``/``a*`` for the accelerometer) or
chosen with ``--columns``; the time column (``t``, ``time``, ``timestamp``, with
an ``_ns``/``_us``/``_ms``/``_s`` suffix or ``[ns]``) gives the rate when
``--rate`` is not given, and is checked for even sampling.
"""

from __future__ import annotations

import contextlib
import math
import re
import sys
from collections.abc import Iterator
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, cast

import numpy as np
import typer

from imukit.cli.app import EXIT_DATA, EXIT_USAGE, app, fail
from imukit.earth import STANDARD_GRAVITY
from imukit.noise import units
from imukit.noise.allan import DEFAULT_MEMORY, ONE_SIGMA, AllanStream
from imukit.noise.allan import Method as AllanMethod
from imukit.noise.csv_stream import CsvError, CsvTable, iter_chunks, open_table
from imukit.noise.noise_file import NoiseFile, SensorNoise
from imukit.noise.plot import plot_allan

_TIME_NAMES = re.compile(
    r"^(t|time|timestamp|stamp|time_?stamp)(_?(s|ms|us|ns))?(\s*\[(s|ms|us|ns)\])?$", re.I
)
_COUNTER_NAMES = re.compile(r"^(n_?samples?|samples?|index|idx|part|seq|counter)$", re.I)
_GYRO_NAMES = re.compile(r"(gyr|gyro|omega|^w_|^w[xyz]\b|^g[xyz]$)", re.I)
_ACCEL_NAMES = re.compile(r"(acc|^a_|^a[xyz]\b|^f[xyz]$)", re.I)
_TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
POOR_FIT_CHI2 = 5.0
"""Reduced chi-square above which the fit is reported as poor."""
UNEVEN_TOLERANCE = 0.05
"""Largest relative deviation of a sample interval from 1/rate accepted as even."""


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


def _time_unit(name: str) -> str:
    n = name.strip().lower()
    m = re.search(r"\[(ns|us|ms|s)\]$", n) or re.search(r"_(ns|us|ms|s)$", n)
    return m.group(1) if m else "s"


def _classify(table: CsvTable, columns: str | None) -> tuple[int | None, dict[str, list[int]]]:
    names = table.names
    time_col = next((i for i, n in enumerate(names) if _TIME_NAMES.match(n.strip())), None)
    if columns:
        chosen = [table.index(c.strip()) for c in columns.split(",") if c.strip()]
    else:
        chosen = [
            i for i, n in enumerate(names) if i != time_col and not _COUNTER_NAMES.match(n.strip())
        ]
    groups: dict[str, list[int]] = {"gyroscope": [], "accelerometer": [], "sensor": []}
    for i in chosen:
        n = names[i].strip()
        if _GYRO_NAMES.search(n):
            groups["gyroscope"].append(i)
        elif _ACCEL_NAMES.search(n):
            groups["accelerometer"].append(i)
        else:
            groups["sensor"].append(i)
    return time_col, {k: v for k, v in groups.items() if v}


def _scale(unit: str, si: str) -> float:
    return float(units.convert(1.0, unit, si)) if unit != si else 1.0


def _resampled(
    chunks: Iterator[tuple[Any, Any]], rate: float, scale_t: float
) -> Iterator[tuple[Any, Any]]:
    """Linear interpolation of (t, values) chunks onto t_first + k / rate."""
    t_first: Any = None
    k = 0
    prev_t: Any = None
    prev_v: Any = None
    for t_raw, v in chunks:
        if t_first is None:
            t_first = t_raw[0]
        # Subtract in the file's own type first: int64 nanoseconds stay exact.
        t = (t_raw - t_first).astype(np.float64) * scale_t
        if prev_t is not None:
            t = np.concatenate([[prev_t], t])
            v = np.vstack([prev_v, v])
        end = math.floor(t[-1] * rate + 1e-9)
        grid = np.arange(k, end + 1) / rate
        out = np.column_stack([np.interp(grid, t, v[:, j]) for j in range(v.shape[1])])
        k = end + 1
        prev_t, prev_v = float(t[-1]), v[-1:]
        yield None, out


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
        Path, typer.Argument(help="CSV recording of a static sensor (one row per sample).")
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
            "analyse; default all but time and counters. Gyroscope columns are "
            "recognised by name (gyr*, gyro*, w*), accelerometer by acc*, a*.",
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
            "(default: the file's '# units:' line, else rad/s).",
        ),
    ] = None,
    accel_unit: Annotated[
        str | None,
        typer.Option(
            "--accel-unit",
            help="Unit of the accelerometer columns: m/s^2 or g "
            "(default: the file's '# units:' line, else m/s^2).",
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
            help="Unit of the time column: s, ms, us or ns (default: from its name, else s).",
        ),
    ] = None,
) -> None:
    """Allan deviation of a static recording, fitted noise terms -> noise JSON."""
    try:
        table = open_table(recording)
    except CsvError as exc:
        fail(str(exc), EXIT_USAGE)
    try:
        time_col, groups = _classify(table, columns)
    except CsvError as exc:
        fail(str(exc), EXIT_USAGE)
    if not groups:
        fail(f"{recording}: no data columns to analyse (columns: {', '.join(table.names)})")
    gu = gyro_unit or table.units.get("gyro") or "rad/s"
    au = accel_unit or table.units.get("accel") or "m/s^2"
    if gu not in ("rad/s", "deg/s"):
        fail(f"--gyro-unit must be rad/s or deg/s; got {gu!r}")
    if au not in ("m/s^2", "g"):
        fail(f"--accel-unit must be m/s^2 or g; got {au!r}")
    if method is Method.modified:
        fail(
            "--method modified: the noise terms are fitted to the Allan variance, which the "
            "modified variance is not; use --method overlapping or total (the modified "
            "curve is available from imukit.noise.allan(..., method='modified'))"
        )
    if "sensor" in groups and unit is None:
        names = ", ".join(table.names[i] for i in groups["sensor"])
        fail(
            f"columns {names} are neither gyroscope nor accelerometer by name: give --unit "
            "(e.g. rad/s or m/s^2), or rename them (gyr_x, acc_x, ...), or pick --columns"
        )
    group_unit = {"gyroscope": "rad/s", "accelerometer": "m/s^2", "sensor": unit}
    group_scale = {
        "gyroscope": _scale(gu, "rad/s"),
        "accelerometer": _scale(au, "m/s^2"),
        "sensor": 1.0,
    }

    t_unit = time_unit or (_time_unit(table.names[time_col]) if time_col is not None else "s")
    if t_unit not in _TIME_SCALE:
        fail(f"--time-unit must be s, ms, us or ns; got {t_unit!r}")
    scale_t = _TIME_SCALE[t_unit]
    integer_time = t_unit in ("us", "ns")
    order = [i for g in groups.values() for i in g]
    try:
        chunks = iter_chunks(table, order, time_column=time_col, integer_time=integer_time)
        first_t, first_v = next(chunks)
    except CsvError as exc:
        fail(str(exc), EXIT_USAGE)
    except StopIteration:
        fail(f"{recording}: no data rows")

    if rate is None:
        if first_t is None or len(first_t) < 3:
            fail("give --rate (Hz): the file has no time column to take it from")
        dt = np.diff(first_t).astype(np.float64) * scale_t
        med = float(np.median(dt))
        if not med > 0:
            fail(f"{recording}: the time column does not increase (median step {med} s)")
        rate = 1.0 / med
    if not (math.isfinite(rate) and rate > 0):
        fail(f"--rate must be a positive sample rate in Hz; got {rate}")

    def all_chunks() -> Iterator[tuple[Any, Any]]:
        yield first_t, first_v
        yield from chunks

    stream: Iterator[tuple[Any, Any]] = all_chunks()
    if uneven is Uneven.resample:
        if time_col is None:
            fail("--uneven resample needs a time column")
        stream = _resampled(stream, rate, scale_t)

    try:
        streams = {
            g: AllanStream(
                rate,
                taus=taus.value,
                method=cast(AllanMethod, method.value),
                unit=group_unit[g],
                n_samples=table.rows,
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
    show = table.rows >= 1_000_000 or sys.stderr.isatty()
    bar: Any = (
        typer.progressbar(length=table.rows, label="allan", file=sys.stderr)
        if show
        else contextlib.nullcontext(_NoBar())
    )
    try:
        with bar as progress:
            for t, v in stream:
                if t is not None and uneven is Uneven.refuse:
                    _check_even(t, prev_t, scale_t, nominal, count, recording)
                    prev_t = t[-1]
                pos = 0
                for g, cols in groups.items():
                    block = v[:, pos : pos + len(cols)] * group_scale[g]
                    pos += len(cols)
                    streams[g].update(block)
                    sums[g] += np.sum(block, axis=0)
                count += len(v)
                progress.update(len(v))
    except CsvError as exc:
        fail(str(exc), EXIT_USAGE)
    except ValueError as exc:
        fail(f"{recording}: {exc}", EXIT_DATA)

    _check_units(groups, sums, count, au, gu)
    sensors: dict[str, SensorNoise] = {}
    for g, s in streams.items():
        try:
            res = s.result()
            terms = res.fit(gauss_markov=gauss_markov)
        except ValueError as exc:
            fail(f"{recording} ({g}): {exc}", EXIT_DATA)
        axes = tuple(table.names[i] for i in groups[g])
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


def _check_even(
    t: Any, prev_t: Any, scale_t: float, nominal: float, count: int, recording: Path
) -> None:
    tt = t if prev_t is None else np.concatenate([[prev_t], t])
    dt = np.diff(tt).astype(np.float64) * scale_t
    off = np.abs(dt - nominal) > UNEVEN_TOLERANCE * nominal
    if np.any(off):
        bad = int(np.argmax(off))
        # 1-based data row of the sample that ends the bad step.
        row = count + bad + (2 if prev_t is None else 1)
        fail(
            f"{recording}: timestamps are uneven: the step before data row {row} is "
            f"{dt[bad]:.6g} s against 1/rate = {nominal:.6g} s ({int(off.sum())} of {len(dt)} "
            f"steps in this block off by more than {UNEVEN_TOLERANCE:.0%}; steps range "
            f"{dt.min():.6g} to {dt.max():.6g} s). Use --uneven resample to interpolate onto "
            "an even grid, or --uneven ignore to treat the samples as even",
            EXIT_DATA,
        )


def _check_units(
    groups: dict[str, list[int]], sums: dict[str, Any], count: int, au: str, gu: str
) -> None:
    if count == 0:
        return
    if "accelerometer" in groups and len(groups["accelerometer"]) == 3:
        norm = float(np.linalg.norm(sums["accelerometer"] / count))
        if au == "m/s^2" and 0.5 < norm < 1.5:
            fail(
                f"the accelerometer's mean norm is {norm:.3g} m/s^2, about 1: the data looks "
                "like g, not m/s^2; pass --accel-unit g"
            )
        if au == "g" and 5.0 < norm / STANDARD_GRAVITY < 15.0:
            fail(
                f"the accelerometer's mean norm is {norm / STANDARD_GRAVITY:.3g} g, about 9.8: "
                "the data looks like m/s^2, not g; pass --accel-unit m/s^2"
            )
    if "gyroscope" in groups:
        mean = np.abs(sums["gyroscope"] / count)
        if gu == "rad/s" and float(mean.max()) > 0.5:
            typer.echo(
                f"imukit: warning: the gyroscope's mean rate reaches {mean.max():.3g} rad/s: "
                "a static recording reads ~0; if the data is in deg/s pass --gyro-unit deg/s, "
                "and the Allan deviation assumes the sensor did not move",
                err=True,
            )
