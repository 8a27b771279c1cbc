"""Keyword arguments renamed for one vocabulary: the old names keep working, with a warning."""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import Any, ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")


def renamed_keywords(**old_to_new: str) -> Callable[[Callable[P, R]], Callable[P, R]]:
    """Decorator: accept each old keyword as its new name, with a DeprecationWarning.

    ``@renamed_keywords(latitude_deg="latitude")`` lets ``f(latitude_deg=45)`` call
    ``f(latitude=45)``; giving both names is a TypeError. Type checkers see only the
    new signature.
    """

    def decorate(fn: Callable[P, R]) -> Callable[P, R]:
        @functools.wraps(fn)
        def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
            for old, new in old_to_new.items():
                if old in kwargs:
                    if new in kwargs:
                        raise TypeError(
                            f"{fn.__qualname__}() got both {new}= and its old name "
                            f"{old}=; give {new}="
                        )
                    warnings.warn(
                        f"{fn.__qualname__}({old}=...) is deprecated: the keyword is {new}= now",
                        DeprecationWarning,
                        stacklevel=2,
                    )
                    value: Any = kwargs.pop(old)
                    kwargs[new] = value
            return fn(*args, **kwargs)

        return wrapper

    return decorate


def warn_renamed(old: str, new: str) -> None:
    """Warn (DeprecationWarning, at the caller's caller) that ``old`` is now ``new``."""
    warnings.warn(f"{old} is deprecated: it is {new} now", DeprecationWarning, stacklevel=3)
