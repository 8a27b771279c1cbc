"""``imukit simulate``: write a simulated session as CSV plus its truth JSON.

Subcommands ``handheld``, ``tumble`` and ``rate-table`` call
:func:`imukit.sim.handheld`, :func:`imukit.sim.tumble` and
:func:`imukit.sim.rate_table`; the CSV and JSON layouts are in
:mod:`imukit.sim.files`.
"""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer

from imukit.cli.groups import simulate_app
from imukit.cli.options import memory_fits, nonnegative
from imukit.cli.outputs import check_outputs
from imukit.cli.recording_options import SampleRateOption
from imukit.cli.root import EXIT_USAGE, fail
from imukit.cli.site_options import GravityOption, HeightOption, LatitudeOption, site_latitude
from imukit.errors import error_source

if TYPE_CHECKING:  # imukit.sim loads scipy: at run time, not for --help
    from imukit import sim
    from imukit.sim.scenarios import Simulation


class Units(StrEnum):
    """Output units of the simulated sensors."""

    si = "si"
    counts = "counts"


class Imu(StrEnum):
    """Which IMU truth to simulate."""

    mems = "mems"
    ideal = "ideal"


OutputOpt = Annotated[
    Path,
    typer.Option(
        "-o",
        "--output",
        help="CSV to write: '# units:' line, header t,ax,ay,az,gx,gy,gz, one row per sample "
        "(t in s; accel m/s^2 and gyro rad/s, or counts with --units counts).",
        dir_okay=False,
    ),
]
TruthOpt = Annotated[
    Path | None,
    typer.Option(
        "--truth",
        help="Truth JSON to write (every truth parameter with units, seed, known "
        "orientations/rates). Default: the CSV path with suffix .truth.json.",
        dir_okay=False,
    ),
]
SeedOpt = Annotated[int, typer.Option("--seed", min=0, help="Seed of the noise and geometry.")]
ImuSeedOpt = Annotated[
    int | None,
    typer.Option("--imu-seed", min=0, help="Seed of the MEMS error draw (default: --seed)."),
]
UnitsOpt = Annotated[
    Units | None,
    typer.Option(
        "--units",
        help="Output units of the MEMS preset: si (m/s^2, rad/s) or counts (raw LSB: "
        "2048 LSB/g, 16.4 LSB/(deg/s)). Default si.",
        case_sensitive=False,
    ),
]
ImuOpt = Annotated[
    Imu,
    typer.Option(
        "--imu", help="mems: realistic consumer MEMS errors and noise; ideal: error-free."
    ),
]
ImuTruthOpt = Annotated[
    Path | None,
    typer.Option(
        "--imu-from",
        help="Take the IMU truth from this truth JSON (written by imukit simulate) "
        "instead of --imu.",
        exists=False,
        dir_okay=False,
    ),
]


def _site(latitude: float | None, rate: float | None) -> tuple[float, float]:
    """(latitude, rate) with the simulation's defaults for those not given."""
    from imukit.sim.scenarios import DEFAULT_RATE_HZ

    return (
        site_latitude(latitude),
        DEFAULT_RATE_HZ if rate is None else rate,
    )


def _sampled(rate_hz: float, spans: dict[str, float]) -> None:
    """Refuse (exit 2) a time option that gives no sample at ``rate_hz``, naming its flag
    (the simulator names its keyword: ``rest_s`` for ``--rest``).
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        return  # the simulator refuses the rate itself
    for flag, seconds in spans.items():
        if math.isfinite(seconds) and round(seconds * rate_hz) < 1:
            fail(
                f"{flag} {seconds:g} s gives no sample at {rate_hz:g} Hz: give a longer time "
                "or a higher --rate"
            )


GyroSgOpt = Annotated[
    float,
    typer.Option(
        "--gyro-g-sensitivity",
        min=0.0,
        help="With --imu mems: 1-sigma of each element of the gyro g-sensitivity S_g, "
        "[(rad/s)/(m/s^2)] (raw_g = M_g w + S_g a + b_g; consumer parts ~1e-4).",
    ),
]


LayoutOpt = Annotated[
    str | None,
    typer.Option(
        "--layout",
        help="A redundant cluster of accelerometers and of gyroscopes: cone[:N], dodecahedron "
        "or triads[:K] (CSV columns t,a1..aN,g1..gN). Default: one orthogonal triad.",
    ),
]


def _redundant(
    layout: str, imu: Imu, imu_from: Path | None, units: Units | None, seed: int, sg: float
) -> sim.ImuTruth:

    from imukit.models import geometry
    from imukit.sim.redundant import ideal_redundant, redundant_truth

    if imu_from is not None or sg:
        fail("--layout builds its own truth: drop --imu-from / --gyro-g-sensitivity")
    with error_source("--layout"):
        axes = geometry.by_name(layout)
    if imu is Imu.ideal:
        if units is Units.counts:
            fail("--units counts needs a sensor with a nominal LSB size: use --imu mems")
        return ideal_redundant(axes)
    return redundant_truth(axes, seed, units=(units or Units.si).value)


def _imu(
    imu: Imu,
    imu_from: Path | None,
    units: Units | None,
    seed: int,
    gyro_g_sensitivity: float,
    layout: str | None = None,
) -> sim.ImuTruth:
    from imukit import sim

    if layout is not None and layout.strip().lower() != "orthogonal":
        return _redundant(layout, imu, imu_from, units, seed, gyro_g_sensitivity)
    if gyro_g_sensitivity and (imu_from is not None or imu is Imu.ideal):
        fail("--gyro-g-sensitivity goes with --imu mems (a truth file states its own S_g)")
    if imu_from is not None:
        try:
            truth, _ = sim.read_truth(imu_from)
        except OSError as exc:
            fail(f"cannot read --imu-from {imu_from}: {exc.strerror or exc}")
        if units is not None and truth.accelerometer.units != units.value:
            fail(
                f"--units {units.value} contradicts the truth in {imu_from} "
                f"(its outputs are in {truth.accelerometer.units}); drop --units"
            )
        return truth
    if imu is Imu.ideal:
        if units is Units.counts:
            fail("--units counts needs a sensor with a nominal LSB size: use --imu mems")
        return sim.ImuTruth.ideal()
    return sim.ImuTruth.mems(
        seed, units=(units or Units.si).value, gyro_g_sensitivity=gyro_g_sensitivity
    )


def _saturation_notes(run: Simulation) -> None:
    """Say so on stderr when outputs sit at the range limit (inputs beyond it are lost)."""
    for name, st, y in (
        ("accelerometer", run.truth.accelerometer, run.accel),
        ("gyroscope", run.truth.gyroscope, run.gyro),
    ):
        limit = np.array([s.saturation for s in st.model.sensors])
        hit = int(np.count_nonzero(np.abs(y) >= limit))
        if hit:
            typer.echo(
                f"imukit: note: {hit} {name} outputs sit at saturation (+/- {limit.min():g} "
                f"{st.unit}): those inputs are beyond the sensor's range",
                err=True,
            )


PairsOpt = Annotated[
    Path | None,
    typer.Option(
        "--pairs",
        help="Also write the known-input pairs (in_x,in_y,in_z,out_1..out_3,condition) "
        "for imukit calibrate pairs: accelerometer for a tumble, gyroscope for a rate table.",
        dir_okay=False,
    ),
]


def _write_pairs(run: Simulation, pairs: Path | None, kind: str) -> None:
    from imukit import sim

    if pairs is None:
        return
    try:
        sim.write_pairs(pairs, run, kind)
    except OSError as exc:
        fail(f"cannot write {pairs}: {exc.strerror or exc}")
    typer.echo(f"wrote {pairs} ({kind} pairs: imukit calibrate pairs {pairs} --kind {kind})")


BYTES_PER_SAMPLE = 320
"""Memory of one simulated sample: time, raw and true accel and gyro, orientation,
and the intermediates of the noise and the CSV text (an upper estimate)."""


def _check(
    output: Path,
    truth: Path | None,
    pairs: Path | None,
    imu_from: Path | None,
    rate_hz: float,
    seconds: float,
) -> None:
    """Refuse unwritable outputs and sessions larger than memory before simulating."""
    check_outputs(
        {
            "--output": output,
            "--truth": truth if truth is not None else output.with_suffix(".truth.json"),
            "--pairs": pairs,
        },
        [imu_from],
    )
    memory_fits(
        "--rate",
        max(seconds, 0.0) * rate_hz * BYTES_PER_SAMPLE,
        f"{seconds:g} s at {rate_hz:g} Hz ({seconds * rate_hz:.3g} samples)",
    )


FaultOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--fault",
        help="Inject a fault, SENSOR:TYPE:TIME:SIZE (repeatable): SENSOR a<i> or g<i> (0-based), "
        "TYPE bias-jump, bias-ramp (per s), scale-factor (relative), stuck, noise (std), "
        "dropout (s, 0 = to the end) or saturation (limit); TIME in s; SIZE in output units. "
        "Recorded in the truth JSON.",
    ),
]


def _with_faults(run: Simulation, specs: list[str] | None, seed: int) -> Simulation:
    if not specs:
        return run
    from imukit.sim.faults import Fault, inject

    with error_source("--fault"):
        faults = [Fault.parse(s) for s in specs]
        faulted: Simulation = inject(run, faults, seed=seed)
    return faulted


def _write(run: Simulation, output: Path, truth: Path | None) -> None:
    from imukit import sim

    truth_path = truth if truth is not None else output.with_suffix(".truth.json")
    if truth_path.resolve() == output.resolve():
        fail("--truth must differ from --output")
    for flag, p in (("--output", output), ("--truth", truth_path)):
        if not p.parent.is_dir():
            fail(f"{flag} {p}: the directory {p.parent} does not exist")
    _saturation_notes(run)
    try:
        sim.write_outputs(output, truth_path, run)
    except OSError as exc:
        fail(f"cannot write {output} / {truth_path}: {exc.strerror or exc}")
    n = run.t.shape[0]
    typer.echo(
        f"wrote {output} ({n} samples, {n / run.rate_hz:g} s at {run.rate_hz:g} Hz; "
        f"accel in {run.truth.accelerometer.unit}, gyro in {run.truth.gyroscope.unit}) "
        f"and {truth_path}"
    )


def _band(text: str) -> tuple[float, float]:
    """``--tremor-band LOW,HIGH`` (Hz) as two floats, or exit 2 saying what is wrong."""
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        fail(f"--tremor-band must be LOW,HIGH in Hz (e.g. 1,12); got {text!r}", EXIT_USAGE)
    return lo, hi


@simulate_app.command("handheld")
def handheld(
    output: OutputOpt,
    truth: TruthOpt = None,
    seed: SeedOpt = 0,
    units: UnitsOpt = None,
    imu: ImuOpt = Imu.mems,
    imu_seed: ImuSeedOpt = None,
    imu_from: ImuTruthOpt = None,
    gyro_g_sensitivity: GyroSgOpt = 0.0,
    fault: FaultOpt = None,
    layout: LayoutOpt = None,
    poses: Annotated[
        int, typer.Option("--poses", min=1, help="Rest poses after the initial rest.")
    ] = 14,  # 15 rests with the initial one: what `calibrate field` recommends
    initial_rest_s: Annotated[
        float, typer.Option("--initial-rest", help="Initial rest [s].")
    ] = 10.0,
    rest_s: Annotated[float, typer.Option("--rest", help="Each later rest [s].")] = 3.0,
    rotation_s: Annotated[
        float, typer.Option("--rotation", help="Each rotation between rests [s].")
    ] = 2.0,
    tremor: Annotated[
        float,
        typer.Option(
            "--tremor",
            help="Hand tremor in the rests after the initial one: RMS angular rate per "
            "axis [mrad/s] (a hand: 1-10; 0: none).",
        ),
    ] = 0.0,
    tremor_band: Annotated[
        str,
        typer.Option("--tremor-band", help="Band of the tremor, LOW,HIGH [Hz]."),
    ] = "1,12",
    rate: SampleRateOption = None,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    g: GravityOption = None,
    magnetometer: Annotated[
        Path | None,
        typer.Option(
            "--magnetometer",
            help="Also write a magnetometer (hard and soft iron, misalignment to the IMU, "
            "its own rate) as t,mx,my,mz uT to this CSV, its truth beside it.",
        ),
    ] = None,
    mag_rate: Annotated[float, typer.Option(help="Magnetometer rate, Hz.")] = 100.0,
    mag_disturbance: Annotated[
        str | None,
        typer.Option(help="A disturbance over START,END s (5 uT along x), e.g. 20,24."),
    ] = None,
) -> None:
    """Hand-held session: initial rest, then rests in many poses joined by smooth rotations.

    At 100 Hz and latitude 45 deg unless --rate and --latitude say otherwise.
    """
    lat, rate_hz = _site(latitude, rate)
    from imukit import sim

    _check(output, truth, None, imu_from, rate_hz, initial_rest_s + poses * (rest_s + rotation_s))
    _sampled(
        rate_hz, {"--initial-rest": initial_rest_s, "--rest": rest_s, "--rotation": rotation_s}
    )
    t = _imu(
        imu, imu_from, units, seed if imu_seed is None else imu_seed, gyro_g_sensitivity, layout
    )
    nonnegative("--tremor", tremor, "mrad/s")  # here: the library sees it in rad/s
    band = _band(tremor_band)
    run = sim.handheld(
        t,
        poses,
        initial_rest_s=initial_rest_s,
        rest_s=rest_s,
        rotation_s=rotation_s,
        rate_hz=rate_hz,
        latitude=lat,
        height=height,
        g=g,
        seed=seed,
        tremor=tremor * 1e-3,
        tremor_band=band,
    )
    if not (math.isfinite(mag_rate) and 0 < mag_rate <= 10_000):
        fail(f"--mag-rate must be in (0, 10000] Hz; got {mag_rate}")  # before any file is written
    _write(_with_faults(run, fault, seed), output, truth)
    if magnetometer is not None:
        _write_magnetometer(run, magnetometer, mag_rate, mag_disturbance, seed, output)


def _write_magnetometer(
    run: Any, path: Path, rate: float, disturbance: str | None, seed: int, output: Path
) -> None:
    from imukit.sim.magnetic import handheld_magnetometer, write_magnetometer

    check_outputs({"--magnetometer": path}, [output])
    if not (math.isfinite(rate) and 0 < rate <= 10_000):
        fail(f"--mag-rate must be in (0, 10000] Hz; got {rate}")
    spans = []
    if disturbance is not None:
        try:
            a, b = (float(x) for x in disturbance.split(","))
        except ValueError:
            fail(f"--mag-disturbance must be START,END in s; got {disturbance!r}")
        spans.append((a, b, (5e-6, 0.0, 0.0)))
    mag = handheld_magnetometer(run, seed=seed, rate_hz=rate, disturbances=spans)
    try:
        write_magnetometer(path, mag)
    except OSError as exc:
        fail(f"cannot write {path}: {exc.strerror or exc}")
    typer.echo(f"wrote {path} (magnetometer t,mx,my,mz in uT at {rate:g} Hz) and its truth")


@simulate_app.command("tumble")
def tumble(
    output: OutputOpt,
    truth: TruthOpt = None,
    seed: SeedOpt = 0,
    units: UnitsOpt = None,
    imu: ImuOpt = Imu.mems,
    imu_seed: ImuSeedOpt = None,
    imu_from: ImuTruthOpt = None,
    gyro_g_sensitivity: GyroSgOpt = 0.0,
    fault: FaultOpt = None,
    layout: LayoutOpt = None,
    positions: Annotated[
        int,
        typer.Option(
            "--positions",
            min=1,
            help="6 (faces), 12 (faces and edges), 24 (cube group), or any other N for N "
            "random known orientations.",
        ),
    ] = 6,
    duration: Annotated[float, typer.Option("--duration", help="Time at each position [s].")] = 2.0,
    rate: SampleRateOption = None,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    g: GravityOption = None,
    pairs: PairsOpt = None,
) -> None:
    """Static multi-position tumble test at known orientations.

    At 100 Hz and latitude 45 deg unless --rate and --latitude say otherwise.
    """
    lat, rate_hz = _site(latitude, rate)
    from imukit import sim

    _check(output, truth, pairs, imu_from, rate_hz, positions * duration)
    _sampled(rate_hz, {"--duration": duration})
    t = _imu(
        imu, imu_from, units, seed if imu_seed is None else imu_seed, gyro_g_sensitivity, layout
    )
    run = sim.tumble(
        t,
        positions,
        duration_s=duration,
        rate_hz=rate_hz,
        latitude=lat,
        height=height,
        g=g,
        seed=seed,
    )
    _write(_with_faults(run, fault, seed), output, truth)
    _write_pairs(run, pairs, "accelerometer")


_AXES = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
}


def _parse_axes(text: str) -> np.ndarray:
    out = []
    for item in text.split(","):
        name = item.strip().lower()
        sign = -1.0 if name.startswith("-") else 1.0
        key = name.lstrip("+-")
        if key not in _AXES:
            fail(f"--axes must be a comma-separated list of x, y, z, -x, -y, -z; got {item!r}")
        out.append(sign * np.array(_AXES[key]))
    return np.array(out)


def _parse_rates(text: str) -> list[float]:
    try:
        rates = [float(v) for v in text.split(",")]
    except ValueError:
        fail(f"--rates must be comma-separated numbers in deg/s, e.g. -200,50; got {text!r}")
    if not all(math.isfinite(r) for r in rates):
        fail("--rates must be finite numbers [deg/s]")
    return rates


@simulate_app.command("rate-table")
def rate_table(
    output: OutputOpt,
    truth: TruthOpt = None,
    seed: SeedOpt = 0,
    units: UnitsOpt = None,
    imu: ImuOpt = Imu.mems,
    imu_seed: ImuSeedOpt = None,
    imu_from: ImuTruthOpt = None,
    gyro_g_sensitivity: GyroSgOpt = 0.0,
    fault: FaultOpt = None,
    layout: LayoutOpt = None,
    rates_deg_s: Annotated[
        str,
        typer.Option(
            "--rates",
            help="Table rates [deg/s], comma-separated (write --rates=-200,200 when the "
            "first is negative).",
        ),
    ] = "-200,-50,50,200",
    axes: Annotated[
        str,
        typer.Option("--axes", help="Body axes mounted up on the table, e.g. x,y,z or -z."),
    ] = "x,y,z",
    duration: Annotated[
        float, typer.Option("--duration", help="Time at each (axis, rate) [s].")
    ] = 5.0,
    rate: SampleRateOption = None,
    latitude: LatitudeOption = None,
    height: HeightOption = 0.0,
    g: GravityOption = None,
    pairs: PairsOpt = None,
) -> None:
    """Rate-table run: known rates about known body axes (table axis vertical).

    At 100 Hz and latitude 45 deg unless --rate and --latitude say otherwise.
    """
    lat, rate_hz = _site(latitude, rate)
    from imukit import sim

    rates = np.radians(_parse_rates(rates_deg_s))
    ax = _parse_axes(axes)
    _check(output, truth, pairs, imu_from, rate_hz, len(rates) * len(ax) * duration)
    _sampled(rate_hz, {"--duration": duration})
    t = _imu(
        imu, imu_from, units, seed if imu_seed is None else imu_seed, gyro_g_sensitivity, layout
    )
    run = sim.rate_table(
        t,
        rates,
        ax,
        duration_s=duration,
        rate_hz=rate_hz,
        latitude=lat,
        height=height,
        g=g,
        seed=seed,
    )
    _write(_with_faults(run, fault, seed), output, truth)
    _write_pairs(run, pairs, "gyroscope")
