"""Checks of option values that cannot be right, shared by every command.

A value the physics or the arithmetic cannot take (a negative or zero sample
rate, a NaN height, a zero turn angle, a request larger than memory) is refused
with exit code 2 and a message naming the flag, instead of being carried into a
wrong answer or a traceback.
"""

from __future__ import annotations

import math
import os

from imukit.cli.root import EXIT_USAGE, fail


def _show(value: float) -> str:
    return f"{float(value):g}"


def finite(flag: str, value: float | None, unit: str = "") -> None:
    """Refuse a NaN or infinite ``value`` (None: the flag was not given)."""
    if value is not None and not math.isfinite(value):
        fail(f"{flag} must be a finite number{f' ({unit})' if unit else ''}; got {_show(value)}")


def positive(flag: str, value: float | None, unit: str = "") -> None:
    """Refuse a ``value`` that is not a finite number > 0 (None: not given)."""
    if value is not None and not (math.isfinite(value) and value > 0):
        fail(f"{flag} must be > 0{f' {unit}' if unit else ''}; got {_show(value)}")


def nonnegative(flag: str, value: float | None, unit: str = "") -> None:
    """Refuse a ``value`` that is not a finite number >= 0 (None: not given)."""
    if value is not None and not (math.isfinite(value) and value >= 0):
        fail(f"{flag} must be >= 0{f' {unit}' if unit else ''}; got {_show(value)}")


def nonzero(flag: str, value: float | None, unit: str = "") -> None:
    """Refuse a ``value`` that is zero or not finite (None: not given)."""
    if value is not None and not (math.isfinite(value) and value != 0):
        fail(
            f"{flag} must be a finite non-zero number{f' ({unit})' if unit else ''}; got "
            f"{_show(value)}"
        )


def numbers(flag: str, text: str, *, minimum: float | None = None) -> list[float]:
    """Parse a comma-separated list of finite numbers (each >= ``minimum``)."""
    try:
        values = [float(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError:
        fail(f"{flag} must be numbers separated by commas; got {text!r}")
    if not values:
        fail(f"{flag} must hold at least one number; got {text!r}")
    for v in values:
        if not math.isfinite(v) or (minimum is not None and v < minimum):
            bound = "" if minimum is None else f" >= {minimum:g}"
            fail(f"{flag} must be finite numbers{bound}; got {_show(v)} in {text!r}")
    return values


def available_memory() -> int:
    """Physical memory in bytes (a generous stand-in when the system does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return 8 << 30


def memory_fits(flag: str, nbytes: float, what: str, *, fraction: float = 0.5) -> None:
    """Refuse (exit 2, naming ``flag``) a request estimated to need ``nbytes`` when that
    is more than ``fraction`` of the machine's memory: refusing up front is better
    than an allocation that fails (or a process the system kills) minutes later.
    """
    limit = fraction * available_memory()
    if not nbytes <= limit:
        fail(
            f"{flag}: {what} would need about {_fmt_bytes(nbytes)} of memory, more than "
            f"{_fmt_bytes(limit)} ({fraction:.0%} of this machine's); ask for less",
            EXIT_USAGE,
        )


def _fmt_bytes(n: float) -> str:
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1024:.3g} KiB"


__all__ = [
    "available_memory",
    "finite",
    "memory_fits",
    "nonnegative",
    "nonzero",
    "numbers",
    "positive",
]
