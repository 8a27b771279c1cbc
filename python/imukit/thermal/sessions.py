"""Temperature model from calibrations made at several temperatures (hand-held
sessions in a fridge, at room temperature, warm), combined with their
covariances as weights.

Each session s gives theta_s = [m_i1, m_i2, m_i3, b_i] per sensor (the
:class:`imukit.calibrate.Calibration` layout) with covariance C_s at its mean
temperature T_s. The model is theta(T) = sum_k theta_k (T - T_0)^k with
degree ``order`` for the biases and ``scale_order`` for M. Generalised least
squares, weights C_s^-1; the chi-square of the sessions about the model says
whether their scatter is what their covariances claim.

A magnetometer's calibrations (hard iron ``b``, symmetric soft iron ``M``, sphere frame)
enter in the same layout through :func:`magnetometer_rows`; the model at T_0 goes back
to the file's magnetometer block through :func:`magnetometer_at`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.errors import BadInputError, MismatchError, NotDeterminedError
from imukit.thermal.model import ThermalModel


@dataclass(frozen=True)
class SessionFit:
    """The combined temperature model of several calibrations.

    Attributes
    ----------
    model
        :class:`ThermalModel` with covariance (from the sessions' covariances).
    chi2, dof
        Chi-square of the sessions about the model and its degrees of freedom.
    temperatures
        (S,) the sessions' temperatures.
    notes
        Words on the fit (too few sessions, scatter beyond the covariances).
    """

    model: ThermalModel
    chi2: float
    dof: int
    temperatures: FloatArray
    notes: tuple[str, ...]


def combine_sessions(
    calibrations: Sequence[Any],
    temperatures: Any,
    *,
    order: int = 1,
    scale_order: int = 1,
    reference: float | None = None,
    temperature_unit: str = "degC",
) -> SessionFit:
    """Fit b(T) and M(T) to calibrations made at several temperatures.

    Parameters
    ----------
    calibrations
        S :class:`~imukit.calibrate.Calibration` of one kind with finite
        covariance (4N, 4N), or S :class:`KindRows` of magnetometer calibrations
        (:func:`magnetometer_rows`).
    temperatures
        (S,) the mean sensor temperature of each session.
    order, scale_order
        Degrees of b(T) and M(T); S must exceed both.
    reference
        T_0 (default: the middle of the sessions' temperatures).
    """
    temps = np.asarray(temperatures, dtype=np.float64)
    n_s = len(calibrations)
    if temps.shape != (n_s,) or not np.all(np.isfinite(temps)):
        raise BadInputError(f"temperatures must be ({n_s},) finite values; got {temps.shape}")
    if n_s <= max(order, scale_order):
        raise BadInputError(
            f"{n_s} sessions cannot determine polynomials of degree {max(order, scale_order)}: "
            f"calibrate at {max(order, scale_order) + 1} or more temperatures"
        )
    need = max(order, scale_order) + 1
    distinct = _distinct_temperatures(temps)
    if distinct < need:
        raise NotDeterminedError(
            f"the sessions were made at {distinct} distinct temperature(s) "
            f"({', '.join(f'{x:.6g}' for x in temps)}): sessions at one temperature determine "
            f"no change with temperature, and polynomials of degree {need - 1} need {need}; "
            "calibrate at more temperatures",
            parameters=("b_1",),
        )
    kind = calibrations[0].kind
    n = calibrations[0].n_sensors
    units = {(c.input_unit, c.output_unit) for c in calibrations}
    if len(units) > 1:
        raise MismatchError(
            "the calibrations are in different units (input -> output: "
            + "; ".join(f"{i} -> {o}" for i, o in sorted(units))
            + "): sessions combine only in one unit; recalibrate them from data read alike "
            "(the same accel_unit= / gyro_unit=)"
        )
    for c in calibrations:
        if c.kind != kind or c.n_sensors != n:
            raise BadInputError("every calibration must be of the same kind and number of sensors")
        if np.linalg.matrix_rank(np.nan_to_num(np.asarray(c.M, dtype=np.float64))) < 3:
            raise BadInputError(
                f"a {kind} calibration has an M of rank < 3 (the cluster cannot sense every "
                "direction): it is no calibration to combine; recalibrate that session"
            )
        if not np.all(np.isfinite(c.covariance)):
            raise BadInputError(
                "a calibration without a finite covariance cannot be weighted: recalibrate "
                "with enough degrees of freedom"
            )
    ref = 0.5 * (float(temps.min()) + float(temps.max())) if reference is None else float(reference)
    dt = temps - ref
    s = float(np.max(np.abs(dt))) or 1.0
    x = dt / s
    # theta index (i, c): c < 3 is m_ic, c = 3 is b_i; its polynomial degree.
    degree = np.tile([scale_order] * 3 + [order], n)
    # Entries a convention fixes (zero variance in every session, e.g. the
    # rotation of a calibration without known orientations) are not estimated:
    # they keep their common value, with zero variance.
    variances = np.array([np.diag(np.asarray(c.covariance)) for c in calibrations])
    scale_var = max(float(variances.max()), np.finfo(float).tiny)
    fixed = np.all(variances <= 1e-20 * scale_var, axis=0)
    fixed_value = np.array([np.asarray(c.theta) for c in calibrations]).mean(axis=0)
    cols: list[tuple[int, int]] = [
        (j, k) for j in range(4 * n) if not fixed[j] for k in range(degree[j] + 1)
    ]
    p = len(cols)
    a = np.zeros((p, p))
    rhs = np.zeros(p)
    designs = []
    ranks = 0
    for c, xs in zip(calibrations, x, strict=True):
        d = np.zeros((4 * n, p))
        for col, (j, k) in enumerate(cols):
            d[j, col] = xs**k
        w, rank = _pinv(np.asarray(c.covariance, dtype=np.float64))
        ranks += rank
        th = np.where(fixed, 0.0, np.asarray(c.theta))
        a += d.T @ w @ d
        rhs += d.T @ w @ th
        designs.append((d, w, th))
    cov_x, rank_a = _pinv(a)
    beta = cov_x @ rhs
    chi2 = float(sum((th - d @ beta) @ w @ (th - d @ beta) for d, w, th in designs))
    # the ranks, not the counts: a magnetometer's theta holds its symmetric m_ij twice
    # (rank 9 of 12), and the model's m_ij(T), m_ji(T) are one polynomial
    dof = ranks - rank_a
    unscale = np.array([s**-k for _, k in cols])
    beta_t = beta * unscale
    cov_t = cov_x * np.outer(unscale, unscale)
    bias = np.zeros((order + 1, n))
    matrix = np.zeros((scale_order + 1, n, 3))
    # Model parameter index of each column, for the covariance.
    index = np.empty(p, dtype=np.intp)
    nb = n * (order + 1)
    for col, (j, k) in enumerate(cols):
        i, c_ = divmod(j, 4)
        if c_ == 3:
            bias[k, i] = beta_t[col]
            index[col] = k * n + i
        else:
            matrix[k, i, c_] = beta_t[col]
            index[col] = nb + k * 3 * n + 3 * i + c_
    n_params = nb + 3 * n * (scale_order + 1)
    cov = np.zeros((n_params, n_params))
    cov[np.ix_(index, index)] = cov_t
    for held in np.flatnonzero(fixed).tolist():
        i, c_ = divmod(held, 4)
        if c_ == 3:
            bias[0, i] = fixed_value[held]
        else:
            matrix[0, i, c_] = fixed_value[held]
    model = ThermalModel(
        bias,
        matrix,
        ref,
        float(temps.min()),
        float(temps.max()),
        kind=kind,
        temperature_unit=temperature_unit,
        covariance=cov,
    )
    notes = []
    if dof > 0:
        from scipy.stats import chi2 as chi2_dist

        pval = float(chi2_dist.sf(chi2, dof))
        if pval < 1e-3:
            notes.append(
                f"the sessions scatter about the model more than their covariances allow "
                f"(chi2 {chi2:.4g} for {dof} dof, p = {pval:.2g}): a higher degree, or "
                "temperatures not constant within a session"
            )
    else:
        notes.append("no degrees of freedom left: the model passes through the sessions")
    return SessionFit(model, chi2 if math.isfinite(chi2) else math.nan, dof, temps, tuple(notes))


def _pinv(c: FloatArray) -> tuple[FloatArray, int]:
    """The pseudo-inverse of a symmetric positive semi-definite ``c`` and its rank, taken
    on its equilibrated form (unit diagonal): the entries of a covariance span many
    decades (a hard iron in T^2 beside a soft iron's 1), which would put the rounding of
    its null directions (a magnetometer's m_ij - m_ji) above the cut-off of a plain
    pseudo-inverse and weigh it as information.
    """
    d = np.sqrt(np.clip(np.diag(c), 0.0, None))
    inv = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 0.0)
    e = c * np.outer(inv, inv)
    rank = int(
        np.linalg.matrix_rank(e, tol=1e-10 * max(float(np.abs(e).max()), 1e-300), hermitian=True)
    )
    out: FloatArray = np.linalg.pinv(e, rcond=1e-10, hermitian=True) * np.outer(inv, inv)
    return out, rank


def _distinct_temperatures(temps: FloatArray) -> int:
    """Number of distinct session temperatures: ones closer than 1e-9 of their
    magnitude (a file's rounding) count as one.
    """
    ordered = np.sort(temps)
    tol = 1e-9 * max(1.0, float(np.max(np.abs(ordered))))
    return 1 + int(np.count_nonzero(np.diff(ordered) > tol))


@dataclass(frozen=True, eq=False)
class KindRows:
    """A magnetometer calibration seen as a kind's calibration is: ``theta`` (12,) =
    ``[m_i1, m_i2, m_i3, b_i]`` per axis (the :class:`imukit.calibrate.Calibration`
    layout, sphere frame; raw unit per tesla and raw unit), its ``covariance`` (12, 12)
    (rank 9: ``m_ij`` and ``m_ji`` are the one symmetric entry), what
    :func:`combine_sessions` weighs by.
    """

    kind: str
    n_sensors: int
    input_unit: str
    output_unit: str
    M: FloatArray
    theta: FloatArray
    covariance: FloatArray


def _rows_map() -> FloatArray:
    """(12, 9) theta from the magnetometer's 9 parameters: a linear map, its columns
    read off the model itself (the layout stays the model's own).
    """
    from imukit._core import MagnetometerModel

    def theta(params: FloatArray) -> FloatArray:
        m = MagnetometerModel(params)
        return np.column_stack([np.asarray(m.M), np.asarray(m.b)]).ravel()

    # about the identity (a model refuses a singular M): the map is linear, so the
    # difference of each parameter's half step either side is its column
    one = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    steps = 0.5 * np.eye(9)
    return np.array([theta(one + e) - theta(one - e) for e in steps]).T


def magnetometer_rows(cal: Any) -> KindRows:
    """A :class:`~imukit.calibrate.magnetometer.MagnetometerCalibration` as
    :class:`KindRows`, for :func:`combine_sessions`.

    Raises
    ------
    NotDeterminedError
        A level-turn calibration (it does not determine M: turns through the sphere
        at each temperature do), or one without a covariance.
    """
    if cal.mode != "full" or cal.covariance is None:
        raise NotDeterminedError(
            f"a {cal.mode} magnetometer calibration does not determine the soft iron M "
            "(its null directions): M(T) needs calibrations through the whole sphere at "
            "each temperature",
            parameters=("M",),
        )
    j = _rows_map()
    return KindRows(
        "magnetometer",
        3,
        "T" if cal.norm_known else "norm",
        cal.raw_unit,
        np.asarray(cal.M, dtype=np.float64),
        j @ np.asarray(cal.params, dtype=np.float64),
        j @ np.asarray(cal.covariance, dtype=np.float64) @ j.T,
    )


def magnetometer_at(base: Any, theta: FloatArray, covariance: FloatArray) -> Any:
    """``base`` (a magnetometer calibration: its alignment, field, flags) with the 9
    parameters and covariance of ``theta`` (12,) and ``covariance`` (12, 12) in the
    :class:`KindRows` layout (the model at T_0): the least-squares inverse of the map,
    which averages ``m_ij`` and ``m_ji``.
    """
    from dataclasses import replace

    back = np.linalg.pinv(_rows_map())
    return replace(
        base,
        params=back @ np.asarray(theta, dtype=np.float64),
        covariance=back @ np.asarray(covariance, dtype=np.float64) @ back.T,
    )
