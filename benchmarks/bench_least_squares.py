"""Benchmark rows of least-squares calibration of 1e6 raw samples in 24
conditions, against numpy.linalg.lstsq on the same design in the same run.

Rows: the samples with their ``condition`` labels (reduced to sufficient
statistics, the intended use); the same samples without labels (runs of one
known input are reduced the same way); and the samples shuffled, without
labels (QR of the full 1e6 x 4 column-scaled design). All return the
covariance, residuals and SHA-256 as well, which lstsq does not.
"""

from __future__ import annotations

import warnings

import numpy as np

from imukit import ClusterModel, conditions
from imukit.calibrate import least_squares
from timing import best_of

K = 1_000_000
C = 24


def _session() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    truth = ClusterModel.from_errors(
        [0.01, -0.02, 0.005], 1e-3 * (1 - np.eye(3)), [30.0, -20.0, 10.0], gain=2000.0
    )
    dirs = conditions.d_optimal_directions(C, magnitude=9.81)
    labels = np.sort(rng.integers(0, C, K))
    z = dirs[labels]
    y = truth.output(z) + rng.normal(0, 5.0, (K, 3))
    return z, y, labels


def rows() -> list[dict[str, object]]:
    z, y, labels = _session()
    design = np.column_stack([z, np.ones(K)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        grouped = least_squares(z, y, condition=labels)
        raw = least_squares(z, y)
    ref, *_ = np.linalg.lstsq(design, y, rcond=None)
    assert np.allclose(grouped.theta, ref.T.ravel(), rtol=1e-9, atol=1e-9)
    assert np.allclose(raw.theta, ref.T.ravel(), rtol=1e-9, atol=1e-9)
    t_lstsq = best_of(lambda: np.linalg.lstsq(design, y, rcond=None), repeat=10)
    t_grouped = best_of(lambda: least_squares(z, y, condition=labels), repeat=10)
    t_raw = best_of(lambda: least_squares(z, y), repeat=10)
    # Shuffled rows without labels: no runs to reduce, the full 1e6 x 4 QR.
    perm = np.random.default_rng(1).permutation(K)
    zs, ys = z[perm], y[perm]
    t_qr = best_of(lambda: least_squares(zs, ys), repeat=5)
    target = "< 0.1 s and within 3x of lstsq"
    return [
        {
            "figure": "least_squares, 1e6 samples in 24 labelled conditions, N=3",
            "imukit": t_grouped,
            "reference": t_lstsq,
            "ratio": t_lstsq / t_grouped,
            "unit": "s (reference: numpy.linalg.lstsq on the same design)",
            "target": target,
        },
        {
            "figure": "least_squares, 1e6 samples without labels (runs of one input), N=3",
            "imukit": t_raw,
            "reference": t_lstsq,
            "ratio": t_lstsq / t_raw,
            "unit": "s (reference: numpy.linalg.lstsq on the same design)",
            "target": target,
        },
        {
            "figure": "least_squares, 1e6 shuffled samples without labels (full QR), N=3",
            "imukit": t_qr,
            "reference": t_lstsq,
            "ratio": t_lstsq / t_qr,
            "unit": "s (reference: numpy.linalg.lstsq on the same design)",
            "target": "(no target; for information)",
        },
    ]
