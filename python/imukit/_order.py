"""Order statistics as numpy gives them, without importing ``numpy.ma``.

:func:`numpy.median`, ``percentile`` and ``unique`` import ``numpy.ma`` on first
use to check for masked arrays: 10 to 40 ms, as much as the field fit itself,
paid by every command that finds rests or judges a unit. A partition gives the
same median (the middle value, or the mean of the two middle values; NaN when
any value is NaN), a sort the same distinct values.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt


def median(values: Any) -> float:
    """Median of all the values of ``values`` (any shape, converted to float64).

    NaN when ``values`` is empty or holds a NaN, as :func:`numpy.median`
    (without its warning for the empty case).
    """
    a = np.asarray(values, dtype=np.float64).ravel()
    n = a.size
    if n == 0 or np.isnan(a).any():
        return math.nan
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    part = np.partition(a, (k - 1, k))
    return float(np.mean(part[k - 1 : k + 1]))


def distinct(values: Any) -> npt.NDArray[Any]:
    """The sorted distinct values of an integer array (any shape), as :func:`numpy.unique`."""
    a = np.sort(np.asarray(values).ravel())
    if a.size == 0:
        return a
    keep = np.empty(a.size, dtype=np.bool_)
    keep[0] = True
    np.not_equal(a[1:], a[:-1], out=keep[1:])
    return a[keep]
