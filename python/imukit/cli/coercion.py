"""Command-line words to the annotated types, without typer's pydantic adapters.

Recent typer converts each parameter's value through a pydantic ``TypeAdapter``
built on first use: importing pydantic and building the adapters of one command
costs about 0.1 s, a third of ``imukit calibrate field`` on a 51k-sample
recording. imukit's parameters are simple (``str``, ``int``, ``float``,
``Path``, a ``StrEnum``, each possibly ``None``), so :func:`install` gives each
such parameter a direct conversion with click's checks and messages, before
anything is parsed. Any other parameter, and a typer without that mechanism
(the ``_runtime_param`` slot), is left to typer.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Callable
from enum import Enum
from pathlib import Path
from typing import Any, get_args, get_origin

import typer

_Convert = Callable[[Any, Any, Any], Any]
"""(value, param, ctx) -> the converted value; raises typer.BadParameter."""


class _Direct:
    """The runtime conversion typer asks a parameter for (duck-typed: ``coerce``)."""

    def __init__(self, convert: _Convert) -> None:
        self._convert = convert

    def coerce(self, value: Any, param: Any, ctx: Any) -> Any:
        """Typer's contract: None and empty multi-values pass, the rest converts."""
        if value is None:
            return () if param.multiple or param.nargs == -1 else None
        return self._convert(value, param, ctx)


def install(command: Any) -> None:
    """Give every simple parameter of ``command`` and its sub-commands a direct conversion."""
    for param in getattr(command, "params", ()):
        _install_param(param)
    if getattr(command, "_help_option", False) is None:
        # the --help option is made on first use, per context: convert it too
        made = type(command).get_help_option

        def get_help_option(ctx: Any, command: Any = command) -> Any:
            option = made(command, ctx)
            if option is not None:
                _install_param(option)
            return option

        setattr(command, "get_help_option", get_help_option)  # noqa: B010 (an instance's method)
    for sub in getattr(command, "commands", {}).values():
        install(sub)


def _install_param(param: Any) -> None:
    desc = getattr(param, "type_descriptor", None)
    if desc is None or getattr(param, "_runtime_param", False) is not None:
        return  # not a typer parameter of this kind, or already converted
    annotation = desc.validation_annotation
    if param.nargs == 1 and not param.multiple:
        convert = _converter(annotation, desc.parameter_info)
    elif (param.multiple or param.nargs == -1) and get_origin(annotation) is list:
        # a repeatable option or a variadic argument: each value converts alike
        convert = _each(_converter(get_args(annotation)[0], desc.parameter_info))
    else:
        convert = None
    if convert is not None:
        param._runtime_param = _Direct(convert)


def _each(convert: _Convert | None) -> _Convert | None:
    if convert is None:
        return None
    one = convert

    def every(values: Any, param: Any, ctx: Any) -> list[Any]:
        items = values if isinstance(values, list | tuple) else [values]
        return [one(v, param, ctx) for v in items]

    return every


def _converter(annotation: Any, info: Any) -> _Convert | None:
    """The conversion of one parameter, or None to leave it to typer."""
    if getattr(info, "parser", None) is not None or getattr(info, "click_type", None) is not None:
        return None
    if annotation is str:
        return _to_str
    if annotation is bool:
        return _to_bool
    if annotation is float or annotation is int:
        if getattr(info, "clamp", False):
            return None
        return _number(annotation, getattr(info, "min", None), getattr(info, "max", None))
    if isinstance(annotation, type) and issubclass(annotation, Enum):
        return _choice(annotation, bool(getattr(info, "case_sensitive", True)))
    if annotation is Path and _plain_path(info):
        return _path(info)
    return None


def _to_str(value: Any, param: Any, ctx: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


_TRUE = frozenset(("1", "true", "t", "yes", "y", "on"))
_FALSE = frozenset(("0", "false", "f", "no", "n", "off"))


def _to_bool(value: Any, param: Any, ctx: Any) -> bool:
    """Click's BOOL: a flag's value, or one of the words for yes and no."""
    if isinstance(value, bool):
        return value
    word = str(value).strip().lower()
    if word in _TRUE:
        return True
    if word in _FALSE:
        return False
    raise typer.BadParameter(f"{value!r} is not a valid boolean.", ctx=ctx, param=param)


_WHOLE = re.compile(r"[+-]?\d+\.0*")
"""An integer written with a zero fraction."""


def _number(kind: type[float] | type[int], low: float | None, high: float | None) -> _Convert:
    name = "integer" if kind is int else "float"

    def convert(value: Any, param: Any, ctx: Any) -> Any:
        number: float | int
        if isinstance(value, kind) and not isinstance(value, bool):
            number = value
        elif kind is float and isinstance(value, int) and not isinstance(value, bool):
            number = float(value)
        else:
            text = value.strip() if isinstance(value, str) else value
            if kind is int and isinstance(text, str) and _WHOLE.fullmatch(text):
                text = text.split(".")[0]  # "4.0" is 4, as typer's own conversion has it
            try:
                number = kind(text)
            except (TypeError, ValueError, OverflowError):
                raise typer.BadParameter(
                    f"{value!r} is not a valid {name}.", ctx=ctx, param=param
                ) from None
        # written so that NaN is outside any range (as typer's pydantic check has it)
        if (low is not None and not number >= low) or (high is not None and not number <= high):
            raise typer.BadParameter(
                f"{number} is not in the range {_range(low, high)}.", ctx=ctx, param=param
            )
        return number

    return convert


def _range(low: float | None, high: float | None) -> str:
    if low is None:
        return f"x<={high}"
    if high is None:
        return f"x>={low}"
    return f"{low}<=x<={high}"


def _choice(enum: type[Enum], case_sensitive: bool) -> _Convert:
    def norm(text: str, ctx: Any) -> str:
        normalize = getattr(ctx, "token_normalize_func", None)
        if normalize is not None:
            text = normalize(text)
        return text if case_sensitive else text.casefold()

    def convert(value: Any, param: Any, ctx: Any) -> Any:
        if isinstance(value, enum):
            return value
        wanted = norm(str(value), ctx)
        for member in enum:
            if norm(str(member.value), ctx) == wanted:
                return member
        choices = ", ".join(repr(norm(str(m.value), ctx)) for m in enum)
        raise typer.BadParameter(f"{value!r} is not one of {choices}.", ctx=ctx, param=param)

    return convert


def _plain_path(info: Any) -> bool:
    """A Path parameter without the options whose handling stays with typer."""
    return not (
        getattr(info, "resolve_path", False)
        or getattr(info, "allow_dash", False)
        or getattr(info, "path_type", None) is not None
    )


def _path(info: Any) -> _Convert:
    """Click's Path checks: exists, file_okay, dir_okay, readable, writable."""
    label = (
        "file"
        if info.file_okay and not info.dir_okay
        else "dir"
        if info.dir_okay and not info.file_okay
        else "path"
    )

    def convert(value: Any, param: Any, ctx: Any) -> Path:
        path = value if isinstance(value, Path) else Path(os.fsdecode(value))
        loc = repr(os.fsdecode(value))
        try:
            st = os.stat(path)
        except (OSError, ValueError):
            if not info.exists:
                return path
            raise typer.BadParameter(
                f"{label} {loc} does not exist.", ctx=ctx, param=param
            ) from None
        if not info.file_okay and stat.S_ISREG(st.st_mode):
            raise typer.BadParameter(f"{label} {loc} is a file.", ctx=ctx, param=param)
        if not info.dir_okay and stat.S_ISDIR(st.st_mode):
            raise typer.BadParameter(f"{label} {loc} is a directory.", ctx=ctx, param=param)
        if info.readable and not os.access(path, os.R_OK):
            raise typer.BadParameter(f"{label} {loc} is not readable.", ctx=ctx, param=param)
        if info.writable and not os.access(path, os.W_OK):
            raise typer.BadParameter(f"{label} {loc} is not writable.", ctx=ctx, param=param)
        return path

    return convert
