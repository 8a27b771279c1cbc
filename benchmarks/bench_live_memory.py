"""Benchmark row of issue 21: the memory the guidance's coverage keeps as a session grows.

A long simulated hand-held session (:func:`imukit.sim.handheld`, MEMS preset seed 0,
3 s rests and 2 s turns: 40 % of the samples moving) at ``--rate`` Hz for
``--duration`` s is looked at as the guidance looks at it, every ``--every`` s of
recording (:class:`~imukit.live.guidance.rests.GrowingRests` then
:class:`~imukit.live.guidance.coverage.CoverageTracker`), in-process. The coverage's
state is what tracemalloc still holds, after a look, of the memory allocated with
``live/guidance/coverage.py`` or ``live/guidance/turns.py`` on the call stack (the
samples themselves, the guidance's buffer, are not counted: they are bounded by
``max_samples``). Figures: the state after each quarter of the session and its growth
per sample over the second half; and the time of one look from 100 to 160 s (the
tracker's, and one pass over the whole, its peer, in the same run). Run it on another
tree for a before/after::

    python benchmarks/bench_live_memory.py --duration 600 --rate 2000
    PYTHONPATH=OTHER/python python benchmarks/bench_live_memory.py --duration 600 --rate 2000
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from typing import Any

import numpy as np

from imukit import sim
from imukit.live.guidance.coverage import CoverageTracker
from imukit.live.guidance.rests import GrowingRests

FILES = ("*live/guidance/coverage.py", "*live/guidance/turns.py")


def _held() -> int:
    """Bytes still allocated with one of :data:`FILES` on the stack."""
    snap = tracemalloc.take_snapshot()
    return sum(
        stat.size
        for pattern in FILES
        for stat in snap.filter_traces([tracemalloc.Filter(True, pattern, all_frames=True)])
        .statistics("filename")
    )  # fmt: skip


def coverage_memory(duration_s: float, rate_hz: float, every_s: float) -> dict[str, Any]:
    """Look at the session every ``every_s`` s; the coverage state at each quarter."""
    poses = max(int((duration_s - 10.0) / 5.0), 2)
    run = sim.handheld(sim.ImuTruth.mems(0), poses, rate_hz=rate_hz, seed=1)
    n = run.t.size
    rests, tracker = GrowingRests(), CoverageTracker(face_tolerance_deg=50.0)
    step = max(int(every_s * rate_hz), 1)
    marks = {int(n * q / 4): q for q in (1, 2, 3, 4)}
    held: dict[int, int] = {}
    tracemalloc.start(30)
    start = time.perf_counter()
    looks = [*range(step, n, step), n]
    for k in looks:
        t, a, g = run.t[:k], run.accel[:k], run.gyro[:k]
        tracker.measure(t, a, g, rests.update(t, a, g))
        for m in [m for m in marks if m <= k and marks[m] not in held]:
            held[marks[m]] = _held()
    elapsed = time.perf_counter() - start
    tracemalloc.stop()
    moving = float(np.mean(~run.static))
    return {"samples": n, "moving": moving, "held": held, "looks": len(looks), "s": elapsed}


def look_times(rate_hz: float, lo_s: float = 100.0, hi_s: float = 160.0) -> dict[str, float]:
    """Median time of one coverage look (the tracker's, and one pass, :func:`measure`,
    its peer) at every 0.5 s of recording from ``lo_s`` to ``hi_s``, ms (no tracemalloc)."""
    from imukit.live.guidance.coverage import measure

    run = sim.handheld(sim.ImuTruth.mems(0), int((hi_s - 10.0) / 5.0) + 1, rate_hz=rate_hz, seed=1)
    rests, tracker = GrowingRests(), CoverageTracker(face_tolerance_deg=50.0)
    step = int(0.5 * rate_hz)
    inc, one = [], []
    for k in range(step, int(hi_s * rate_hz) + 1, step):
        t, a, g = run.t[:k], run.accel[:k], run.gyro[:k]
        st = rests.update(t, a, g)
        start = time.perf_counter()
        tracker.measure(t, a, g, st)
        took = time.perf_counter() - start
        if t[-1] >= lo_s:
            inc.append(took)
            start = time.perf_counter()
            measure(t, a, g, st, face_tolerance_deg=50.0)
            one.append(time.perf_counter() - start)
    return {"tracker": 1e3 * float(np.median(inc)), "one_pass": 1e3 * float(np.median(one))}


def rows(
    duration_s: float | None = None, rate_hz: float | None = None, every_s: float = 1.0
) -> list[dict[str, Any]]:
    """The table's rows (defaults: 300 s at 2000 Hz)."""
    d = 300.0 if duration_s is None else duration_s
    r = 2000.0 if rate_hz is None else rate_hz
    m = coverage_memory(d, r, every_s)
    n, held = m["samples"], m["held"]
    out = [
        {
            "figure": f"coverage state after {q / 4:.0%} of {d:g} s at {r:g} Hz ({n * q // 4} "
            f"samples, {m['moving']:.0%} moving)",
            "imukit": f"{held[q] / 1e6:.2f}",
            "unit": "MB",
            "target": "bounded",
        }
        for q in (1, 2, 3, 4)
    ]
    growth = (held[4] - held[2]) / (n / 2)
    out.append(
        {
            "figure": "its growth per sample over the second half",
            "imukit": f"{growth:.2f} ({growth / m['moving']:.1f} per moving sample)",
            "unit": "B",
            "target": "",
        }
    )
    lt = look_times(r)
    out.append(
        {
            "figure": f"one coverage look from 100 to 160 s at {r:g} Hz, median (peer: one pass)",
            "imukit": f"{lt['tracker']:.2f}",
            "reference": f"{lt['one_pass']:.2f}",
            "unit": "ms",
            "target": "",
        }
    )
    print(f"# {m['looks']} looks in {m['s']:.0f} s", file=sys.stderr)
    return out


def main(argv: list[str]) -> int:
    """Print the rows as a table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=None, help="session length, s (300)")
    p.add_argument("--rate", type=float, default=None, help="sample rate, Hz (2000)")
    p.add_argument("--every", type=float, default=1.0, help="s of recording between looks (1)")
    a = p.parse_args(argv)
    table = rows(a.duration, a.rate, a.every)
    width = max(len(r["figure"]) for r in table)
    for r in table:
        ref = f" (peer {r['reference']})" if r.get("reference") else ""
        print(f"{r['figure'].ljust(width)} | {str(r['imukit']).rjust(22)} {r['unit']}{ref}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
