"""Old flag names kept as hidden aliases (``--latitude-deg``: ``--latitude``)."""

from __future__ import annotations

from typing import TypeVar

import typer

from imukit.cli.root import EXIT_USAGE, fail

T = TypeVar("T")


def renamed_flag(new: str, value: T | None, old: str, old_value: T | None) -> T | None:
    """The value of flag ``new``, or of its hidden old name ``old`` (with a note on stderr).

    Both flags default to None so that giving both is seen: a usage error (exit 2).
    """
    if old_value is None:
        return value
    if value is not None:
        fail(f"give {new} or its old name {old}, not both", EXIT_USAGE)
    typer.echo(f"imukit: note: {old} is deprecated; use {new}", err=True)
    return old_value
