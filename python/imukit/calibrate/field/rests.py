"""Sufficient statistics of the rests of a field session."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from imukit._arrays import FloatArray
from imukit._order import distinct
from imukit.statics import IntArray, StaticIntervals


@dataclass(frozen=True)
class RestSummary:
    """Sufficient statistics of the rests of one sensor.

    Attributes
    ----------
    means
        (G, 3) mean raw output of each rest group.
    mean_cov
        (G, 3, 3) covariance of each mean (pooled within-rest covariance / samples).
    counts
        (G,) samples per rest.
    sample_cov
        (3, 3) pooled within-rest covariance of one sample.
    """

    means: FloatArray
    mean_cov: FloatArray
    counts: IntArray
    sample_cov: FloatArray


def rest_summary(x: FloatArray, statics: StaticIntervals) -> RestSummary:
    """Means and their covariance over every sample of every rest group of ``x`` (n, 3)."""
    rows = []
    for g in distinct(statics.groups):
        parts = statics.intervals[statics.groups == g]
        # a rest in one piece is a slice (no copy): the same samples as group_samples()
        rows.append(
            x[parts[0, 0] : parts[0, 1]]
            if len(parts) == 1
            else np.concatenate([x[s:e] for s, e in parts])
        )
    means = np.array([r.mean(axis=0) for r in rows]).reshape(-1, 3)
    counts = np.array([len(r) for r in rows], dtype=np.int64)
    scatter = np.zeros((3, 3))
    # Pool within each interval (not across parts of a split rest, which may differ slightly).
    dof = 0
    for s, e in statics.intervals:
        d = x[s:e] - x[s:e].mean(axis=0)
        scatter += d.T @ d
        dof += int(e - s) - 1
    cov = scatter / max(dof, 1)
    # A coarse quantizer can make a quiet axis read one code: keep a floor of 1/12 LSB^2-like size.
    floor = max(float(np.trace(cov)) / 3.0, 1e-300) * 1e-6
    cov = cov + np.eye(3) * floor
    return RestSummary(means, cov[None, :, :] / counts[:, None, None], counts, cov)


def distinct_poses(u: FloatArray, angle_deg: float = 10.0) -> int:
    """Number of clearly different gravity directions among unit vectors (K, 3)."""
    cos = math.cos(math.radians(angle_deg))
    centres = np.empty((len(u), 3))
    n = 0
    for v in u:  # greedy: a direction is a new pose when no earlier pose is within the angle
        if n == 0 or float(np.max(centres[:n] @ v)) < cos:
            centres[n] = v
            n += 1
    return n
