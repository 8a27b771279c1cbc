"""The turn sums of the coverage, in bounded memory, for any gyro bias.

The coverage reports, over the moving samples, ``sum |w - b| dt`` (the angle turned
about each axis) and ``sum (w - b)(w - b)^T dt`` (the excitation), with ``b`` the gyro
bias of the rests of each look: ``b`` changes from look to look, so the sums cannot
simply be kept. The second is a polynomial in ``b`` (kept: ``sum dt``, ``sum w dt``,
``sum w w^T dt``). The first needs, per axis, how the moving time and ``sum w dt``
split on either side of ``b``: they are kept in fixed rate bins (:func:`rate_bin`,
0.5 % wide away from zero, 0.1 urad/s wide at zero, :data:`BINS` per axis), exact for
every bin but the one holding ``b``, whose samples are counted as if they were all on
one side of ``b`` (an error of at most that bin's width times its moving time: 0.5 %
of ``|b|`` times that time; :func:`rate_bin_edges`).

The samples come in blocks of :data:`BLOCK`. A block that ended more than
:data:`SETTLED_S` of recording before the last sample is added into one fixed set of
bins (its moving decision kept as one bit per sample, to notice a look that changes
it: then those bins are summed again from the samples); the newer blocks keep their
own bins (occupied ones only) and are summed again when their decision changes. So
the state is the fixed bins (3 x :data:`BINS` x 2 numbers), one bit per settled
sample and the newer blocks' bins, however long the session; and the result depends
on the samples and decisions of the look only, not on the looks before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray

BLOCK = 8192
"""Samples per block: each full block is summed once and kept (a multiple of 8: the
settled decisions are packed 8 to a byte, block after block)."""
SETTLED_S = 30.0
"""A block is added into the fixed bins once it ended this long before the last
sample, s of recording (the rests are found again over a recent part only,
:mod:`~imukit.live.guidance.rests`: the decisions older than that do not change but at
a look of the whole recording)."""
RATE_SCALE = 1e-5
"""rad/s: the bins are ``RATE_SCALE sinh(k RATE_STEP)`` apart, even near zero."""
RATE_STEP = 0.005
"""The bins' relative width away from zero (0.5 %)."""
RATE_MAX = 50.0
"""rad/s (2900 deg/s): faster rates fall in the outermost bins (their sign is known)."""
HALF = math.ceil(math.asinh(RATE_MAX / RATE_SCALE) / RATE_STEP)
BINS = 2 * HALF
"""Bins per axis (bin ``k`` holds ``RATE_SCALE sinh((k - HALF) RATE_STEP) <= w <
RATE_SCALE sinh((k - HALF + 1) RATE_STEP)``)."""


def rate_bin(w: FloatArray) -> npt.NDArray[np.int64]:
    """The bin (0 .. :data:`BINS` - 1) of each rate ``w`` (any shape), rad/s."""
    k = np.floor(np.arcsinh(np.asarray(w) / RATE_SCALE) / RATE_STEP).astype(np.int64) + HALF
    return np.clip(k, 0, BINS - 1)


def rate_bin_edges(w: float) -> tuple[float, float]:
    """(low, high) edges of the bin holding the rate ``w``, rad/s (the outermost bins
    reach to infinity).
    """
    k = int(rate_bin(np.array(w)))
    lo = -math.inf if k == 0 else RATE_SCALE * math.sinh((k - HALF) * RATE_STEP)
    hi = math.inf if k == BINS - 1 else RATE_SCALE * math.sinh((k - HALF + 1) * RATE_STEP)
    return lo, hi


@dataclass(frozen=True, eq=False)
class _Sums:
    """The turn sums of some moving samples: per axis the occupied bins ``bins[c]``
    (sorted), the moving time ``dts[c]`` (s) and ``sum w dt`` ``wdts[c]`` (rad) in each;
    ``s0`` sum dt (s), ``s1`` (3,) sum w dt (rad), ``s2`` (3, 3) sum w w^T dt (rad^2/s).
    ``bins[c]`` None: every bin, in order (the fixed set).
    """

    bins: tuple[npt.NDArray[np.int64] | None, ...]
    dts: tuple[FloatArray, ...]
    wdts: tuple[FloatArray, ...]
    s0: float
    s1: FloatArray
    s2: FloatArray

    @classmethod
    def of(cls, dt: FloatArray, g: FloatArray, moving: npt.NDArray[np.bool_]) -> _Sums:
        """The sums of the samples ``g`` (m, 3) rad/s with intervals ``dt`` (m,) s where
        ``moving``.
        """
        w, d = g[moving], dt[moving]
        bins: list[npt.NDArray[np.int64] | None] = []
        dts: list[FloatArray] = []
        wdts: list[FloatArray] = []
        k = rate_bin(w)
        wd = w * d[:, None]
        for c in range(3):
            u, inv = np.unique(k[:, c], return_inverse=True)
            bins.append(u.astype(np.int64))
            # weighted: float64 sums
            dts.append(np.asarray(np.bincount(inv, weights=d, minlength=u.size), np.float64))
            wdts.append(
                np.asarray(np.bincount(inv, weights=wd[:, c], minlength=u.size), np.float64)
            )
        return cls(tuple(bins), tuple(dts), tuple(wdts), float(d.sum()), wd.sum(axis=0), w.T @ wd)

    @classmethod
    def empty(cls) -> _Sums:
        """The fixed set of bins, nothing in it yet."""
        dts = tuple(np.zeros(BINS) for _ in range(3))
        wdts = tuple(np.zeros(BINS) for _ in range(3))
        return cls((None,) * 3, dts, wdts, 0.0, np.zeros(3), np.zeros((3, 3)))

    def plus(self, other: _Sums) -> _Sums:
        """The fixed set (``self``) with ``other``'s samples added."""
        dts, wdts = [a.copy() for a in self.dts], [a.copy() for a in self.wdts]
        for c in range(3):
            u = other.bins[c]
            dts[c][u] += other.dts[c]  # u holds each bin once
            wdts[c][u] += other.wdts[c]
        s0, s1, s2 = self.s0 + other.s0, self.s1 + other.s1, self.s2 + other.s2
        return _Sums(self.bins, tuple(dts), tuple(wdts), s0, s1, s2)

    def turned(self, bias: FloatArray) -> FloatArray:
        """(3,) ``sum |w - bias| dt``, rad (the bin of ``bias`` as one side of it)."""
        out = np.empty(3)
        at = rate_bin(bias)
        for c in range(3):
            b, u = float(bias[c]), self.bins[c]
            cd = np.concatenate([[0.0], np.cumsum(self.dts[c])])
            cw = np.concatenate([[0.0], np.cumsum(self.wdts[c])])
            if u is None:
                lo, hi = int(at[c]), int(at[c]) + 1
            else:
                lo = int(np.searchsorted(u, at[c], side="left"))
                hi = int(np.searchsorted(u, at[c], side="right"))
            below = b * cd[lo] - cw[lo]
            above = (cw[-1] - cw[hi]) - b * (cd[-1] - cd[hi])
            out[c] = below + above + abs((cw[hi] - cw[lo]) - b * (cd[hi] - cd[lo]))
        return out

    def excitation(self, bias: FloatArray) -> FloatArray:
        """(3, 3) ``sum (w - bias)(w - bias)^T dt``, rad^2/s."""
        cross = np.outer(bias, self.s1)
        return self.s2 - cross - cross.T + self.s0 * np.outer(bias, bias)

    @property
    def nbytes(self) -> int:
        """Bytes held by the arrays."""
        arrays = [*self.dts, *self.wdts, *(u for u in self.bins if u is not None)]
        return sum(a.nbytes for a in arrays) + self.s1.nbytes + self.s2.nbytes


class TurnSums:
    """The turn sums of a growing recording (see the module)."""

    def __init__(self) -> None:
        self._reset()

    def _reset(self) -> None:
        self._n = 0
        self._fixed = _Sums.empty()
        self._settled = 0  # blocks added into the fixed bins
        self._bits = bytearray()  # their moving decisions, packed
        self._recent: list[tuple[npt.NDArray[np.bool_], _Sums]] = []  # blocks after them

    @property
    def nbytes(self) -> int:
        """Bytes the state holds (the fixed bins, the settled decisions, the newer blocks)."""
        recent = sum(m.nbytes + s.nbytes for m, s in self._recent)
        return self._fixed.nbytes + len(self._bits) + recent

    @staticmethod
    def _block(
        t: FloatArray, g: FloatArray, moving: npt.NDArray[np.bool_], s: int, e: int
    ) -> _Sums:
        dt = t[s:e] - (t[s - 1 : e - 1] if s else np.concatenate([t[:1], t[: e - 1]]))
        return _Sums.of(dt, g[s:e], moving[s:e])

    def _settle(self, moving: npt.NDArray[np.bool_], i: int, sums: _Sums) -> None:
        """Add block ``i`` (the next one) into the fixed bins."""
        self._fixed = self._fixed.plus(sums)
        self._bits.extend(np.packbits(moving[i * BLOCK : (i + 1) * BLOCK]).tobytes())
        self._settled = i + 1

    def update(
        self, t: FloatArray, g: FloatArray, moving: npt.NDArray[np.bool_], bias: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(3,) ``sum |w - bias| dt`` (rad, absolute) and (3, 3) ``sum (w - bias)(w -
        bias)^T dt`` (rad^2/s) over the samples t (n,) s, g (n, 3) rad/s where
        ``moving`` (n,); the recording extends the one of the previous call (the same
        first samples; a shorter one starts afresh).
        """
        n = t.size
        if n < self._n:
            self._reset()
        self._n = n
        full = n // BLOCK
        settled = self._settled
        if settled and not np.array_equal(
            np.frombuffer(self._bits, dtype=np.uint8), np.packbits(moving[: settled * BLOCK])
        ):  # a look of the whole recording changed a settled decision: sum them again
            self._reset()
            self._n = n
            for i in range(settled):
                self._settle(moving, i, self._block(t, g, moving, i * BLOCK, (i + 1) * BLOCK))
        first = self._settled
        del self._recent[max(full - first, 0) :]
        for j, (mask, _) in enumerate(self._recent):  # a decision changed: that block again
            s, e = (first + j) * BLOCK, (first + j + 1) * BLOCK
            if not np.array_equal(mask, moving[s:e]):
                self._recent[j] = (moving[s:e].copy(), self._block(t, g, moving, s, e))
        for i in range(first + len(self._recent), full):
            s, e = i * BLOCK, (i + 1) * BLOCK
            self._recent.append((moving[s:e].copy(), self._block(t, g, moving, s, e)))
        while self._recent and t[(self._settled + 1) * BLOCK - 1] <= t[-1] - SETTLED_S:
            _, sums = self._recent.pop(0)
            self._settle(moving, self._settled, sums)
        parts = [self._fixed, *(s for _, s in self._recent)]
        if n > full * BLOCK:
            parts.append(self._block(t, g, moving, full * BLOCK, n))
        turned, excitation = np.zeros(3), np.zeros((3, 3))
        for p in parts:
            turned = turned + p.turned(bias)
            excitation = excitation + p.excitation(bias)
        return np.abs(turned), excitation


__all__ = ["BINS", "BLOCK", "SETTLED_S", "TurnSums", "rate_bin", "rate_bin_edges"]
