"""Temperature model from known inputs at several temperatures (a chamber with
a tumble or a rate table): every parameter of ``z_out = M(T) z_in + b(T)``.

Sensor by sensor the model is linear in its ``(p + 1) + 3 (q + 1)``
parameters: columns ``(T - T_0)^c`` for the bias and ``(T - T_0)^a z_in_j`` for
the matrix. Rows carry equal total weight per temperature band; the
covariance is the sandwich ``A^-1 B A^-1 sigma_i^2`` (exact for white noise).
Reached through ``imukit.calibrate.least_squares(..., temperature=T)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.errors import BadInputError, DataError
from imukit.thermal.bands import DEFAULT_BANDS, Bands, bands
from imukit.thermal.fit import ThermalFit, band_means, residual_figures
from imukit.thermal.hysteresis import Hysteresis, direction, hysteresis
from imukit.thermal.model import KINDS, ThermalModel, sensor_parameter_index


def _design(x: FloatArray, z_in: FloatArray, order: int, scale_order: int) -> FloatArray:
    pb = x[:, None] ** np.arange(order + 1)
    pm = x[:, None] ** np.arange(scale_order + 1)
    cross = (pm[:, :, None] * z_in[:, None, :]).reshape(x.size, -1)  # (K, (q + 1) 3)
    return np.concatenate([pb, cross], axis=1)


def fit_known_inputs(
    z_in: Any,
    z_out: Any,
    temperature: Any,
    *,
    order: int = 3,
    scale_order: int = 1,
    reference: float | None = None,
    kind: str = "accelerometer",
    temperature_unit: str = "degC",
    t: Any = None,
    n_bands: int = DEFAULT_BANDS,
) -> ThermalFit:
    """Fit b(T) (order p) and M(T) (order q) from known inputs.

    Parameters
    ----------
    z_in
        (K, 3) known inputs (input units), body axes.
    z_out
        (K, N) outputs (output units).
    temperature
        (K,) sensor temperature, ``temperature_unit``.
    order, scale_order
        p and q, the degrees of the bias and of the matrix polynomials.
    reference
        T_0 (default: the middle of the range).
    t
        (K,) time, s, optional: with it heating and cooling are compared.
    """
    zi = np.asarray(z_in, dtype=np.float64)
    zo = np.asarray(z_out, dtype=np.float64)
    temp = np.asarray(temperature, dtype=np.float64)
    if zi.ndim != 2 or zi.shape[1] != 3:
        raise BadInputError(f"z_in must be (K, 3); got {zi.shape}")
    k = zi.shape[0]
    if zo.ndim != 2 or zo.shape[0] != k or zo.shape[1] < 3:
        raise BadInputError(f"z_out must be (K, N) with K = {k} and N >= 3; got {zo.shape}")
    if temp.shape != (k,) or not np.all(np.isfinite(temp)):
        raise BadInputError(f"temperature must be (K,) = ({k},) finite values; got {temp.shape}")
    if kind not in KINDS:
        raise BadInputError(f"kind must be one of {KINDS}; got {kind!r}")
    if order < 0 or scale_order < 0:
        raise BadInputError("order and scale_order must be >= 0")
    band = bands(temp, n_bands)
    if band.occupied < max(order, scale_order) + 1:
        raise DataError(
            f"the temperatures fill only {band.occupied} bands: polynomials of order "
            f"{max(order, scale_order)} need at least {max(order, scale_order) + 1}"
        )
    ref = 0.5 * (float(temp.min()) + float(temp.max())) if reference is None else float(reference)
    dt = temp - ref
    s = float(np.max(np.abs(dt))) or 1.0
    x = dt / s
    w = band.weights()[band.index]
    xd = _design(x, zi, order, scale_order)
    xw = xd * w[:, None]
    a = xd.T @ xw
    b = xw.T @ xw
    cond = float(np.linalg.cond(a))
    if not np.isfinite(cond) or cond > 1e14:
        raise DataError(
            "the inputs and temperatures cannot determine the model: the known inputs must "
            "span three directions at several temperatures (condition number "
            f"{cond:.3g} of the normal equations)"
        )
    a_inv = np.linalg.inv(a)
    coef = a_inv @ (xw.T @ zo)  # (P_i, N)
    r = zo - xd @ coef
    sand = a_inv @ b @ a_inv
    p_i = xd.shape[1]
    dof = k - 2 * p_i + float(np.trace(sand @ (xd.T @ xd)))
    if dof <= 0.5:
        raise BadInputError(f"{k} rows cannot support {p_i} parameters per sensor")
    sigma = np.sqrt(np.einsum("ki,ki->i", r, r) / dof)
    # Back to T units: column c of the bias divides by s^c, column (a, j) by s^a.
    unscale = np.r_[s ** -np.arange(order + 1.0), np.repeat(s ** -np.arange(scale_order + 1.0), 3)]
    coef_t = coef * unscale[:, None]
    n = zo.shape[1]
    pb = order + 1
    bias = coef_t[:pb]  # (p + 1, N)
    matrix = coef_t[pb:].reshape(scale_order + 1, 3, n).transpose(0, 2, 1)  # (q + 1, N, 3)
    # Covariance in the model's layout: b_c[i] at c * N + i, M_a[i, j] after the biases.
    n_params = n * pb + 3 * n * (scale_order + 1)
    cov = np.zeros((n_params, n_params))
    index = sensor_parameter_index(n, order, scale_order)
    for i in range(n):
        cov_i = sand * np.outer(unscale, unscale) * sigma[i] ** 2
        cov[np.ix_(index[i], index[i])] = cov_i
    model = ThermalModel(
        bias,
        matrix,
        ref,
        float(temp.min()),
        float(temp.max()),
        kind=kind,
        temperature_unit=temperature_unit,
        covariance=cov,
    )
    d = np.zeros(k) if t is None else direction(np.asarray(t, dtype=np.float64), temp)
    return summarise(model, r, sigma, band, d, weighting="bands")


def summarise(
    model: ThermalModel,
    residuals: FloatArray,
    sigma: FloatArray,
    band: Bands,
    heating: FloatArray,
    *,
    weighting: str,
) -> ThermalFit:
    """The :class:`ThermalFit` of a fitted model from its residuals (K, N):
    residual RMS and worst per axis, the band-mean residuals (the temperature
    residual), and heating against cooling (``heating`` (K,): +1 heating,
    -1 cooling, 0 unknown, :func:`imukit.thermal.hysteresis.direction`).
    """
    r = residuals
    k, n = r.shape
    group = band.index * 3 + (heating.astype(np.intp) + 1)
    g_n = band.counts.size * 3
    sums = np.asarray(
        np.stack([np.bincount(group, weights=r[:, i], minlength=g_n) for i in range(n)], 1),
        dtype=np.float64,
    )
    counts = np.bincount(group, minlength=g_n).astype(np.float64)
    hyst: Hysteresis = hysteresis(sums, counts, sigma)
    return ThermalFit(
        model=model,
        sigma=sigma,
        **residual_figures(r, band_means(sums, band)),
        bands=band,
        weighting=weighting,
        tau_std=None,
        hysteresis=hyst,
        undetermined=(),
        notes=tuple(hyst.notes(False)),
        n_samples=k,
    )
