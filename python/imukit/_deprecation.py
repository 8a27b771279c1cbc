"""Renamed keywords: the old name keeps working, with a DeprecationWarning."""

from __future__ import annotations

import warnings
from typing import TypeVar

T = TypeVar("T")


def renamed(old: str, old_value: T | None, new: str, new_value: T, *, default: T, where: str) -> T:
    """The value of keyword ``new`` when the caller may still use its old name ``old``.

    ``old_value`` None means the old name was not used. Using it warns (stack level
    points at the caller of ``where``); giving both names is refused, since one of
    them would be silently ignored.
    """
    if old_value is None:
        return new_value
    warnings.warn(
        f"{where}({old}=...) is deprecated; use {new}=... (same meaning)",
        DeprecationWarning,
        stacklevel=3,
    )
    # A default of None is compared by identity (the value may be an array).
    given = new_value is not None if default is None else bool(new_value != default)
    if given:
        raise ValueError(f"{where}: give {new} only ({old} is its deprecated name)")
    return old_value
