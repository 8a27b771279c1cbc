"""Equivalent degrees of freedom (EDF) of Allan-family variance estimates.

The confidence intervals of :func:`imukit.noise.allan` come from the chi-square
law with these degrees of freedom: NIST SP 1065 Table 5 (overlapping), Table 11
(total) and Greenhall (2004) for the modified variance, by the dominant noise
type at each tau (its frequency-noise exponent alpha, ``S_y ~ f^alpha``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray

IntArray = npt.NDArray[np.int64]

# Noise types by their frequency-noise exponent alpha (S_y ~ f^alpha).
WHITE_PHASE, WHITE_RATE, FLICKER_RATE, RANDOM_WALK_RATE = 2, 0, -1, -2


def edf(n_samples: int, m: IntArray, alpha: Any, method: str) -> FloatArray:
    """Equivalent degrees of freedom of the Allan variance estimate.

    Parameters
    ----------
    n_samples
        Rate samples per axis (the phase has ``n_samples + 1`` points).
    m
        (K,) averaging factors.
    alpha
        (K,) or (K, axes) frequency-noise exponents: 2 white phase (quantization),
        0 white rate (noise density), -1 flicker rate (bias instability),
        -2 random-walk rate (random walk, ramp).
    method
        ``"overlapping"`` uses NIST SP 1065 Table 5, ``"modified"`` Greenhall's
        (2004) algorithm, ``"total"`` SP 1065 Table 11 (``b T/tau - c``) for rate
        noises and Table 5 for white phase.

    Returns
    -------
    EDF, shape of ``alpha`` broadcast against ``m[:, None]`` when 2-D, >= 1.
    """
    big_n = float(n_samples + 1)
    a = np.asarray(alpha)
    mm = np.asarray(m, dtype=np.float64)
    if a.ndim == 2:
        mm = mm[:, None] * np.ones(a.shape)
    out = np.empty(a.shape, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        white_phase = (big_n + 1) * (big_n - 2 * mm) / (2 * (big_n - mm))
        white_rate = (3 * (big_n - 1) / (2 * mm) - 2 * (big_n - 2) / big_n) * (
            4 * mm**2 / (4 * mm**2 + 5)
        )
        flicker_rate = np.where(
            mm == 1,
            # SP 1065 Table 5 has (N - 2)^2; allantools' edf_simple drops the square
            # (an EDF below 1 for any N), which a Monte Carlo of flicker noise refutes.
            2 * (big_n - 2) ** 2 / (2.3 * big_n - 4.9),
            5 * big_n**2 / (4 * mm * (big_n + 3 * mm)),
        )
        walk_rate = (
            (big_n - 2)
            / (mm * (big_n - 3) ** 2)
            * ((big_n - 1) ** 2 - 3 * mm * (big_n - 1) + 4 * mm**2)
        )
        if method == "total":
            ratio = big_n / mm  # T / tau, T = N tau0 as in allantools.ci.edf_totdev
            white_rate = 1.50 * ratio
            flicker_rate = 1.17 * ratio - 0.22
            walk_rate = 0.93 * ratio - 0.36
    if method == "modified":
        flat_m = mm.ravel()
        flat_a = a.ravel()
        cache: dict[tuple[int, int], float] = {}
        for i, (mi, ai) in enumerate(zip(flat_m, flat_a, strict=True)):
            key = (int(mi), int(ai))
            if key not in cache:
                cache[key] = edf_modified(n_samples, *key)
            out.ravel()[i] = cache[key]
        return np.maximum(np.where(np.isfinite(out), out, 1.0), 1.0)
    out[a == WHITE_PHASE] = white_phase[a == WHITE_PHASE]
    out[a == WHITE_RATE] = white_rate[a == WHITE_RATE]
    out[a == FLICKER_RATE] = flicker_rate[a == FLICKER_RATE]
    out[a == RANDOM_WALK_RATE] = walk_rate[a == RANDOM_WALK_RATE]
    out = np.where(np.isfinite(out), out, 1.0)
    return np.maximum(out, 1.0)


# Greenhall (2004), "Uncertainty of stability variances based on finite
# differences", Table 1: (a0, a1) of the large-r EDF of the modified Allan
# variance (d = 2) by alpha, for 1/edf = (a0 - a1/r)/r.
_GREENHALL_TABLE1_D2 = {
    2: (7.0 / 9.0, 0.5),
    1: (0.997, 0.616),
    0: (1.033, 0.607),
    -1: (1.048, 0.534),
    -2: (1.302, 0.535),
}
_GREENHALL_J_MAX = 100


def _greenhall_sw(t: float, alpha: int) -> float:
    """Greenhall eq. (7): the generalised autocovariance kernel of f^alpha noise."""
    if alpha in (1, -1, -3):
        return 0.0 if t == 0 else t ** (3 - alpha) * math.log(abs(t))
    return -abs(t) if alpha == 2 else abs(t) ** (3 - alpha)


def _greenhall_sz(t: float, alpha: int) -> float:
    """Greenhall eqs. (8)-(9) for the modified Allan variance (F = 1, d = 2)."""

    def sx(u: float) -> float:
        return (
            2.0 * _greenhall_sw(u, alpha)
            - _greenhall_sw(u - 1.0, alpha)
            - _greenhall_sw(u + 1.0, alpha)
        )

    return 6 * sx(t) - 4 * sx(t - 1) - 4 * sx(t + 1) + sx(t - 2) + sx(t + 2)


def _greenhall_basic_sum(big_j: float, big_m: float, stride: float, alpha: int) -> float:
    """Greenhall eq. (10)."""
    total = _greenhall_sz(0.0, alpha) ** 2
    total += (1 - big_j / big_m) * _greenhall_sz(big_j / stride, alpha) ** 2
    for j in range(1, int(big_j)):
        total += 2 * (1 - j / big_m) * _greenhall_sz(j / stride, alpha) ** 2
    return total


def edf_modified(n_samples: int, m: int, alpha: int) -> float:
    """EDF of the overlapping modified Allan variance (Greenhall 2004, case 1).

    ``n_samples`` rate samples (``n_samples + 1`` phase points), factor ``m``,
    frequency-noise exponent ``alpha`` in 2..-2.
    """
    big_n = n_samples + 1
    big_m = 1.0 + math.floor(big_n - 3 * m)  # M = 1 + floor(S (N - L) / m), S = m, L = 3m
    if big_m < 1:
        return 1.0
    big_j = min(big_m, 3.0 * m)
    r = big_m / m
    sz0 = _greenhall_sz(0.0, alpha)
    if big_j <= _GREENHALL_J_MAX:
        inv = _greenhall_basic_sum(big_j, big_m, m, alpha) / (sz0**2 * big_m)
    elif r > 3:
        a0, a1 = _GREENHALL_TABLE1_D2[alpha]
        inv = (a0 - a1 / r) / r
    else:
        j_max = float(_GREENHALL_J_MAX)
        inv = _greenhall_basic_sum(j_max, j_max, j_max / r, alpha) / (sz0**2 * j_max)
    return 1.0 / inv
