"""Temperature model from a static soak or ramp in one pose.

At rest in one pose the input ``z_in`` is constant (gravity, the earth's rate),
so each output axis is a polynomial of the temperature:
``z_out_i(T) = c_0i + sum_k c_ki (T - T_0)^k`` with ``c_ki = b_ki + (M_k z_in)_i``.
That is what one pose determines, and all it determines; :func:`thermal` says so
in :attr:`ThermalFit.undetermined`.

The fit is weighted least squares with equal total weight per temperature band
(:mod:`imukit.thermal.bands`), so an uneven ramp weighs every temperature alike.
Its covariance is the sandwich ``A^-1 B A^-1`` (A = X'WX, B = X'W^2X, times the
noise variance of each axis), exact for white noise under any weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from imukit import _core
from imukit._arrays import FloatArray
from imukit.errors import BadInputError, DataError
from imukit.thermal.bands import DEFAULT_BANDS, Bands, bands
from imukit.thermal.hysteresis import Hysteresis, direction, hysteresis
from imukit.thermal.model import (
    KINDS,
    STATIC_INPUT_KINDS,
    TEMPERATURE_UNITS,
    ThermalModel,
    die_temperature,
)

WEIGHTINGS = ("bands", "samples")


@dataclass(frozen=True)
class ThermalFit:
    """A fitted temperature model with what a certificate states about it.

    Attributes
    ----------
    model
        The :class:`ThermalModel` (covariance of its parameters included).
    sigma
        (N,) noise standard deviation of one sample per axis (output units).
    residual_rms, residual_worst
        (N,) RMS and largest absolute residual of the samples (output units).
    band_residual_rms, band_residual_worst
        (N,) RMS and worst of the band-mean residuals: the "temperature
        residual" (noise averaged out within each band), output units.
    bands
        The temperature bands used for the weights.
    weighting
        ``"bands"`` (equal weight per temperature band) or ``"samples"``.
    tau_std
        Standard deviation of the lag time constant, s (None without lag).
    hysteresis
        Heating-versus-cooling residual comparison (:class:`Hysteresis`).
    undetermined
        What the data cannot determine, in words.
    notes
        Further warnings in words (hysteresis, few bands, ...).
    """

    model: ThermalModel
    sigma: FloatArray
    residual_rms: FloatArray
    residual_worst: FloatArray
    band_residual_rms: FloatArray
    band_residual_worst: FloatArray
    bands: Bands
    weighting: str
    tau_std: float | None
    hysteresis: Hysteresis
    undetermined: tuple[str, ...]
    notes: tuple[str, ...]
    n_samples: int

    @property
    def change_coefficients(self) -> FloatArray:
        """(p, N) the temperature terms c_1..c_p of the bias (output units per unit^k)."""
        return np.asarray(self.model.bias[1:])

    @property
    def change_std(self) -> FloatArray:
        """(p, N) standard deviations of :attr:`change_coefficients`."""
        std = self.model.std
        assert std is not None
        n, p1 = self.model.n_sensors, self.model.bias_order + 1
        return np.asarray(std[: n * p1].reshape(p1, n)[1:])


@dataclass(frozen=True)
class _Poly:
    coef: FloatArray  # (p + 1, N), in x = (T - T_0) / s
    s_matrix: FloatArray  # (p + 1, p + 1), A^-1 B A^-1 in x units
    residuals: FloatArray  # (K, N)
    sigma: FloatArray  # (N,)
    a: FloatArray  # X'WX
    b: FloatArray  # X'W^2X
    group_sum: FloatArray  # (G, N) residual sums per (band, direction) group
    group_count: FloatArray  # (G,)
    rss: FloatArray  # (N,) residual sum of squares


def _design(x: FloatArray, order: int) -> FloatArray:
    return np.vander(x, order + 1, increasing=True)


def _poly_fit(x: FloatArray, z: FloatArray, groups: _Groups, order: int) -> _Poly:
    """Weighted polynomial fit from the core's per-group sums (one pass over K)."""
    p1 = order + 1
    # Outputs centred near their level keep the sums free of cancellation.
    shift = z[: min(z.shape[0], 1024)].mean(axis=0)
    mom = _core.thermal_moments(x, z - shift, groups.index, groups.n, order)
    w = groups.weight  # (G,)
    hankel = np.arange(p1)[:, None] + np.arange(p1)[None, :]
    power = mom.power  # (G, 2p + 1)
    a = np.einsum("g,gjk->jk", w, power[:, hankel])
    b = np.einsum("g,gjk->jk", w * w, power[:, hankel])
    xtx = power.sum(axis=0)[hankel]
    rhs = np.einsum("g,gji->ji", w, mom.cross)
    try:
        a_inv = np.linalg.inv(a)
        if not np.all(np.isfinite(a_inv)) or np.linalg.cond(a) > 1e14:
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError as exc:
        raise DataError(
            f"the temperatures cannot support a polynomial of order {order}: too few distinct "
            "temperatures (use a lower order or data over a wider range)"
        ) from exc
    coef = a_inv @ rhs
    group_sum = mom.cross[:, 0, :] - power[:, :p1] @ coef
    coef[0] += shift
    fitted = _core.thermal_evaluate(x, 0.0, -1e300, 1e300, np.ascontiguousarray(coef)).values
    r = z - fitted
    s = a_inv @ b @ a_inv
    # E[r'r] = sigma^2 (K - 2 tr H + tr H'H) for the oblique projection H = X A^-1 X'W.
    k = x.size
    dof = k - 2 * p1 + float(np.trace(s @ xtx))
    if dof <= 0.5:
        raise BadInputError(
            f"{k} samples cannot support a polynomial of order {order} with an uncertainty"
        )
    rss = np.einsum("ki,ki->i", r, r)
    # Noise-free data (a simulation) leave only rounding: floor sigma there,
    # so the covariance is tiny rather than 0/0.
    floor = np.finfo(np.float64).eps * max(float(np.abs(shift).max()), 1.0)
    sigma = np.maximum(np.sqrt(rss / dof), floor)
    return _Poly(coef, s, r, sigma, a, b, group_sum, mom.power[:, 0], rss)


@dataclass(frozen=True)
class _Groups:
    """Samples grouped by (temperature band, heating/cooling/neither)."""

    index: npt.NDArray[np.int64]  # (K,)
    n: int
    weight: FloatArray  # (G,) weight of one sample of the group
    sample_weight: FloatArray  # (K,)


def _groups(band: Bands, direction: FloatArray, weighting: str) -> _Groups:
    index = (band.index * 3 + (direction.astype(np.int64) + 1)).astype(np.int64)
    n = band.counts.size * 3
    if weighting == "bands":
        per_band = band.weights()
    else:
        per_band = np.ones(band.counts.size)
    weight = np.repeat(per_band, 3)
    return _Groups(index, n, weight, weight[index])


def _check(t: Any, temperature: Any, z_out: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
    z = np.asarray(z_out, dtype=np.float64)
    if z.ndim != 2 or z.shape[1] < 3:
        raise BadInputError(f"z_out must be (K, N) with N >= 3 axes; got shape {z.shape}")
    k = z.shape[0]
    tt = np.asarray(t, dtype=np.float64)
    temp = np.asarray(temperature, dtype=np.float64)
    for name, arr in (("t", tt), ("temperature", temp)):
        if arr.shape != (k,):
            raise BadInputError(
                f"{name} must be (K,) with K = {k} (rows of z_out); got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise BadInputError(f"{name} must be finite (no NaN or inf)")
    if not np.all(np.isfinite(z)):
        raise BadInputError("z_out must be finite (drop or interpolate the NaN samples first)")
    if k > 1 and np.any(np.diff(tt) < 0):
        raise BadInputError("t must be non-decreasing (seconds)")
    return tt, temp, z


def _lag_search(
    t: FloatArray, temp: FloatArray, z: FloatArray, groups: _Groups, order: int, ref: float
) -> float:
    """The tau (s) that minimises the weighted residual, by a log grid then golden section."""
    w = groups.sample_weight
    base = _poly_fit(_scaled(temp, ref)[0], z, groups, order)
    norm = 1.0 / np.maximum(base.sigma, np.finfo(float).tiny) ** 2
    steps = np.diff(t)
    h = float(np.median(steps[steps > 0])) if np.any(steps > 0) else 1.0
    span = max(float(t[-1] - t[0]), 10 * h)

    def cost(log_tau: float) -> float:
        die = die_temperature(t, temp, math.exp(log_tau))
        fit = _poly_fit(_scaled(die, ref)[0], z, groups, order)
        return float(np.einsum("ki,k,ki,i->", fit.residuals, w, fit.residuals, norm))

    grid = np.linspace(math.log(h), math.log(span), 25)
    costs = [cost(g) for g in grid]
    i = int(np.argmin(costs))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = cost(c), cost(d)
    for _ in range(30):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = cost(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = cost(d)
    return math.exp((lo + hi) / 2)


def _scaled(temp: FloatArray, ref: float) -> tuple[FloatArray, float]:
    dt = temp - ref
    s = float(np.max(np.abs(dt))) or 1.0
    return dt / s, s


def _joint_covariance(
    poly: _Poly, x: FloatArray, w: FloatArray, g: FloatArray | None
) -> tuple[FloatArray, float | None]:
    """Covariance of (coef in x units, axis by axis, then tau) by the sandwich."""
    p1, n = poly.coef.shape
    xd = _design(x, p1 - 1) if g is not None else np.zeros((0, p1))
    size = p1 * n + (0 if g is None else 1)
    a = np.zeros((size, size))
    b = np.zeros((size, size))
    var = poly.sigma**2
    for i in range(n):
        sl = slice(i * p1, (i + 1) * p1)
        a[sl, sl] = poly.a / var[i]
        b[sl, sl] = poly.b / var[i]
        if g is not None:
            gi = g[:, i]
            xa = xd.T @ (w * gi)
            xb = xd.T @ (w * w * gi)
            a[sl, -1] = a[-1, sl] = xa / var[i]
            b[sl, -1] = b[-1, sl] = xb / var[i]
            a[-1, -1] += float(gi @ (w * gi)) / var[i]
            b[-1, -1] += float(gi @ (w * w * gi)) / var[i]
    # Jacobi scaling first: the tau column can be 1e12 times smaller than the
    # coefficients', which an unscaled pseudo-inverse would silently truncate.
    d = 1.0 / np.sqrt(np.where(np.diag(a) > 0, np.diag(a), 1.0))
    a_s = a * np.outer(d, d)
    try:
        a_inv = np.linalg.inv(a_s)
    except np.linalg.LinAlgError:
        a_inv = np.linalg.pinv(a_s)
    cov = (a_inv @ (b * np.outer(d, d)) @ a_inv) * np.outer(d, d)
    tau_var = None if g is None else float(cov[-1, -1])
    return cov, tau_var


def thermal(
    t: Any,
    temperature: Any,
    z_out: Any,
    *,
    kind: str,
    order: int = 3,
    reference: float | None = None,
    lag: bool = False,
    base: Any = None,
    temperature_unit: str = "degC",
    n_bands: int = DEFAULT_BANDS,
    weighting: str = "bands",
) -> ThermalFit:
    """Fit the bias change with temperature from a static soak or ramp in one pose.

    Parameters
    ----------
    t
        (K,) time stamps, s (float64 seconds), non-decreasing.
    temperature
        (K,) the sensor's thermometer reading, in ``temperature_unit``.
    z_out
        (K, N) sensor output at rest in one pose, N >= 3 axes; SI units of the
        kind (m/s^2, rad/s), or the units of ``base`` when one is given.
    kind
        ``"accelerometer"``, ``"gyroscope"`` or ``"magnetometer"`` (raw output in T or
        counts at rest in the Earth's field; its ``base`` a
        :class:`~imukit.calibrate.magnetometer.MagnetometerCalibration`).
    order
        p, the degree of the bias polynomial (default 3, the autopilots' cubic).
    reference
        T_0. Default: the middle of the temperature range. Required with
        ``base``: the temperature the base calibration was made at.
    lag
        Estimate a thermal lag: the die follows the thermometer with time
        constant tau (s), estimated with its std.
    base
        An ordinary :class:`~imukit.calibrate.Calibration` made at T_0: its M and
        b become M_0 and b_0; the fit supplies the change from T_0.
    temperature_unit
        ``"degC"`` or ``"counts"``.
    n_bands
        Number of equal temperature bands for the weights.
    weighting
        ``"bands"`` (default: equal weight per band) or ``"samples"`` (a plain
        per-sample fit, for comparison: biased towards slow parts of a ramp).

    Returns
    -------
    ThermalFit
        The model with its covariance, residual figures, hysteresis check and
        what the data cannot determine.
    """
    tt, temp, z = _check(t, temperature, z_out)
    if kind not in KINDS:
        raise BadInputError(f"kind must be one of {KINDS}; got {kind!r}")
    if temperature_unit not in TEMPERATURE_UNITS:
        raise BadInputError(f"temperature_unit must be one of {TEMPERATURE_UNITS}")
    if weighting not in WEIGHTINGS:
        raise BadInputError(f"weighting must be one of {WEIGHTINGS}; got {weighting!r}")
    if not isinstance(order, int) or order < 0:
        raise BadInputError(f"order must be an integer >= 0; got {order!r}")
    if base is not None and reference is None:
        raise BadInputError(
            "with a base calibration (base=), give the temperature it was made at "
            "(reference=): the thermal model and the ordinary calibration must share T_0"
        )
    band = bands(temp, n_bands)
    if band.occupied < order + 1:
        raise DataError(
            f"the temperatures fill only {band.occupied} of {n_bands} bands over "
            f"[{temp.min():.6g}, {temp.max():.6g}] {temperature_unit}: a polynomial of order "
            f"{order} needs at least {order + 1} (use a lower order or a wider range)"
        )
    _require_span(temp, order, temperature_unit)
    groups = _groups(band, direction(tt, temp), weighting)
    t_low, t_high = float(band.edges[0]), float(band.edges[-1])
    ref = 0.5 * (t_low + t_high) if reference is None else float(reference)
    if not t_low <= ref <= t_high:
        raise BadInputError(
            f"the reference T_0 = {ref:.6g} {temperature_unit} (reference=) is outside the "
            f"fitted range [{t_low:.6g}, {t_high:.6g}] "
            f"{temperature_unit}: the polynomial would be extrapolated to it and stored as "
            "the base bias; give a T_0 inside the range, or record through T_0"
        )
    tau: float | None = None
    seen = temp
    if lag:
        tau = _lag_search(tt, temp, z, groups, order, ref)
        seen = die_temperature(tt, temp, tau)
    x, s = _scaled(seen, ref)
    poly = _poly_fit(x, z, groups, order)
    g = None
    if tau is not None:
        h = 1e-4 * tau
        d_die = (die_temperature(tt, temp, tau + h) - die_temperature(tt, temp, tau - h)) / (2 * h)
        dcoef = poly.coef[1:] * np.arange(1, order + 1)[:, None] / s  # d/dT in T units
        slope = _design(x, order - 1) @ dcoef if order > 0 else np.zeros(z.shape)
        g = slope * d_die[:, None]
    cov_x, tau_var = _joint_covariance(poly, x, groups.sample_weight, g)
    n, p1 = z.shape[1], order + 1
    # x units -> T units: coefficient k divides by s^k.
    scale = np.tile(s ** -np.arange(p1, dtype=float), n)
    if tau is not None:
        scale = np.r_[scale, 1.0]
    cov_t = cov_x * np.outer(scale, scale)
    coef_t = poly.coef * (s ** -np.arange(p1, dtype=float))[:, None]
    # Reorder the covariance from axis-by-axis to the model's row-by-row bias layout.
    perm = np.arange(p1 * n).reshape(n, p1).T.ravel()
    cov_bias = cov_t[np.ix_(perm, perm)]

    undetermined = _undetermined(kind, base is not None)
    bias = coef_t.copy()
    if base is None and z.shape[1] != 3:
        raise BadInputError(
            "a static fit without a base calibration needs N = 3 axes: for N > 3 give the "
            "calibration made at T_0 (base=)"
        )
    matrix = np.eye(3)[np.newaxis]
    if kind in STATIC_INPUT_KINDS:
        bias[0] = 0.0  # c_0 holds gravity (the Earth's field) along each axis: not a bias.
    if base is not None:
        bias[0] = np.asarray(base.b, dtype=np.float64)
        matrix = np.asarray(base.M, dtype=np.float64)[np.newaxis].copy()
    n_params = p1 * n + 3 * n
    cov = np.zeros((n_params, n_params))
    cov[: p1 * n, : p1 * n] = cov_bias
    held0 = kind in STATIC_INPUT_KINDS or base is not None
    if held0:
        cov[:n, :] = 0.0
        cov[:, :n] = 0.0
    if base is not None:
        fixed: tuple[str, ...] = ("b_0 and M_0 from base",)
    else:
        fixed = ("M_0",) + (("b_0",) if held0 else ())
    model = ThermalModel(
        bias,
        matrix,
        ref,
        t_low if tau is None else float(seen.min()),
        t_high if tau is None else float(seen.max()),
        kind=kind,
        temperature_unit=temperature_unit,
        tau=tau,
        covariance=cov,
        fixed=fixed,
    )
    hyst = hysteresis(poly.group_sum, poly.group_count, poly.sigma)
    notes = list(hyst.notes(lag))
    if weighting == "samples":
        notes.append("plain per-sample weights: slow parts of a ramp dominate this fit")
    return ThermalFit(
        model=model,
        sigma=poly.sigma,
        **residual_figures(poly.residuals, band_means(poly.group_sum, band)),
        bands=band,
        weighting=weighting,
        tau_std=None if tau_var is None else math.sqrt(max(tau_var, 0.0)),
        hysteresis=hyst,
        undetermined=undetermined,
        notes=tuple(notes),
        n_samples=int(z.shape[0]),
    )


def band_means(group_sum: FloatArray, band: Bands) -> FloatArray:
    """(B', N) the mean residual of every occupied band, from the (3 B, N) residual
    sums per band and direction (cooling, unknown, heating: ``3 band + direction + 1``).
    """
    sums = group_sum.reshape(-1, 3, group_sum.shape[1]).sum(axis=1)
    occupied = band.counts > 0
    return np.asarray(sums[occupied] / band.counts[occupied, None])


def residual_figures(r: FloatArray, means: FloatArray) -> dict[str, FloatArray]:
    """The residual fields of a :class:`ThermalFit` (each (N,), output units): the RMS
    and worst of the residuals ``r`` (K, N) and of the band means ``means`` (B', N)
    (:func:`band_means`), by the names of the fields.
    """
    return {
        "residual_rms": np.sqrt(np.einsum("ki,ki->i", r, r) / r.shape[0]),
        "residual_worst": np.maximum(r.max(axis=0), -r.min(axis=0)),
        "band_residual_rms": np.sqrt(np.mean(means**2, axis=0)),
        "band_residual_worst": np.max(np.abs(means), axis=0),
    }


def _undetermined(kind: str, has_base: bool) -> tuple[str, ...]:
    words = []
    if kind == "gyroscope":
        words.append(
            "one static pose: the bias change b_k and the change of scale factor and "
            "misalignment along the fixed input (the earth's rate, at most 7.3e-5 rad/s) "
            "cannot be separated; both are stored as b_k and M_1.. are not determined"
        )
        if not has_base:
            words.append(
                "b_0 includes the earth's rate along each axis; M_0 is not determined "
                "(identity; give an ordinary calibration made at T_0: base=)"
            )
    elif kind == "magnetometer":
        words.append(
            "one static pose: only the change of output along the fixed field direction is "
            "determined; the hard iron's change b_k and the soft iron's M_k h cannot be "
            "separated (stored as b_k), M_1.. are not determined (calibrations through the "
            "sphere at several temperatures determine them)"
        )
    else:
        words.append(
            "one static pose: only the change of output along the fixed gravity direction "
            "is determined; b_k and M_k g cannot be separated (stored as b_k), M_1.. are "
            "not determined"
        )
        if not has_base:
            words.append(
                "b_0 and M_0 are not determined (the constant output holds gravity): the model "
                "is the change from T_0 (b_0 = 0, M_0 = identity); give a calibration made at T_0 "
                "(base=)"
            )
    return tuple(words)


SPAN_STEPS = 10.0
"""How many thermometer steps (its resolution or its noise, whichever is larger) the
temperature span of a fit must cover: fewer cannot resolve a change with temperature."""


def thermometer_step(temperature: FloatArray) -> float:
    """The smallest temperature difference the readings resolve, in their unit.

    The larger of the thermometer's resolution (the smallest step between two
    distinct readings) and its noise (robust std of the second differences, which
    a smooth ramp leaves at the noise: ``std(d2) = sqrt(6) sigma``), and never
    below the readings' floating-point precision.

    Parameters
    ----------
    temperature
        (K,) thermometer readings, any unit.

    Returns
    -------
    float
        The step, in the readings' unit.
    """
    levels = np.unique(temperature)
    steps = np.diff(levels)
    resolution = float(steps.min()) if steps.size else 0.0
    noise = 0.0
    if temperature.size >= 3:
        d2 = np.diff(temperature, 2)
        noise = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
    precision = 1e-12 * max(1.0, float(np.max(np.abs(temperature))))
    return max(resolution, noise, precision)


def _span_resolved(temp: FloatArray, span: float) -> bool:
    """Whether ``span >= SPAN_STEPS * thermometer_step(temp)`` is certain from two
    cheap bounds (False: not certain, the step is to be computed).

    Resolution: 12 distinct readings (looked for in an even subsample) make 11
    steps within the span, so the smallest is at most ``span / 11``. Noise: when
    more than half the second differences ``d2`` lie within ``c / 2`` of zero,
    with ``c`` the median absolute deviation at which the noise would reach
    ``span / SPAN_STEPS``, the median of ``d2`` lies there too and more than half
    of ``|d2 - median|`` are below ``c``: the deviation is at most ``c``. Sorting
    the readings and two medians of a million samples cost a fifth of a fit;
    these take a pass over ``d2``.
    """
    if not span > 0.0 or span < SPAN_STEPS * 1e-12 * max(1.0, float(np.max(np.abs(temp)))):
        return False
    sub = temp[:: max(1, temp.size // 4096)]
    if np.unique(sub).size < 12:
        return False
    if temp.size < 3:
        return False
    # noise = 1.4826 MAD / sqrt(6) <= span / SPAN_STEPS  <=>  MAD <= c (with a margin)
    c = 0.999 * span * math.sqrt(6.0) / (1.4826 * SPAN_STEPS)
    near = int(np.count_nonzero(np.abs(np.diff(temp, 2)) <= 0.5 * c))
    return near >= (temp.size - 2) // 2 + 2


def _require_span(temp: FloatArray, order: int, unit: str) -> None:
    """Refuse a temperature span the thermometer cannot resolve into a slope."""
    if order == 0:
        return
    span = float(temp.max() - temp.min())
    if _span_resolved(temp, span):
        return
    step = thermometer_step(temp)
    if span < SPAN_STEPS * step:
        raise DataError(
            f"the temperature spans {span:.3g} {unit}, {span / step:.3g} times the "
            f"thermometer's resolution or noise ({step:.3g} {unit}): a change with "
            f"temperature needs a span of at least {SPAN_STEPS:g} of them "
            "(record over a wider temperature range)"
        )
