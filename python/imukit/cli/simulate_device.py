"""``imukit simulate device``: a simulated board streaming a scripted hand-held session.

``--serial`` creates a pseudo-terminal, prints its path and streams there (text
lines or ``--binary`` frames) once a reader opens it; ``--mavlink
udpout:HOST:PORT`` sends the session as MAVLink through pymavlink. The
sessions are :mod:`imukit.live.scripts` (``--script good``, or a bad kind),
paced at ``--speed`` times real time; ``imukit record`` reads them the way it
reads a user's board.
"""

# No ``from __future__ import annotations``: typer reads the annotations at every run.
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from imukit.cli.groups import simulate_app
from imukit.cli.options import positive
from imukit.cli.outputs import check_outputs
from imukit.cli.recording_options import SampleRateOption
from imukit.cli.root import fail

if TYPE_CHECKING:
    from imukit.sim.scenarios import Simulation

MESSAGES = ("HIGHRES_IMU", "SCALED_IMU", "RAW_IMU", "none")


@simulate_app.command("device")
def device(
    serial: Annotated[
        bool,
        typer.Option("--serial", help="Stream on a new pseudo-terminal (its path is printed)."),
    ] = False,
    mavlink: Annotated[
        str | None,
        typer.Option(
            "--mavlink", help="Send MAVLink to this pymavlink connection (udpout:HOST:PORT)."
        ),
    ] = None,
    binary: Annotated[
        bool,
        typer.Option(
            "--binary",
            help="--serial: binary frames (record with --frame as printed) instead of text lines.",
        ),
    ] = False,
    script: Annotated[
        str,
        typer.Option(
            "--script",
            help="good, or a session done wrong: single-axis, one-plane, few-faces, no-rest, "
            "moved-in-rest, gyro-saturated (at 100 Hz).",
        ),
    ] = "good",
    speed: Annotated[
        float, typer.Option("--speed", help="Multiple of real time (inf: as fast as possible).")
    ] = 1.0,
    duration_s: Annotated[
        float, typer.Option("--duration", help="Length of the session, s (whole poses).")
    ] = 70.0,
    rate: SampleRateOption = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the session.")] = 0,
    imu_seed: Annotated[
        int | None,
        typer.Option(
            "--imu-seed",
            min=0,
            help="Seed of the MEMS error draw (default: --seed): one IMU in many sessions.",
        ),
    ] = None,
    message: Annotated[
        str,
        typer.Option(
            "--message",
            help="--mavlink: HIGHRES_IMU, SCALED_IMU, RAW_IMU (counts: record with --raw-scale "
            "0.0047884,0.0010642) or none (heartbeats only).",
        ),
    ] = "HIGHRES_IMU",
    glitches: Annotated[
        int, typer.Option("--glitches", min=0, help="--serial: bursts of garbage in the stream.")
    ] = 0,
    garbage: Annotated[
        bool, typer.Option("--garbage", help="--serial: random bytes only (a wrong baud rate).")
    ] = False,
    truth: Annotated[
        Path | None,
        typer.Option(
            "--truth",
            help="Write the session's truth JSON here, with the true bias of every sample "
            "(its drift included: bias_by_sample).",
            dir_okay=False,
        ),
    ] = None,
) -> None:
    """Stream a scripted hand-held session like a board does (serial pty or MAVLink).

    At 100 Hz unless --rate says otherwise.
    """
    from imukit import sim
    from imukit.live.scripts import SCRIPTS, script_session

    if serial == (mavlink is not None):
        fail("give one of --serial (a pseudo-terminal) or --mavlink CONNECTION")
    if script not in SCRIPTS:
        fail(f"--script must be one of {', '.join(SCRIPTS)}; got {script!r}")
    if message not in MESSAGES:
        fail(f"--message must be one of {', '.join(MESSAGES)}; got {message!r}")
    if not (speed > 0):
        fail(f"--speed must be > 0; got {speed:g}")
    positive("--duration", duration_s, "s")
    from imukit.sim.scenarios import DEFAULT_RATE_HZ

    rate_hz = DEFAULT_RATE_HZ if rate is None else rate
    if (binary or glitches or garbage) and not serial:
        fail("--binary, --glitches and --garbage go with --serial")
    check_outputs({"--truth": truth})
    units: Literal["si", "counts"] = "counts" if binary else "si"
    try:
        run = script_session(
            script,
            sim.ImuTruth.mems(seed if imu_seed is None else imu_seed, units=units),
            duration_s=duration_s,
            rate_hz=rate_hz,
            seed=seed,
        )
    except ValueError as exc:
        fail(str(exc))
    if truth is not None:
        sim.write_truth(truth, run, bias_by_sample=True)
    what = f"{script} session, {run.t.size} samples at {rate_hz:g} Hz, {speed:g}x real time"
    try:
        if serial:
            _serial(run, binary, speed, glitches, garbage, seed, what)
        else:
            _mavlink(run, str(mavlink), message, speed, what)
    except KeyboardInterrupt:
        typer.echo("device stopped (Ctrl-C)", err=True)
        raise typer.Exit(0) from None


def _serial(
    run: "Simulation",
    binary: bool,
    speed: float,
    glitches: int,
    garbage: bool,
    seed: int,
    what: str,
) -> None:
    from imukit.live.device import DEVICE_FRAME, PtyDevice

    dev = PtyDevice(run, binary=binary, speed=speed, glitches=glitches, garbage=garbage, seed=seed)
    typer.echo(dev.path)  # first line: the path, for scripts
    frame = f" --frame '{DEVICE_FRAME}'" if binary else ""
    typer.echo(
        f"streaming a {what} when a reader opens it: imukit record serial:{dev.path}{frame} "
        "-o session.csv",
        err=True,
    )
    sys.stdout.flush()
    sent = dev.stream()
    typer.echo(
        f"sent {sent} samples; hung up (first sample due at monotonic {dev.started})", err=True
    )


def _mavlink(run: "Simulation", connection: str, message: str, speed: float, what: str) -> None:
    from imukit.live.device import MavlinkDevice

    try:
        dev = MavlinkDevice(run, connection, message=message, speed=speed)
    except Exception as exc:  # pymavlink raises socket and value errors alike
        fail(f"--mavlink {connection}: {exc}")
    typer.echo(f"sending {message} of a {what} to {connection}", err=True)
    sent = dev.stream()
    asked = ", ".join(f"{1e6 / us:g} Hz" for us in dev.rate_requests if us > 0) or "none"
    typer.echo(
        f"sent {sent} samples (rate requests: {asked}; first sample due at monotonic "
        f"{dev.started})",
        err=True,
    )


__all__ = ["device"]
