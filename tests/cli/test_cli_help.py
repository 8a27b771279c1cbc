"""CLI: every command's help renders, at any terminal width, without cutting a word.

click wraps help at hyphens and cuts words longer than the line: ``--raw-scale``
came out as ``--raw-`` and ``scale`` on two lines, and the ``--frame`` example was cut
mid-number. imukit's help formatter breaks at spaces only; these tests walk every
command and check that each word of every option's help, and of every command's
summary, stands whole in the rendered help.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from imukit.cli import app

runner = CliRunner()


def _commands() -> Iterator[tuple[list[str], Any]]:
    """(the words that name it, the click command) of every command and group."""
    root = typer.main.get_command(app)

    def walk(cmd: Any, path: list[str]) -> Iterator[tuple[list[str], Any]]:
        yield path, cmd
        if hasattr(cmd, "list_commands"):
            ctx = cmd.context_class(cmd)
            for name in cmd.list_commands(ctx):
                yield from walk(cmd.get_command(ctx, name), [*path, name])

    yield from walk(root, [])


COMMANDS = list(_commands())


def test_every_command_is_walked() -> None:
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"validate", "rezero", "record", "calibrate thermal", "simulate device"} <= names


@pytest.mark.parametrize("width", [64, 100])
@pytest.mark.parametrize(
    ("path", "cmd"), [pytest.param(p, c, id=" ".join(p) or "root") for p, c in COMMANDS]
)
def test_help_renders_every_word_whole(path: list[str], cmd: Any, width: int) -> None:
    res = runner.invoke(app, [*path, "--help"], terminal_width=width)
    assert res.exit_code == 0, res.output
    shown = set(res.output.split())
    texts = [getattr(p, "help", None) or "" for p in cmd.params]
    if hasattr(cmd, "list_commands"):
        ctx = cmd.context_class(cmd)
        texts += [
            cmd.get_command(ctx, n).get_short_help_str(limit=10_000) for n in cmd.list_commands(ctx)
        ]
    cut = sorted({w for text in texts for w in text.split() if w not in shown})
    assert not cut, f"{' '.join(path)} --help at {width} columns cuts {cut}:\n{res.output}"


def test_raw_scale_and_the_frame_example_are_not_cut() -> None:
    """The two words click cut at 80 columns."""
    device = runner.invoke(app, ["simulate", "device", "--help"], terminal_width=80).output
    assert "--raw-scale" in device.split()
    record = runner.invoke(app, ["record", "--help"], terminal_width=80).output
    example = "AA55:<I6h:t*1e-6,ax*0.0047884,ay*0.0047884,az*0.0047884,gx*0.0010642"
    assert any(w.startswith(example) for w in record.split()), record
