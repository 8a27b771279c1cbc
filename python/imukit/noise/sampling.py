"""A recording's samples on the way to the Allan streams: their count, time, even spacing.

:class:`imukit.noise.AllanStream` needs the number of samples up front (it sizes
its averaging times by it) and evenly spaced samples. :func:`count_rows` finds
the count with at most one chunk read ahead; :func:`check_even` names the first
uneven step; :func:`resample_even` interpolates chunks onto ``k / rate``.
Time is seconds since the first sample, integer nanoseconds subtracted exactly
first (:func:`seconds_since`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.io import Recording

UNEVEN_TOLERANCE = 0.05
"""Largest relative deviation of a sample interval from 1/rate accepted as even."""
ROWS_MARGIN = 1.02
"""Margin on a row count extrapolated from the reader's progress (formats other than
text files): taus the record turns out too short for are dropped, so an estimate a
little long only costs a tau slot."""


class ReaderProgress:
    """The ``progress`` callback of :func:`imukit.io.iter_chunks`: the last (done, total).

    Bytes for text files; samples (or messages) for bags and ULog.
    """

    def __init__(self) -> None:
        self.done = 0
        self.total = 0

    def __call__(self, done: int, total: int) -> None:
        """Record the reader's latest (done, total)."""
        self.done, self.total = done, total


def count_rows(
    first: Recording, chunks: Iterator[Recording], progress: ReaderProgress
) -> tuple[int, list[Recording]]:
    """Samples per axis in the recording, and the chunks read ahead to know it.

    Parameters
    ----------
    first
        The first chunk, already read.
    chunks
        The remaining chunks (consumed only as far as returned in the list).
    progress
        The reader's progress after ``first``.

    Returns
    -------
    rows, ahead
        Exact when the recording ends within the first chunk; for a text file, the
        remaining lines; for bags and ULog (which report samples done and total after
        each chunk, so are read one chunk ahead), from that count; else extrapolated
        from the reader's progress with :data:`ROWS_MARGIN`. ``ahead`` holds the
        chunks read to know it, to be processed before ``chunks``.
    """
    ahead: list[Recording] = []
    if progress.total <= 0:
        # bags and ULog report (samples done, samples total) after each chunk
        nxt = next(chunks, None)
        if nxt is None:
            return len(first), ahead
        ahead.append(nxt)
        if progress.total <= 0:
            return len(first) + len(nxt), ahead
        return math.ceil(len(first) * progress.total / max(progress.done, 1)), ahead
    if progress.done >= progress.total:
        return len(first), ahead
    path = Path(str(first.source.get("path", "")))
    if path.is_file() and path.stat().st_size == progress.total:
        # a text file read by bytes: one row per remaining line (the count is cheap)
        return len(first) + lines_after(path, progress.done), ahead
    return math.ceil(len(first) * progress.total / max(progress.done, 1) * ROWS_MARGIN), ahead


def lines_after(path: Path, offset: int) -> int:
    """Lines from byte ``offset`` to the end (a last line without newline counts)."""
    n = 0
    last = b"\n"
    with path.open("rb") as f:
        f.seek(offset)
        while block := f.read(1 << 22):
            n += block.count(b"\n")
            last = block[-1:]
    return n + (0 if last == b"\n" else 1)


def seconds_since(rec: Recording, t0: Any) -> FloatArray | None:
    """(K,) time of ``rec``'s samples since ``t0``, s (integer nanoseconds subtracted first).

    ``t0`` is the first sample's ``t_ns`` (int) or ``t`` (s); None when ``rec`` has no time.
    """
    if rec.t_ns is not None:
        return np.asarray((rec.t_ns - t0).astype(np.float64) * 1e-9)
    if rec.t is not None:
        return np.asarray(rec.t - t0)
    return None


def check_even(t: FloatArray, prev_t: float | None, nominal: float, count: int) -> None:
    """Raise ValueError naming the first step of ``t`` off 1/rate by more than the tolerance.

    Parameters
    ----------
    t
        (K,) times of one chunk, s.
    prev_t
        The last time of the previous chunk, None for the first chunk.
    nominal
        1/rate, s.
    count
        Samples before this chunk (for the 1-based data row in the message).
    """
    tt = t if prev_t is None else np.concatenate([[prev_t], t])
    dt = np.diff(tt)
    off = np.abs(dt - nominal) > UNEVEN_TOLERANCE * nominal
    if np.any(off):
        bad = int(np.argmax(off))
        # 1-based data row of the sample that ends the bad step.
        row = count + bad + (2 if prev_t is None else 1)
        raise ValueError(
            f"timestamps are uneven: the step before data row {row} is "
            f"{dt[bad]:.6g} s against 1/rate = {nominal:.6g} s ({int(off.sum())} of {len(dt)} "
            f"steps in this block off by more than {UNEVEN_TOLERANCE:.0%}; steps range "
            f"{dt.min():.6g} to {dt.max():.6g} s). Use --uneven resample to interpolate onto "
            "an even grid, or --uneven ignore to treat the samples as even"
        )


def resample_even(
    chunks: Iterator[tuple[FloatArray, FloatArray]], rate: float
) -> Iterator[tuple[None, FloatArray]]:
    """Linear interpolation of (t since start (K,), values (K, C)) chunks onto ``k / rate``.

    Yields ``(None, values)`` per chunk: the samples at every grid time up to the
    chunk's last time (the next chunk continues from there, its first interval
    bridged by the previous chunk's last sample).
    """
    k = 0
    prev_t: Any = None
    prev_v: Any = None
    for t, v in chunks:
        if prev_t is not None:
            t = np.concatenate([[prev_t], t])
            v = np.vstack([prev_v, v])
        end = math.floor(t[-1] * rate + 1e-9)
        grid = np.arange(k, end + 1) / rate
        out = np.column_stack([np.interp(grid, t, v[:, j]) for j in range(v.shape[1])])
        k = end + 1
        prev_t, prev_v = float(t[-1]), v[-1:]
        yield None, out
