"""One home for the cross-cutting things (issue 20, section 3), read off the source:

- 0 deg C in K is :data:`imukit.units.registry.ZERO_CELSIUS`; no module writes the
  number 273.15 itself (a string, such as a frame spec shown as an example, may);
- each shared command-line option is declared (``typer.Option("--name", ...)``) in one
  module only, so that its help, its units and its checks cannot drift apart.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "imukit"
SHARED_OPTIONS = (
    "--g",
    "--latitude",
    "--height",
    "--time-unit",
    "--accel-unit",
    "--gyro-unit",
    "--rate",
    "--imus",
)


@functools.cache
def _trees() -> tuple[tuple[Path, ast.Module], ...]:
    return tuple((p, ast.parse(p.read_text(), str(p))) for p in sorted(PACKAGE.rglob("*.py")))


def test_zero_celsius_is_written_once() -> None:
    where = [
        f"{p.relative_to(PACKAGE)}:{node.lineno}"
        for p, tree in _trees()
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and node.value == 273.15
    ]
    assert len(where) == 1 and where[0].startswith("units/registry.py:"), where


def _option_names(call: ast.Call) -> list[str]:
    return [a.value for a in call.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]


@functools.cache
def _declarations() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for p, tree in _trees():
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name != "Option":
                continue
            for flag in _option_names(node):
                out.setdefault(flag, set()).add(str(p.relative_to(PACKAGE)))
    return out


def test_the_scan_sees_the_declarations() -> None:
    """The scan itself works: it finds options everywhere, not only the shared ones."""
    found = _declarations()
    assert len(found) > 50, sorted(found)


@pytest.mark.parametrize("flag", SHARED_OPTIONS)
def test_each_shared_option_is_declared_in_one_module(flag: str) -> None:
    modules = _declarations().get(flag, set())
    assert len(modules) == 1, f"{flag} is declared in {sorted(modules)}"
