"""The README's Python example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks, "the README has no Python example"
    monkeypatch.chdir(tmp_path)  # it saves cal.json
    namespace: dict[str, object] = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)
    assert (tmp_path / "cal.json").exists()


def test_readme_opens_with_the_two_commands() -> None:
    first = README.read_text().split("```")[1]
    assert "imukit demo" in first
    assert "cargo test --workspace && python -m pytest" in first
    ci = (README.parent / ".ci" / "run").read_text()
    assert "pip install -e '.[dev]' && cargo test --workspace && python -m pytest" in ci


def test_readme_command_line_flow_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import shlex

    from typer.testing import CliRunner

    from imukit.cli import app

    text = README.read_text()
    section = text.split("## From the command line", 1)[1]
    block = section.split("```bash\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    for line in block.splitlines():
        args = shlex.split(line, comments=True)
        assert args[0] == "imukit", line
        result = runner.invoke(app, args[1:])
        assert result.exit_code == 0, f"{line}\n{result.output}"
    assert (tmp_path / "report.html").exists() and (tmp_path / "imu_calibration.h").exists()
