"""Package members loaded on first use (PEP 562).

A package that re-exports many modules' names would import them all with
itself; ``imukit calibrate field`` then paid for the Kalman filter, scipy and
the models it never used. Each package lists its members and the module that
holds each, and :func:`lazy_members` gives the package the module-level
``__getattr__`` and ``__dir__`` that import a member's module when the member
is first asked for (and keep it, so the next access is a plain lookup).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, MutableMapping
from typing import Any

Member = str | tuple[str, None]
"""Where a member lives: the module holding an attribute of the member's name, or
``(module, None)`` for the member that is that module itself (a sub-package)."""


def lazy_members(
    namespace: MutableMapping[str, Any], members: Mapping[str, Member]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``(__getattr__, __dir__)`` of a package whose ``members`` load on first use.

    Parameters
    ----------
    namespace
        The package's ``globals()``: a loaded member is stored there.
    members
        Member name -> :data:`Member` (its module).
    """
    package = namespace["__name__"]

    def __getattr__(name: str) -> Any:
        where = members.get(name)
        if where is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        if isinstance(where, tuple):
            value = importlib.import_module(where[0])
        else:
            value = getattr(importlib.import_module(where), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(members))

    return __getattr__, __dir__
