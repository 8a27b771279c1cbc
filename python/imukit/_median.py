"""The median of an array, as :func:`numpy.median` gives it, without ``numpy.ma``.

:func:`numpy.median` (and ``percentile``) import ``numpy.ma`` on first use to
check for masked arrays: 10 to 40 ms, as much as the field fit itself, paid by
every command that finds rests or judges a unit. A partition gives the same
number (the middle value, or the mean of the two middle values; NaN when any
value is NaN).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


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
