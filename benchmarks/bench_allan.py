"""Benchmark rows of the noise issue.

- 1e7 samples, one axis, octave taus: imukit.noise.allan against allantools.oadev
  (dev-only peer) in the same run, and the largest relative difference of the values;
- 1e7 samples, 1000 log-spaced taus: imukit alone (target < 2 s; the peer would
  take minutes, set IMUKIT_BENCH_SLOW=1 to time it too);
- streaming memory: peak RSS growth (VmHWM) while streaming N samples (1e7 and
  1e8, ~10 s; IMUKIT_BENCH_STREAM=1e7 for a quick run) from a generator in
  1e6-sample chunks, octave taus up to the whole record, in a fresh interpreter;
  the reference is the memory of the samples themselves (8 N bytes).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import allantools
import numpy as np

from imukit.noise import allan
from timing import best_of

N = 10_000_000
RATE = 100.0

_STREAM_CODE = """
import json, sys, time
import numpy as np
from imukit.noise import AllanStream
n, chunk = int(sys.argv[1]), 1_000_000
def high_water_kib():
    # VmHWM is this process's own peak (ru_maxrss would carry the parent's across exec).
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
def chunks():
    rng = np.random.default_rng(0)
    walk = 0.0
    for start in range(0, n, chunk):
        k = min(chunk, n - start)
        w = np.cumsum(1e-5 * rng.standard_normal(k)) + walk
        walk = w[-1]
        yield 0.01 + 1e-3 * rng.standard_normal(k) + w
before = high_water_kib()
s = AllanStream(100.0, taus="octave", n_samples=n)
t0 = time.perf_counter()
for c in chunks():
    s.update(c)
r = s.result()
elapsed = time.perf_counter() - t0
after = high_water_kib()
print(json.dumps({"growth_kib": after - before, "before_kib": before, "seconds": elapsed,
                  "taus": len(r.tau), "file_taus": int(s._file_ms.size)}))
"""


def _signal(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    return 0.01 + 1e-3 * rng.standard_normal(n) + np.cumsum(1e-5 * rng.standard_normal(n))


def _octave_rows() -> list[dict[str, object]]:
    y = _signal(N)
    ref: dict[str, np.ndarray] = {}

    def run_ref() -> None:
        tau, dev, _, _ = allantools.oadev(y, rate=RATE, data_type="freq", taus="octave")
        ref["tau"], ref["dev"] = np.asarray(tau), np.asarray(dev)

    t_ref = best_of(run_ref, 2)
    res: dict[str, object] = {}
    t_imukit = best_of(lambda: res.update(r=allan(y, RATE, taus="octave")), 3)
    r = res["r"]
    assert hasattr(r, "tau")
    common = np.isin(ref["tau"], r.tau)  # type: ignore[attr-defined]
    worst = float(np.max(np.abs(r.adev[:, 0] / ref["dev"][common] - 1.0)))  # type: ignore[attr-defined]
    return [
        {
            "figure": "overlapping ADEV, 1e7 samples x 1 axis, octave taus, vs allantools.oadev",
            "imukit": t_imukit,
            "reference": t_ref,
            "ratio": t_ref / t_imukit,
            "unit": "s (ratio = allantools/imukit)",
            "target": "ratio >= 5, identical values",
        },
        {
            "figure": "same run: largest relative difference of ADEV vs allantools",
            "imukit": worst,
            "reference": 1e-9,
            "ratio": worst / 1e-9,
            "unit": "relative (ratio = difference/1e-9)",
            "target": "<= 1e-9",
        },
    ]


def _log_row() -> list[dict[str, object]]:
    y = _signal(N)
    taus = np.geomspace(1.0 / RATE, (N // 2 - 1) / RATE, 1000)
    t_imukit = best_of(lambda: allan(y, RATE, taus=taus), 1)
    reference = float("nan")
    if os.environ.get("IMUKIT_BENCH_SLOW"):
        start = time.perf_counter()
        allantools.oadev(y, rate=RATE, data_type="freq", taus=taus)
        reference = time.perf_counter() - start
    return [
        {
            "figure": "overlapping ADEV, 1e7 samples, 1000 log-spaced taus (unique m)",
            "imukit": t_imukit,
            "reference": reference,
            "ratio": reference / t_imukit,
            "unit": "s (reference: allantools, only with IMUKIT_BENCH_SLOW=1)",
            "target": "imukit < 2 s",
        }
    ]


def _stream_rows() -> list[dict[str, object]]:
    sizes = os.environ.get("IMUKIT_BENCH_STREAM", "1e7,1e8")
    return [_stream_row(int(float(v))) for v in sizes.split(",")]


def _stream_row(n: int) -> dict[str, object]:
    out = subprocess.run(
        [sys.executable, "-c", _STREAM_CODE, str(n)], capture_output=True, text=True, check=True
    )
    info = json.loads(out.stdout.strip().splitlines()[-1])
    growth = info["growth_kib"] * 1024.0
    data = 8.0 * n
    return {
        "figure": f"AllanStream {n:.0e} samples in 1e6 chunks, octave taus "
        f"({info['taus']} taus, {info['file_taus']} through the file, "
        f"{info['seconds']:.1f} s): peak RSS growth vs the samples' size",
        "imukit": growth / 2**20,
        "reference": data / 2**20,
        "ratio": data / growth if growth > 0 else float("inf"),
        "unit": "MiB (ratio = samples/growth)",
        "target": "bounded by the taus, not the samples (same growth at 1e7 and 1e8)",
    }


def rows() -> list[dict[str, object]]:
    return _octave_rows() + _log_row() + _stream_rows()


if __name__ == "__main__":
    for row in rows():
        print(row)
