"""The ``imukit`` command line.

Each command lives in its own module of this package and registers itself on
:data:`imukit.cli.root.app`. The modules are imported on demand: ``imukit
demo`` loads only what the demo needs (scipy.stats, the report and the bag
readers stay unloaded), which keeps a command's start-up short. Accessing
:data:`app` here (as tests do) registers every command.

Exit codes: 0 success, 1 the data cannot support the requested result,
2 bad usage or unreadable input.
"""

from __future__ import annotations

import importlib
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import typer

    app: typer.Typer

COMMANDS: dict[str, tuple[str, ...]] = {
    "allan": ("allan",),
    "apply": ("apply",),
    "batch": ("batch",),
    "budget": ("budget",),
    "calibrate": ("calibrate", "calibrate_field", "calibrate_board", "calibrate_thermal"),
    "demo": ("demo",),
    "export": ("export",),
    "monitor": ("monitor",),
    "plan": ("plan",),
    "report": ("report",),
    "simulate": ("simulate", "simulate_thermal"),
    "store": ("store",),
    "validate": ("validate",),
    "rezero": ("rezero",),
}
"""Top-level command -> the modules of this package that register it."""


def _register(modules: tuple[str, ...] | None = None) -> typer.Typer:
    """Import the command modules (all when None) and return the root app."""
    names = modules if modules is not None else tuple(m for ms in COMMANDS.values() for m in ms)
    for name in names:
        importlib.import_module(f"imukit.cli.{name}")
    from imukit.cli.root import app

    return app


def __getattr__(name: str) -> Any:
    if name == "app":
        return _register()
    raise AttributeError(f"module 'imukit.cli' has no attribute {name!r}")


def main() -> None:
    """Entry point of the ``imukit`` script."""
    args = sys.argv[1:]
    if args == ["--version"]:  # without typer: the answer a script asks for most, at once
        import imukit

        print(f"imukit {imukit.__version__}")
        return
    first = next((a for a in args if not a.startswith("-")), None)
    if first in COMMANDS:
        _register(COMMANDS[first])()
    elif first is None and args and all(a == "--version" for a in args):
        _register(())()
    else:  # --help, no arguments or an unknown command: typer lists every command
        _register()()


__all__ = ["COMMANDS", "app", "main"]
