"""Sufficient statistics of the rests of a field session."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from imukit._arrays import FloatArray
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
    spans = statics.intervals.tolist()
    # each interval's mean, once: a rest in one piece is a slice (no copy) and its
    # mean is its group's (the same samples as group_samples(), the same sums)
    part_means = [x[s:e].mean(axis=0) for s, e in spans]
    means, counts = [], []
    for parts in statics.group_members():
        if len(parts) == 1:
            s, e = spans[parts[0]]
            means.append(part_means[parts[0]])
            counts.append(e - s)
        else:
            r = np.concatenate([x[spans[k][0] : spans[k][1]] for k in parts])
            means.append(r.mean(axis=0))
            counts.append(len(r))
    scatter = np.zeros((3, 3))
    # Pool within each interval (not across parts of a split rest, which may differ slightly).
    dof = 0
    for (s, e), m in zip(spans, part_means, strict=True):
        d = x[s:e] - m
        scatter += d.T @ d
        dof += e - s - 1
    cov = scatter / max(dof, 1)
    # A coarse quantizer can make a quiet axis read one code: keep a floor of 1/12 LSB^2-like size.
    floor = max(float(np.trace(cov)) / 3.0, 1e-300) * 1e-6
    cov = cov + np.eye(3) * floor
    n = np.array(counts, dtype=np.int64)
    return RestSummary(np.array(means).reshape(-1, 3), cov[None, :, :] / n[:, None, None], n, cov)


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
