"""The one check of a command's output paths, made before any work is done.

Every command that writes files calls :func:`check_outputs` first with its
outputs (flag -> path) and its inputs. It refuses, with exit code 2 and a
message naming the flag:

- an empty name, a name ending in ``/`` (a folder, not a file), an existing
  directory, a name longer than the file system allows;
- a folder that does not exist, is a file, or cannot be written (probed by
  creating and removing a temporary there, so read-only file systems and
  permissions are judged as the real write will be);
- an output that is one of the command's inputs, compared after resolving
  symlinks (and by device and inode, for hard links): writing it would destroy
  the input;
- two outputs of one command on the same path.

The raw command-line words are kept by the root group (:mod:`imukit.cli.root`),
because ``Path("out.json/")`` has already lost the slash and ``Path("")`` is ``.``.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from imukit.cli.root import EXIT_USAGE, RAW_ARGS, fail
from imukit.errors import error_source
from imukit.io.atomic import NAME_MAX, figure_format, temporary_name

if TYPE_CHECKING:
    from imukit.calibration.result import Calibration, ImuCalibration

PATH_MAX = 4096
"""Longest path in bytes (Linux)."""

CalibrationOutputOption = Annotated[
    Path,
    typer.Option(
        "-o",
        "--output",
        help="Calibration file to write (imukit.calibration JSON).",
        dir_okay=False,
    ),
]
"""``-o/--output`` of every command that writes a calibration file (required)."""


def _raw_words(path: Path) -> list[str]:
    """The command-line words (or ``--flag=`` values) that became ``path``, as typed."""
    words = []
    for word in RAW_ARGS:
        for w in (word, word.partition("=")[2] if word.startswith("--") else None):
            if w is not None and (Path(w) == path or (w == "" and str(path) == ".")):
                words.append(w)
    return words


def _identity(path: Path) -> tuple[str, tuple[int, int] | None]:
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
    except OSError:
        return real, None
    return real, (st.st_dev, st.st_ino)


def _check_one(flag: str, path: Path) -> None:
    words = _raw_words(path)
    if "" in words and str(path) == ".":
        fail(f"{flag}: the file name is empty; give the file to write")
    for w in words:
        if w.endswith(("/", os.sep)) and w.strip("/"):
            fail(f"{flag} {w}: ends with '/', so it names a folder; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    for part in path.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            fail(
                f"{flag}: the name {part[:40]}... is {len(os.fsencode(part))} bytes long; "
                f"file names are limited to {NAME_MAX}"
            )
    if len(os.fsencode(os.path.abspath(path))) >= PATH_MAX:
        fail(f"{flag}: the path is longer than the {PATH_MAX}-byte limit")
    if path.is_dir():
        fail(f"{flag} {path}: is a directory; give a file name (e.g. {path / 'out'})")
    if not parent.exists():
        fail(f"{flag} {path}: the folder {parent} does not exist (create it first)")
    if not parent.is_dir():
        fail(f"{flag} {path}: {parent} is a file, not a folder")
    probe = temporary_name(path)
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        why = {
            errno.EACCES: "permission denied",
            errno.EPERM: "permission denied",
            errno.EROFS: "read-only file system",
        }.get(exc.errno or 0, exc.strerror or str(exc))
        fail(f"{flag} {path}: cannot write in the folder {parent}: {why}")
    os.close(fd)
    os.unlink(probe)


def check_outputs(
    outputs: Mapping[str, str | os.PathLike[str] | Iterable[str | os.PathLike[str]] | None],
    inputs: Iterable[str | os.PathLike[str] | None] = (),
    *,
    plots: Iterable[str] = (),
) -> None:
    """Refuse (exit 2) outputs that cannot be written or would destroy an input.

    Parameters
    ----------
    outputs
        Flag (``"-o"``, ``"--plot"``) -> the path it writes, several paths (a
        command writing ``.acc``/``.gyro`` files for one flag), or None when
        the flag was not given.
    inputs
        Every file the command reads (None entries are skipped).
    plots
        The flags among ``outputs`` that write figures: their suffix must name
        a format matplotlib writes.
    """
    seen: dict[tuple[str, tuple[int, int] | None], str] = {}
    ins = {}
    for p in inputs:
        if p is not None:
            real, ident = _identity(Path(p))
            ins[real] = Path(p)
            if ident is not None:
                ins[str(ident)] = Path(p)
    plot_flags = set(plots)
    for flag, value in outputs.items():
        if value is None:
            continue
        paths = [value] if isinstance(value, (str, os.PathLike)) else list(value)
        for p in paths:
            path = Path(p)
            _check_one(flag, path)
            if flag in plot_flags:
                with error_source(flag):
                    figure_format(path)
            real, ident = _identity(path)
            for key in (real, str(ident) if ident is not None else None):
                if key is not None and key in ins:
                    fail(
                        f"{flag} {path} is also an input of this command ({ins[key]}): "
                        "writing it would destroy the input; choose another name"
                    )
            key2 = (real, None)
            if key2 in seen:
                fail(f"{seen[key2]} and {flag} both name {path}: give each output its own file")
            seen[key2] = flag


def write_calibration(cal: ImuCalibration | Calibration, output: Path, said: str = "") -> None:
    """Write the calibration file ``output`` (whole or not at all:
    :func:`imukit.calibration.file.save_calibration`) and say ``wrote OUTPUT`` (with
    ``said`` after it); exit 2 naming the file when it cannot be written.
    """
    from imukit.calibration.file import save_calibration

    try:
        save_calibration(cal, output)
    except OSError as exc:
        fail(f"cannot write {output}: {exc.strerror or exc}", EXIT_USAGE)
    typer.echo(f"wrote {output}{said}")


__all__ = ["check_outputs", "write_calibration"]
