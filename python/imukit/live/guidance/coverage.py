"""What a session has covered so far: rests, gravity directions, faces, turns.

Everything here is read off the rests :func:`imukit.static_intervals` found (its
statistic says still or moving, sample by sample) and the rest means of
:func:`imukit.calibrate.field.rest_summary`; nothing is detected twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray
from imukit.live.guidance.turns import TurnSums
from imukit.statics import StaticIntervals, saturated_samples

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
FACE_AXES = np.array(
    [[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]]
)
SPHERE_BINS = 42
"""Bins of the coarse sphere of gravity directions: about 31 deg apart."""


def sphere_centres(n: int = SPHERE_BINS) -> FloatArray:
    """(n, 3) unit vectors spread evenly on the sphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


CENTRES = sphere_centres()


def face_of(u: FloatArray, tolerance_deg: float) -> npt.NDArray[np.int64]:
    """(K,) index into :data:`FACES` of each direction (K, 3) within the tolerance, else -1."""
    if len(u) == 0:
        return np.zeros(0, dtype=np.int64)
    cos = u @ FACE_AXES.T
    best = np.argmax(cos, axis=1)
    ok = cos[np.arange(len(u)), best] >= math.cos(math.radians(tolerance_deg))
    return np.where(ok, best, -1).astype(np.int64)


def face_name(u: FloatArray) -> str:
    """The face nearest a direction, e.g. ``"-y"``."""
    return FACES[int(np.argmax(FACE_AXES @ u))]


@dataclass(frozen=True, eq=False)
class Coverage:
    """The session up to one sample, as the guidance reads it.

    Attributes
    ----------
    still, still_for
        Still at the last sample, and for how long, s (0 when moving).
    moving_for
        Time since the last still sample, s (0 when still).
    rests
        Rests found (groups of :class:`~imukit.statics.StaticIntervals`).
    interrupted
        Rests split by a bump (a group of two or more intervals).
    since_rest
        Time since the last rest ended (or since the start when there is none), s.
    directions
        (R, 3) unit gravity direction (``up``, body axes) of each rest.
    rest_means, rest_counts
        (R, 3) accelerometer rest means, m/s^2, and (R,) samples per rest.
    current_up
        Unit direction of the accelerometer over the last 0.2 s.
    faces
        (6,) rests on each face of :data:`FACES` (within the tolerance).
    bins
        (SPHERE_BINS,) rests in each bin of the coarse sphere.
    turned
        (3,) angle turned about each body axis while moving, rad (gyro bias
        from the rests removed).
    excitation
        (3, 3) sum of ``w w^T dt`` over the moving samples, rad^2/s.
    motions
        Motions between rests.
    accel_saturated, gyro_saturated
        Saturated samples (rails) of each sensor; ``*_last`` the time of the last, s.
    """

    still: bool
    still_for: float
    moving_for: float
    rests: int
    interrupted: int
    since_rest: float
    directions: FloatArray
    rest_means: FloatArray
    rest_counts: FloatArray
    current_up: FloatArray
    faces: FloatArray
    bins: FloatArray
    turned: FloatArray
    excitation: FloatArray
    motions: int
    accel_saturated: int
    gyro_saturated: int
    accel_saturated_last: float
    gyro_saturated_last: float


def _run_back(mask: np.ndarray) -> int:
    """Length of the run of True at the end of ``mask`` (looked for from the end)."""
    n = mask.size
    if n == 0 or not mask[-1]:
        return 0
    span = 4096
    while True:
        lo = max(n - span, 0)
        off = np.flatnonzero(~mask[lo:])
        if off.size:
            return int(n - 1 - (lo + off[-1]))
        if lo == 0:
            return n
        span *= 4


class _Saturation:
    """Saturated samples of one growing (n, 3) signal: their count and the time of the last.

    With a ``limit`` the samples are judged one by one, so only the new ones are looked
    at. Without, :func:`~imukit.statics.saturated_samples` looks for a rail at the
    extremes of each channel, which needs 3 samples at one extreme: the extremes and how
    many samples sit there are kept, and the whole signal is judged again only when some
    extreme is held by 3 or more samples.
    """

    RUN = 3

    def __init__(self, limit: float | None) -> None:
        self.limit = limit
        self.seen = 0
        self.count = 0
        self.last = -math.inf
        self._ext = np.array([[-math.inf] * 3, [math.inf] * 3])  # max, min of each channel
        self._at = np.zeros((2, 3), dtype=np.int64)

    def update(self, t: FloatArray, x: FloatArray) -> tuple[int, float]:
        new = x[self.seen :]
        if self.limit is not None:
            hit = np.flatnonzero(np.any(np.abs(new) >= self.limit, axis=1))
            if hit.size:
                self.count += int(hit.size)
                self.last = float(t[self.seen + hit[-1]])
        elif new.shape[0]:
            for r, ext in enumerate((new.max(axis=0), new.min(axis=0))):
                for c in range(3):
                    old = self._ext[r, c]
                    here = int(np.count_nonzero(new[:, c] == ext[c]))
                    if ext[c] == old:
                        self._at[r, c] += here
                    elif (ext[c] > old) if r == 0 else (ext[c] < old):
                        self._ext[r, c], self._at[r, c] = ext[c], here
            if (self._at >= self.RUN).any():
                mask = saturated_samples(x, None, run=self.RUN)
                self.count = int(mask.sum())
                self.last = float(t[mask][-1]) if self.count else -math.inf
            else:
                self.count, self.last = 0, -math.inf
        self.seen = x.shape[0]
        return self.count, self.last


class CoverageTracker:
    """:func:`measure` of a growing recording, looked at often: each look does the work
    of the samples new since the last (and of the rests), not of the whole session.

    Kept between looks: the rest means of every rest group (a group's samples do not
    change once its spans are known), the turn sums in fixed rate bins
    (:class:`~imukit.live.guidance.turns.TurnSums`: bounded however long the session),
    the extremes of each channel for the saturation.
    The result of a look depends only on the samples and rests of that look, never on
    the looks before: a tracker fed in chunks gives what a new one gives on the whole.

    Parameters
    ----------
    face_tolerance_deg, accel_limit, gyro_limit
        As :func:`measure`.
    """

    def __init__(
        self,
        *,
        face_tolerance_deg: float,
        accel_limit: float | None = None,
        gyro_limit: float | None = None,
    ) -> None:
        self.face_tolerance_deg = face_tolerance_deg
        self.accel_limit, self.gyro_limit = accel_limit, gyro_limit
        self._reset()

    def _reset(self) -> None:
        self._n = 0
        self._means: dict[tuple[tuple[int, int], ...], tuple[FloatArray, FloatArray, int]] = {}
        self._turns = TurnSums()
        self._asat = _Saturation(self.accel_limit)
        self._gsat = _Saturation(self.gyro_limit)

    def _rest_means(
        self, a: FloatArray, g: FloatArray, st: StaticIntervals
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(R, 3) accel and gyro means and (R,) samples of each rest group (as
        :func:`~imukit.calibrate.field.rest_summary`: the samples of its parts together).
        """
        spans = st.intervals.tolist()
        kept: dict[tuple[tuple[int, int], ...], tuple[FloatArray, FloatArray, int]] = {}
        for parts in st.group_members():
            key = tuple((int(spans[k][0]), int(spans[k][1])) for k in parts)
            got = self._means.get(key)
            if got is None:
                if len(key) == 1:
                    ra, rg = a[key[0][0] : key[0][1]], g[key[0][0] : key[0][1]]
                else:
                    ra = np.concatenate([a[s:e] for s, e in key])
                    rg = np.concatenate([g[s:e] for s, e in key])
                got = (ra.mean(axis=0), rg.mean(axis=0), len(ra))
            kept[key] = got
        self._means = kept
        vals = list(kept.values())
        return (
            np.array([v[0] for v in vals]).reshape(-1, 3),
            np.array([v[1] for v in vals]).reshape(-1, 3),
            np.array([v[2] for v in vals], dtype=np.float64),
        )

    def measure(self, t: FloatArray, a: FloatArray, g: FloatArray, st: StaticIntervals) -> Coverage:
        """The :class:`Coverage` of t (n,) s, a (n, 3) m/s^2, g (n, 3) rad/s with the rests
        ``st``: the recording so far, which extends the one of the previous call (the same
        first samples; a shorter one starts the tracker afresh).
        """
        n = t.size
        if n < self._n:
            self._reset()
        self._n = n
        static = st.statistic < st.threshold
        k_still = _run_back(static)
        k_moving = _run_back(~static)
        still_for = float(t[-1] - t[n - k_still]) if k_still else 0.0
        moving_for = float(t[-1] - t[n - k_moving]) if k_moving else 0.0
        means, gb, counts = self._rest_means(a, g, st)
        if st.count:
            gyro_bias = np.average(gb, axis=0, weights=counts)
            last_end = int(st.intervals[-1, 1])
            since = float(t[-1] - t[min(last_end, n - 1)])
        else:
            gyro_bias = np.zeros(3)
            since = float(t[-1] - t[0])
        norms = np.linalg.norm(means, axis=1, keepdims=True)
        directions = means / np.where(norms > 0, norms, 1.0)
        tail = a[int(np.searchsorted(t, t[-1] - 0.2, side="left")) :].mean(axis=0)
        up = tail / (np.linalg.norm(tail) or 1.0)
        faces = np.bincount(face_of(directions, self.face_tolerance_deg) + 1, minlength=7)[1:]
        bins = np.bincount(
            np.argmax(directions @ CENTRES.T, axis=1) if len(directions) else np.zeros(0, np.int64),
            minlength=SPHERE_BINS,
        )
        turned, excitation = self._turns.update(t, g, ~static & ~st.excluded, gyro_bias)
        asat, asat_last = self._asat.update(t, a)
        gsat, gsat_last = self._gsat.update(t, g)
        members = st.group_members()
        return Coverage(
            still=bool(k_still),
            still_for=still_for,
            moving_for=moving_for,
            rests=st.count,
            interrupted=sum(1 for m in members if len(m) > 1),
            since_rest=since,
            directions=directions,
            rest_means=means,
            rest_counts=counts,
            current_up=up,
            faces=faces.astype(np.float64),
            bins=bins.astype(np.float64),
            turned=turned,
            excitation=excitation,
            motions=max(st.count - 1, 0),
            accel_saturated=asat,
            gyro_saturated=gsat,
            accel_saturated_last=asat_last,
            gyro_saturated_last=gsat_last,
        )


def measure(
    t: FloatArray,
    a: FloatArray,
    g: FloatArray,
    st: StaticIntervals,
    *,
    face_tolerance_deg: float,
    accel_limit: float | None = None,
    gyro_limit: float | None = None,
) -> Coverage:
    """The :class:`Coverage` of t (n,) s, a (n, 3) m/s^2, g (n, 3) rad/s with the rests
    ``st``, in one pass (a new :class:`CoverageTracker`).
    """
    tracker = CoverageTracker(
        face_tolerance_deg=face_tolerance_deg, accel_limit=accel_limit, gyro_limit=gyro_limit
    )
    return tracker.measure(t, a, g, st)
