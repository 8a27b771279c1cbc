"""The ``imukit`` command line.

Each command lives in its own module of this package and registers itself on
:data:`imukit.cli.app.app`; this module imports them and runs the app.
Exit codes: 0 success, 1 the data cannot support the requested result,
2 bad usage or unreadable input.
"""

from __future__ import annotations

from imukit.cli import (  # noqa: F401  (they register their commands)
    allan,
    apply,
    budget,
    calibrate,
    calibrate_field,
    demo,
    export,
    plan,
    report,
    simulate,
    validate,
)
from imukit.cli.app import app


def main() -> None:
    """Entry point of the ``imukit`` script."""
    app()


__all__ = ["app", "main"]
