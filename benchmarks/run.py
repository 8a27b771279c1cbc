"""Run every benchmark module and print one table.

Usage::

    python benchmarks/run.py            # all benchmarks
    python benchmarks/run.py models     # only bench_models.py

Each ``bench_<topic>.py`` beside this file exposes ``rows() -> list[dict]`` with
keys ``figure``, ``imukit``, ``reference``, ``ratio``, ``unit`` and ``target``;
the reference is measured in the same run as imukit. Benchmarks are run on
demand, never in the test suite: the machines here are noisy.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent


def _load(path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def main(argv: list[str]) -> int:
    """Run the selected benchmark modules and print their rows as a table."""
    wanted = set(argv)
    paths = sorted(HERE.glob("bench_*.py"))
    if wanted:
        paths = [p for p in paths if p.stem.removeprefix("bench_") in wanted]
    sys.path.insert(0, str(HERE))
    header = ("figure", "imukit", "reference", "ratio", "unit", "target")
    table: list[tuple[str, ...]] = []
    for path in paths:
        start = time.perf_counter()
        try:
            rows = _load(path).rows()
        except Exception as exc:  # a broken benchmark must not hide the others
            table.append((f"{path.stem}: FAILED ({type(exc).__name__}: {exc})", "", "", "", "", ""))
            continue
        for r in rows:
            table.append(tuple(_fmt(r.get(k, "")) for k in header))
        print(f"# {path.stem}: {time.perf_counter() - start:.1f} s", file=sys.stderr)
    widths = [
        max(len(h), *(len(row[i]) for row in table)) if table else len(h)
        for i, h in enumerate(header)
    ]
    line = " | ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))
    print(line)
    print("-|-".join("-" * w for w in widths))
    for row in table:
        print(" | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
