"""Benchmark rows of the Kalman-filter calibration in the Rust core.

- N = 3 (12 states), zero process noise (the default): samples per second of
  the core (one call over 2e6 samples, shared layout), against a
  straightforward numpy-per-step filter of the same maths (covariance form,
  Joseph update, written here) timed in the same run on 20 000 samples.
- The same with a random-walk process noise on every parameter (shared layout
  when it is proportional to each sensor's noise), and with the independent
  layout (one 4-state filter per sensor), for information.
- 1e7 samples streamed through ``KalmanCalibrator.update`` in chunks of 1e5
  rows (with a bounded history): the resident memory before and after.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from imukit import _core
from imukit.calibrate.kalman import KalmanCalibrator
from timing import best_of

N = 3
SIGMA = np.array([0.01, 0.02, 0.015])


def _data(k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    m = np.eye(3) + 0.01 * rng.normal(size=(3, 3))
    z = 9.81 * rng.uniform(-1, 1, size=(k, 3))
    y = z @ m.T + 0.05 + SIGMA * rng.normal(size=(k, 3))
    return z, y


def numpy_filter(z: np.ndarray, y: np.ndarray, sigma: np.ndarray, q: float) -> np.ndarray:
    """The reference: one 12-state Kalman step per sample in numpy (Joseph form)."""
    n = 4 * N
    x = np.zeros(n)
    p = np.eye(n) * 1e6
    r = np.diag(sigma**2)
    qm = np.eye(n) * q**2
    eye = np.eye(n)
    h = np.zeros((N, n))
    for k in range(z.shape[0]):
        if k and q:
            p = p + qm
        row = np.append(z[k], 1.0)
        for i in range(N):
            h[i, 4 * i : 4 * i + 4] = row
        s = h @ p @ h.T + r
        gain = np.linalg.solve(s, h @ p).T
        x = x + gain @ (y[k] - h @ x)
        a = eye - gain @ h
        p = a @ p @ a.T + gain @ r @ gain.T
    return x


def numpy_filter_blocks(z: np.ndarray, y: np.ndarray, sigma: np.ndarray, q: float) -> np.ndarray:
    """The 4-state reference: one independent 4-state filter per sensor, numpy per step."""
    x = np.zeros((N, 4))
    p = np.repeat(np.eye(4)[None] * 1e6, N, axis=0)
    qm = np.eye(4) * q**2
    eye = np.eye(4)
    for k in range(z.shape[0]):
        h = np.append(z[k], 1.0)
        for i in range(N):
            if k and q:
                p[i] = p[i] + qm
            ph = p[i] @ h
            gain = ph / (h @ ph + sigma[i] ** 2)
            x[i] = x[i] + gain * (y[k, i] - h @ x[i])
            a = eye - np.outer(gain, h)
            p[i] = a @ p[i] @ a.T + sigma[i] ** 2 * np.outer(gain, gain)
    return x.ravel()


def _ref_rate(f: Any, z: np.ndarray, y: np.ndarray, q: float) -> float:
    """Samples per second of a numpy reference, timed like the core: warm, best of 3."""
    f(z[:10], y[:10], SIGMA, q)
    return z.shape[0] / best_of(lambda: f(z, y, SIGMA, q), repeat=3)


def _core_rate(z: np.ndarray, y: np.ndarray, q: float, mode: str) -> float:
    # Process noise proportional to each sensor's noise keeps the shared layout.
    qs = np.repeat(q * SIGMA / SIGMA[0], 4) if mode == "shared" else np.full(4 * N, q)

    def run() -> None:
        f = _core.KalmanFilter(
            SIGMA, qs, [], np.zeros((0, 3)), options=_core.KalmanOptions(mode=mode)
        )
        assert f.mode() == mode
        f.update(z, y)

    return z.shape[0] / best_of(run, repeat=3)


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def _stream(total: int, chunk: int) -> tuple[float, float, float, float]:
    """(RSS after 1e6 samples, after ``total``, peak, seconds), fed in chunks."""
    rng = np.random.default_rng(1)
    m = np.eye(3) + 0.01 * rng.normal(size=(3, 3))
    cal = KalmanCalibrator(sigma=SIGMA, history_length=1000)
    early = peak = 0.0
    start = time.perf_counter()
    for c in range(total // chunk):
        z = 9.81 * rng.uniform(-1, 1, size=(chunk, 3))
        cal.update(z, z @ m.T + SIGMA * rng.normal(size=(chunk, 3)))
        rss = _rss_mb()
        if (c + 1) * chunk == 1_000_000:
            early = rss
        peak = max(peak, rss)
    seconds = time.perf_counter() - start
    res = cal.result()
    assert res.n_rows == total and res.history is not None and len(res.history.index) <= 1000
    assert np.all(np.abs(res.M - m) < 6 * res.std_M)
    return early, _rss_mb(), peak, seconds


def rows() -> list[dict[str, object]]:
    z, y = _data(2_000_000)
    zs, ys = z[:20_000], y[:20_000]
    f = _core.KalmanFilter(SIGMA, np.zeros(4 * N), [], np.zeros((0, 3)))
    f.update(zs, ys)
    ref_x = numpy_filter(zs, ys, SIGMA, 0.0)
    assert np.allclose(f.estimate()[0], ref_x, rtol=1e-6, atol=1e-8)
    fb = _core.KalmanFilter(
        SIGMA,
        np.zeros(4 * N),
        [],
        np.zeros((0, 3)),
        options=_core.KalmanOptions(mode="independent"),
    )
    fb.update(zs[:5000], ys[:5000])
    ref_b = numpy_filter_blocks(zs[:5000], ys[:5000], SIGMA, 0.0)
    assert np.allclose(fb.estimate()[0], ref_b, rtol=1e-6, atol=1e-8)
    ref_rate = _ref_rate(numpy_filter, zs, ys, 0.0)
    ref_rate_q = _ref_rate(numpy_filter, zs[:5000], ys[:5000], 1e-6)
    ref_rate_b = _ref_rate(numpy_filter_blocks, zs[:5000], ys[:5000], 0.0)
    ref_rate_bq = _ref_rate(numpy_filter_blocks, zs[:5000], ys[:5000], 1e-6)
    rate = _core_rate(z, y, 0.0, "shared")
    rate_q = _core_rate(z[:500_000], y[:500_000], 1e-6, "shared")
    rate_ind = _core_rate(z, y, 0.0, "independent")
    rate_ind_q = _core_rate(z[:500_000], y[:500_000], 1e-6, "independent")
    early, after, peak, seconds = _stream(10_000_000, 100_000)
    target = ">= 2e6 samples/s and >= 20x the numpy-per-step filter"
    unit = "samples/s (reference: numpy-per-step 12-state filter, same maths)"
    unit_b = (
        "samples/s (reference: numpy-per-step 4-state filter per sensor, same maths); "
        "ratio = imukit/reference"
    )
    return [
        {
            "figure": "kalman N=3, 12 states, no process noise (shared layout)",
            "imukit": rate,
            "reference": ref_rate,
            "ratio": rate / ref_rate,
            "unit": unit + "; ratio = imukit/reference",
            "target": target,
        },
        {
            "figure": "kalman N=3, 12 states, random walk on all 12 (q ~ sensor noise: shared)",
            "imukit": rate_q,
            "reference": ref_rate_q,
            "ratio": rate_q / ref_rate_q,
            "unit": unit + "; ratio = imukit/reference",
            "target": "(information)",
        },
        {
            "figure": "kalman N=3, independent 4-state blocks, no process noise",
            "imukit": rate_ind,
            "reference": ref_rate_b,
            "ratio": rate_ind / ref_rate_b,
            "unit": unit_b,
            "target": "(information)",
        },
        {
            "figure": "kalman N=3, independent 4-state blocks, random walk on all 12",
            "imukit": rate_ind_q,
            "reference": ref_rate_bq,
            "ratio": rate_ind_q / ref_rate_bq,
            "unit": unit_b,
            "target": "(information)",
        },
        {
            "figure": "1e7 samples streamed in 1e5-row chunks: RSS growth from 1e6 to 1e7 samples",
            "imukit": after - early,
            "reference": 9e6 * 6 * 8 / 1e6,
            "ratio": peak - early,
            "unit": "MB (reference: the 9e6 extra rows held in memory; "
            "ratio column: peak - RSS at 1e6)",
            "target": "memory does not grow with the number of samples",
        },
        {
            "figure": "1e7 samples streamed in 1e5-row chunks (incl. generating the data)",
            "imukit": seconds,
            "reference": 1e7 / rate,
            "ratio": (1e7 / rate) / seconds,
            "unit": "s (reference: the core alone at the measured rate)",
            "target": "(information)",
        },
    ]


if __name__ == "__main__":
    for r in rows():
        print(r)
