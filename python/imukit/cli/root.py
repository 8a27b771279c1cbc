"""The typer application every command module registers on, and the shared
ways commands report failure (exit codes 1 and 2 with a message, no traceback).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NoReturn

import typer

import imukit

if TYPE_CHECKING:
    from imukit.calibration_file import ImuCalibration

app = typer.Typer(
    name="imukit",
    help="Calibrate and compensate inertial sensors, with honest uncertainty.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

EXIT_DATA = 1
"""The data cannot support the requested result."""
EXIT_USAGE = 2
"""Bad usage or unreadable input."""


def fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    """Print ``message`` to stderr and exit with ``code``."""
    typer.echo(f"imukit: error: {message}", err=True)
    raise typer.Exit(code)


def read_calibration(path: Path) -> ImuCalibration:
    """Load the calibration file a command was given, or exit 2 saying why."""
    from imukit.calibration_file import load_calibration

    try:
        return load_calibration(path)
    except OSError as exc:
        fail(f"cannot read the calibration file {path}: {exc.strerror or exc}")
    except ValueError as exc:
        fail(str(exc) if str(path) in str(exc) else f"{path}: {exc}")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"imukit {imukit.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """Calibrate and compensate inertial sensors, with honest uncertainty."""
