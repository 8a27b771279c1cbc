"""Whole-process time of CLI commands, as a user times them (start-up included).

Whole-process targets on a 2-core machine: ``imukit --version`` under 0.1 s;
``imukit calibrate field`` on a raw-count hand-held session at 100 Hz at most
0.29 s for 51k samples and 0.17 s for 30k; ``imukit apply`` of a 1e6-row CSV
under 1 s. Each figure is the median of several runs of the whole process; the
interpreter's own start-up (``python -c pass``) and numpy's import are measured in
the same run, so what start-up costs is visible beside what the work costs.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

IMUKIT = str(Path(sys.executable).with_name("imukit"))
RUNS = 7


def _median(cmd: list[str], runs: int = RUNS) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _session(d: Path, samples: int) -> Path:
    """A raw-count hand-held session at 100 Hz of about ``samples`` samples."""
    poses = max(1, round((samples / 100 - 10) / 5))  # 10 s initial rest, 3 s rest + 2 s turn
    out = d / f"hh{samples}.csv"
    subprocess.run(
        [
            IMUKIT,
            "simulate",
            "handheld",
            "-o",
            str(out),
            "--units",
            "counts",
            "--poses",
            str(poses),
            "--truth",
            str(d / f"t{samples}.json"),
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return out


def rows() -> list[dict[str, Any]]:
    """The table rows: each command's median time beside the start-up references."""
    py = sys.executable
    bare = _median([py, "-c", "pass"])
    numpy = _median([py, "-c", "import numpy"])
    out: list[dict[str, Any]] = [
        {"figure": "python -c pass", "imukit": bare, "unit": "s"},
        {"figure": "python -c 'import numpy'", "imukit": numpy, "unit": "s"},
    ]
    version = _median([IMUKIT, "--version"])
    out.append(
        {
            "figure": "imukit --version (ref: python -c pass)",
            "imukit": version,
            "reference": bare,
            "ratio": version / bare,
            "unit": "s",
            "target": "< 0.1 s",
        }
    )
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for samples, target in ((51_000, "<= 0.29 s"), (30_000, "<= 0.17 s")):
            rec = _session(d, samples)
            t = _median([IMUKIT, "calibrate", "field", str(rec), "-o", str(d / "c.json")], 5)
            out.append(
                {
                    "figure": f"imukit calibrate field, {samples // 1000}k raw-count samples "
                    "(ref: import numpy)",
                    "imukit": t,
                    "reference": numpy,
                    "ratio": t / numpy,
                    "unit": "s",
                    "target": target,
                }
            )
        big = d / "big.csv"
        lines = rec.read_text().splitlines(keepends=True)
        head = next(i for i, ln in enumerate(lines) if ln[:1].isdigit())
        body = lines[head:]
        # the session repeated, its time stamps (first column) running on across the copies
        stamps = [ln.split(",", 1) for ln in body]
        t0 = [float(ts) for ts, _ in stamps]
        span = t0[-1] - t0[0] + (t0[1] - t0[0])
        with big.open("w") as f:
            f.write("".join(lines[:head]))
            for k in range(1_000_000 // len(body) + 1):
                f.write(
                    "".join(
                        f"{t + k * span!r},{rest}" for t, (_, rest) in zip(t0, stamps, strict=True)
                    )
                )
        n = sum(1 for _ in big.open()) - head
        cal = d / "c.json"
        args = [IMUKIT, "apply", str(cal), str(big), "-o", str(d / "o.csv"), "--no-progress"]
        t = _median(args, 3)
        out.append(
            {
                "figure": f"imukit apply, {n / 1e6:.2g}e6-row CSV (ref: import numpy)",
                "imukit": t,
                "reference": numpy,
                "ratio": t / numpy,
                "unit": "s",
                "target": "< 1 s",
            }
        )
    return out


if __name__ == "__main__":
    for r in rows():
        print(r)
