"""The typer application every command module registers on, and the shared
ways commands report failure (exit codes 1 and 2 with a message, no traceback).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer
from typer.core import TyperGroup

import imukit
from imukit.errors import EXIT_DATA as EXIT_DATA
from imukit.errors import EXIT_USAGE as EXIT_USAGE
from imukit.errors import ImukitError

if TYPE_CHECKING:
    from imukit.calibration.result import ImuCalibration


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    warn(message)


RUNNING: list[Any] = []
"""The root context of the command running (empty between runs): what the messages
printed after the command's own context was left read its flags from."""

RAW_ARGS: list[str] = []
"""The words of the running command line as typed (``Path`` drops a trailing ``/``
and turns ``""`` into ``.``; the output check needs both)."""


_ClickFormatter: Any = typer.Context.formatter_class
"""click's help formatter (typer's own click from typer 0.26 on)."""


def _wrap(text: str, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` characters, broken at spaces only: a flag
    (``--raw-scale``), a number or an example to copy is never cut in two (a word
    longer than the line stands alone on its line). Blank lines separate paragraphs.
    """
    import textwrap

    lines: list[str] = []
    for k, para in enumerate(re.split(r"\n\s*\n", text.strip())):
        if k:
            lines.append("")
        joined = " ".join(line.strip() for line in para.splitlines())  # as click joins them
        lines += textwrap.wrap(joined, width, break_on_hyphens=False, break_long_words=False) or [
            ""
        ]
    return lines


class HelpFormatter(_ClickFormatter):  # type: ignore[misc]
    """click's help formatter, its definition lists (options, commands) wrapped at
    spaces only (:func:`_wrap`): click breaks at hyphens and cuts long words, which
    split ``--raw-scale`` into ``--raw-`` and ``scale`` and a ``--frame`` example
    mid-number, at whatever column the terminal ends.
    """

    def write_dl(
        self, rows: Sequence[tuple[str, str]], col_max: int = 30, col_spacing: int = 2
    ) -> None:
        """The rows ``(term, help)`` as click writes them, the help wrapped by :func:`_wrap`."""
        rows = list(rows)
        first_col = min(max((len(term) for term, _ in rows), default=0), col_max) + col_spacing
        indent = self.current_indent
        for term, text in rows:
            self.write(f"{'':>{indent}}{term}")
            if not text:
                self.write("\n")
                continue
            if len(term) <= first_col - col_spacing:
                self.write(" " * (first_col - len(term)))
            else:
                self.write("\n" + " " * (first_col + indent))
            lines = _wrap(text, max(self.width - first_col - 2, 10))
            self.write(lines[0] + "\n")
            for line in lines[1:]:
                self.write(f"{'':>{first_col + indent}}{line}\n" if line else "\n")


class HelpContext(typer.Context):
    """The context of every imukit command: its help written by :class:`HelpFormatter`."""

    formatter_class = HelpFormatter


def _help_contexts(command: Any) -> None:
    """Give ``command`` and its sub-commands :class:`HelpContext` (each command makes
    its own context, of its own ``context_class``).
    """
    command.context_class = HelpContext
    for sub in getattr(command, "commands", {}).values():
        _help_contexts(sub)


class Group(TyperGroup):
    """A command group whose help lists each command's whole first help line
    (click cuts it at 45 characters with ``...``).
    """

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        """The ``Commands:`` section: every command with its whole summary."""
        self._write_commands(formatter, self._summaries(ctx))

    def _summaries(self, ctx: Any) -> list[tuple[str, str]]:
        rows = []
        for name in self.list_commands(ctx):
            cmd = self.get_command(ctx, name)
            if cmd is not None and not cmd.hidden:
                rows.append((name, cmd.get_short_help_str(limit=10_000)))
        return rows

    @staticmethod
    def _write_commands(formatter: Any, rows: list[tuple[str, str]]) -> None:
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


class RootGroup(Group):
    """The root command group: keeps the raw command-line words for the output
    check (:mod:`imukit.cli.outputs`) and turns the failures no user mistake
    should show as a traceback (an input nested too deeply for the parser, a
    request larger than memory) into a message.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # typer builds the sub-commands first: convert their values without pydantic
        from imukit.cli.coercion import install

        install(self)
        _help_contexts(self)

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        """Every command from :data:`imukit.cli.SUMMARIES`: ``imukit --help`` imports
        no command module.
        """
        from imukit.cli.commands import COMMANDS, SUMMARIES

        self._write_commands(formatter, [(name, SUMMARIES[name]) for name in sorted(COMMANDS)])

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        """Keep the raw words (:data:`RAW_ARGS`) before the parser converts them."""
        RAW_ARGS[:] = list(args)
        return super().parse_args(ctx, args)

    def invoke(self, ctx: Any) -> Any:
        """Run the command; an :class:`imukit.errors.ImukitError` ends with its message
        and exit code, and so do recursion and memory exhaustion. Anything else is a
        bug and surfaces as one (a traceback).

        Warnings print as ``imukit: warning: ...`` without the source line; numpy's
        floating-point RuntimeWarnings (``divide by zero encountered``) are not
        shown: they speak of the code, not of the data, and a non-finite result
        is refused by the command itself.
        """
        RUNNING[:] = [ctx]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                warnings.showwarning = _show_warning
                return super().invoke(ctx)
        except ImukitError as exc:
            fail(str(exc), exc.exit_code)
        except RecursionError:
            fail("an input file is nested too deeply to be read (a hostile or broken file?)")
        except MemoryError:
            fail(
                "not enough memory for this request: use a shorter recording or smaller "
                "options (e.g. fewer samples or averaging times)",
                EXIT_DATA,
            )
        finally:
            RUNNING.clear()


app = typer.Typer(
    name="imukit",
    cls=RootGroup,
    help="Calibrate and compensate inertial sensors, with honest uncertainty.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # plain click help and errors: rich markup would eat the ``[deg]``-style units of
    # the help texts, and importing rich costs every --help and usage error ~0.1 s
    rich_markup_mode=None,
)


_NUMPY_REPR = re.compile(r"np\.(?:float|int|uint|bool_?|str_)\d*\((.*?)\)")


def _takes(flag: str) -> bool:
    """True when the running command takes ``flag`` (or no command runs).

    The command is found from the words typed (a message may be printed after its
    context was left, by the root group), from the root context the root group keeps
    while a command runs (:data:`RUNNING`). Groups are known by their ``get_command``:
    typer 0.26 and later build the commands from a click of their own, whose classes
    ``click.Group`` does not name.
    """
    if not RUNNING:
        return True
    ctx = RUNNING[0]
    cmd = ctx.find_root().command
    for word in RAW_ARGS:
        get = getattr(cmd, "get_command", None)
        sub = get(ctx, word) if get is not None else None
        if sub is None:
            break
        cmd = sub
    return any(flag in getattr(p, "opts", ()) for p in cmd.params)


def plain(message: str) -> str:
    """``message`` in the command line's words: numpy scalar reprs
    (``np.float64(79.99)``) shown as numbers, API keywords (``columns=``) as flags.
    """
    from imukit.cli.keywords import as_flags

    return as_flags(_NUMPY_REPR.sub(r"\1", message), _takes)


def warn(message: object) -> None:
    """Print ``message`` (a warning, or the text of one) as ``imukit: warning: ...``."""
    typer.echo(f"imukit: warning: {plain(str(message))}", err=True)


def fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    """Print ``message`` to stderr and exit with ``code``."""
    typer.echo(f"imukit: error: {plain(message)}", err=True)
    raise typer.Exit(code)


def read_calibration(path: Path) -> ImuCalibration:
    """Load the calibration file a command was given, or exit 2 saying why (an
    :class:`imukit.errors.ImukitError` names the file: the root prints it).
    """
    from imukit.calibration.file import load_calibration

    try:
        return load_calibration(path)
    except OSError as exc:
        fail(f"cannot read the calibration file {path}: {exc.strerror or exc}")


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
