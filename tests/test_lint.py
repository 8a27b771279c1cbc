"""The project's own promises of cleanliness: ruff, mypy, stubtest, rustfmt and clippy.

They run in the test suite so that CI (a fresh clone) holds every change to
them. A tool that is not installed skips its check with the reason.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECKS = {
    "ruff check": [sys.executable, "-m", "ruff", "check", "python", "tests", "benchmarks"],
    "ruff format": [
        sys.executable,
        "-m",
        "ruff",
        "format",
        "--check",
        "python",
        "tests",
        "benchmarks",
    ],
    "mypy": [sys.executable, "-m", "mypy"],
    # The stub of the compiled core against the built module, with no allow-list:
    # every function, class, argument and default of imukit._core is in the stub.
    "stubtest": [sys.executable, "-m", "mypy.stubtest", "imukit._core"],
    "cargo fmt": ["cargo", "fmt", "--all", "--check"],
    "cargo clippy": [
        "cargo",
        "clippy",
        "--workspace",
        "--all-targets",
        "--quiet",
        "--",
        "-D",
        "warnings",
    ],
}


@pytest.mark.parametrize("name", list(CHECKS))
def test_clean(name: str) -> None:
    cmd = CHECKS[name]
    if cmd[0] == "cargo" and shutil.which("cargo") is None:
        pytest.skip("cargo is not installed")
    if cmd[0] == sys.executable:
        module = cmd[2].split(".")[0]
        if (
            subprocess.run(
                [sys.executable, "-c", f"import {module}"], capture_output=True
            ).returncode
            != 0
        ):
            pytest.skip(f"{module} is not installed (pip install -e '.[dev]')")
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    report = f"{proc.stdout[-5000:]}\n{proc.stderr[-5000:]}"
    assert proc.returncode == 0, f"{name} is not clean:\n{report}"
