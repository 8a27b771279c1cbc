"""Least-squares calibration from known inputs (MODEL.md section 3).

For K pairs (z_in,k known, z_out,k measured) each sensor i solves

    [m_i1, m_i2, m_i3, b_i] Z = z_out,i,     Z = [z_in,1 ... z_in,K ; 1 ... 1]

by QR on the column-scaled (and weighted) design ``Z^T`` -- never through the
normal equations, so raw counts of order 1e4 and inputs of order 1e-4 are
solved to rounding. The covariance of each sensor's 4 parameters is
``sigma_i^2 (Z W Z^T)^-1`` (the Cramer-Rao bound under Gaussian noise), the
sensors' blocks are independent.

Raw samples of one condition (``condition=`` labels, the same known input)
are reduced to their weighted means, counts and within-condition sums of
squares: the estimate, covariance and sigma are exactly those of the raw
solution, at the cost of one pass over the samples.
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from imukit import _core
from imukit._arrays import FloatArray, as_float_array, as_rows
from imukit.calibrate.errors import (
    ConditioningWarning,
    LackOfFitWarning,
    RobustWarning,
    UncertaintyWarning,
    UnitWarning,
)
from imukit.calibrate.observability import SINGULAR_RTOL, count_distinct, unobservable_error
from imukit.calibrate.result import (
    KINDS,
    Calibration,
    Provenance,
    sha256_of_arrays,
)
from imukit.calibrate.sensor_terms import SensorTerms, sensor_terms_arg
from imukit.units import likely_accel_unit, likely_gyro_unit

CONDITION_WARN = 1e4
"""Condition number of the scaled design above which a ConditioningWarning is issued."""
HUBER_C = 1.345
"""Huber threshold in standardised residuals (95 % efficiency under Gaussian noise)."""
MAX_REPORTED = 1000
"""At most this many down-weighted conditions are listed (the count is always given)."""


@dataclass(frozen=True)
class _Design:
    """Rows to fit: known inputs (R, 3), outputs (R, N), weights (R, N).

    For grouped data the rows are condition means, ``w`` the summed weights and
    ``ss_within`` (R, N) the weighted sums of squares about each mean.
    """

    z: FloatArray
    y: FloatArray
    w: FloatArray
    ss_within: FloatArray
    labels: list[str] | None  # None: the rows are their own labels (row index)
    counts: FloatArray | None  # (R, N) raw rows with weight > 0 behind each row; None: raw


@dataclass(frozen=True)
class _Fit:
    coef: FloatArray  # (N, 4)
    unit_cov: FloatArray  # (N, 4, 4): (Z W Z^T)^-1
    cond: float


def least_squares(
    z_in: Any,
    z_out: Any,
    *,
    sigma: Any = None,
    weights: Any = None,
    robust: bool = False,
    condition: Any = None,
    sensor_terms: Sequence[str] | None = None,
    kind: str = "accelerometer",
    input_unit: str = "",
    output_unit: str = "",
    frame: str = "body",
    source: str = "",
    max_iterations: int = 50,
    sigma_from: str = "samples",
) -> Calibration:
    """Estimate ``z_out = M z_in + b`` from known inputs, with its covariance.

    Parameters
    ----------
    z_in
        (K, 3) known inputs (specific force in m/s^2 or angular rate in rad/s,
        or ``input_unit``), body axes.
    z_out
        (K, N) measured outputs (output units, e.g. raw counts).
    sigma
        (N,) or one number: the noise standard deviation of one row of each
        sensor (output units), when known. Default: estimated from the residuals
        with K - 4 degrees of freedom.
    weights
        (K,) or (K, N) non-negative relative weights (inverse variances up to
        ``sigma^2``): row k of sensor i has variance ``sigma_i^2 / weights[k, i]``.
    robust
        True: Huber M-estimator by iteratively reweighted least squares; the
        conditions it down-weights are listed in ``Calibration.downweighted``
        and a :class:`RobustWarning` names them.
    condition
        (K,) labels grouping raw samples that share one known input; the rows
        of a condition are reduced to sufficient statistics (same result as the
        raw solution) and a robust fit weights whole conditions.
    sensor_terms
        Sensor-level terms to fit per sensor, any of ``"asymmetry"``, ``"k2"``,
        ``"k3"`` (on the sensor's own linear response, jointly with M and b),
        ``"dead_zone"`` (half-width, from inputs near zero) and ``"quantum"``
        (quantization step, from the output codes). See
        :mod:`imukit.calibrate.sensor_terms` for the model and units.
    kind
        ``"accelerometer"`` or ``"gyroscope"`` (recorded, and used in advice).
    input_unit, output_unit, frame, source
        Recorded in the result (default units: SI of the kind).
    max_iterations
        Iteration limit of the robust and sensor-term fits.
    sigma_from
        Where an estimated ``sigma`` comes from when the rows fall into
        conditions (labelled, or runs of one known input): ``"samples"`` (every
        residual, the Cramer-Rao bound for white noise; a :class:`LackOfFitWarning`
        says when the condition means scatter more than that noise predicts) or
        ``"conditions"`` (the scatter of the condition means about the fit, with
        R - 4 degrees of freedom for R conditions: honest when the noise is
        correlated within a condition, as the bias instability of a MEMS sensor
        makes it over a static position). The F test behind both is recorded in
        ``provenance.method_info["lack_of_fit"]``.

    Returns
    -------
    Calibration
        ``M`` (N, 3), ``b`` (N,), ``covariance`` (4N, 4N) over theta = [m_11,
        m_12, m_13, b_1, ..., b_N], ``std_M``, ``std_b``, ``residuals`` (K, N),
        ``sigma`` (N,), ``dof``, ``condition_number``.

    Raises
    ------
    UnobservableError
        When the known inputs cannot determine the parameters (fewer than 4
        distinct inputs, or all on one plane); the message names the
        parameters and the conditions to add.
    ValueError
        For malformed arguments.

    Warns
    -----
    UncertaintyWarning
        K = 4 (no degrees of freedom) without ``sigma``: the covariance is NaN.
    ConditioningWarning
        Condition number of the scaled design above 1e4.
    """
    z, y = known_input_rows(z_in, z_out)
    for name, arr in (("z_in", z), ("z_out", y)):
        if not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(arr.reshape(arr.shape[0], -1)), 1))[0])
            raise ValueError(
                f"{name} holds NaN or inf (first in row {bad}): drop those rows before calibrating"
            )
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")
    k_rows, n = y.shape
    sig = _sigma_arg(sigma, n)
    w = _weights_arg(weights, k_rows, n)
    terms = sensor_terms_arg(sensor_terms)
    if robust and terms:
        raise ValueError(
            "robust=True cannot be combined with sensor_terms: fit the robust cluster "
            "first, drop the down-weighted conditions, then fit the sensor terms"
        )
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1; got {max_iterations}")
    check_input_units(z, kind, input_unit)

    # The input's SHA-256 (provenance) is computed beside the fit: hashlib
    # releases the GIL, and on 1e6 samples it costs as much as the fit.
    # Small inputs are hashed inline: a thread's start-up (GIL hand-over) costs more.
    digest: list[str] = []
    hasher = threading.Thread(target=lambda: digest.append(sha256_of_arrays(z, y)), daemon=True)
    threaded = y.size + z.size > 200_000
    if threaded:
        hasher.start()  # on an exception it just finishes on its own (it only reads)
    else:
        digest.append(sha256_of_arrays(z, y))
    design = _design(z, y, w, condition, auto=not robust, unit_weights=weights is None)
    method_info: dict[str, Any] = {}

    fit = _solve(design.z, design.y, design.w, n, kind)
    robust_w = np.ones_like(design.w)
    if robust:
        fit, robust_w, info = _huber(design, fit, sig, n, kind, max_iterations)
        method_info.update(info)
    if fit.cond > CONDITION_WARN:
        warnings.warn(
            f"the known inputs are poorly conditioned (condition number {fit.cond:.3g} of the "
            "scaled design): small errors in the data become large parameter errors; spread "
            "the conditions over all axes, both signs",
            ConditioningWarning,
            stacklevel=2,
        )

    weff = design.w * robust_w
    n_rows_used = _rows_used(design, weff)
    coef = fit.coef
    unit_cov = fit.unit_cov
    sensor_terms_out: tuple[SensorTerms, ...] | None = None
    n_params = np.full(n, 4)
    if set(terms) - {"quantum"}:
        coef, unit_cov, sensor_terms_out, n_params = _fit_terms(
            design, coef, terms, kind, max_iterations
        )
    elif terms:
        sensor_terms_out = tuple(SensorTerms() for _ in range(n))  # quantum only, below

    pred_rows = _predict(design.z, coef, sensor_terms_out)
    r = design.y - pred_rows
    rss = np.sum(weff * r**2, axis=0) + np.sum(robust_w * design.ss_within, axis=0)
    dof_per = n_rows_used - n_params
    dof = int(np.min(dof_per))
    lack = _lack_of_fit(design, weff, robust_w, r, n_rows_used, n_params)
    if lack is not None:
        method_info["lack_of_fit"] = {
            "F": lack.f.tolist(),
            "p_value": lack.p_value.tolist(),
            "dof": [lack.dof_between.tolist(), lack.dof_within.tolist()],
            "sigma_from": sigma_from,
        }
    if sigma_from not in ("samples", "conditions"):
        raise ValueError(f"sigma_from must be 'samples' or 'conditions'; got {sigma_from!r}")
    if sigma_from == "conditions" and sig is None:
        if lack is None:
            raise ValueError(
                "sigma_from='conditions' needs rows grouped into more conditions than "
                "parameters (pass condition= labels, or runs of one known input), with "
                "several samples in each"
            )
        # The means' scatter, in the variance of one sample (the means are
        # weighted by their counts): correlated noise within a condition, which
        # the pure-error part cannot see, counts in full.
        rss = np.sum(weff * r**2, axis=0)
        dof_per = lack.dof_between
        dof = int(np.min(dof_per))
    elif sig is None and lack is not None and np.any(lack.p_value < LACK_OF_FIT_P):
        worst = int(np.argmax(lack.f))
        warnings.warn(
            f"the condition means scatter {math.sqrt(lack.f[worst]):.2g} times more than "
            f"the sample noise predicts (sensor {worst + 1}: F = {lack.f[worst]:.3g} on "
            f"{int(lack.dof_between[worst])} and {int(lack.dof_within[worst])} dof, "
            f"p = {lack.p_value[worst]:.2g}): the noise is correlated within a condition "
            "or the model misses a term, so the std from the samples is optimistic; "
            "pass sigma_from='conditions' (--sigma-from conditions) to take it from the "
            "scatter between conditions",
            LackOfFitWarning,
            stacklevel=2,
        )
    if sig is None:
        with np.errstate(invalid="ignore", divide="ignore"):
            sig_est = np.where(dof_per > 0, np.sqrt(rss / np.maximum(dof_per, 1)), math.nan)
        if dof <= 0:
            warnings.warn(
                f"exactly as many rows as parameters ({int(np.min(n_rows_used))} rows, "
                f"{int(np.max(n_params))} parameters per sensor): the solution fits the data "
                "exactly and its uncertainty cannot be estimated without sigma; pass sigma= "
                "(the output noise) or add conditions",
                UncertaintyWarning,
                stacklevel=2,
            )
        sigma_out = sig_est
    else:
        sigma_out = sig

    cov_blocks = sigma_out[:, None, None] ** 2 * unit_cov  # (N, p, p)
    covariance = np.zeros((4 * n, 4 * n))
    for i in range(n):
        covariance[4 * i : 4 * i + 4, 4 * i : 4 * i + 4] = cov_blocks[i, :4, :4]
    if not np.all(np.isfinite(covariance)):
        covariance[:] = math.nan  # unknown uncertainty: all NaN (null in the file)
    if sensor_terms_out is not None:
        sensor_terms_out = tuple(
            _with_std(t, cov_blocks[i], terms) for i, t in enumerate(sensor_terms_out)
        )
        if "quantum" in terms:
            from imukit.calibrate.quantization import quantization_step

            sensor_terms_out = tuple(
                _replace_quantum(t, *quantization_step(y[:, i], name=f"z_out[:, {i}]"))
                for i, t in enumerate(sensor_terms_out)
            )

    # Residuals per input row (raw samples when grouped).
    if design.counts is not None:
        residuals = y - _predict(z, coef, sensor_terms_out)
    else:
        residuals = r
    residuals.flags.writeable = False  # handed to the result without a copy

    downweighted: tuple[str, ...] = ()
    if robust:
        order = np.argsort(np.min(robust_w, axis=1), kind="stable")
        flagged = [int(k) for k in order if np.min(robust_w[k]) < 1.0]
        downweighted = tuple(
            design.labels[k] if design.labels is not None else str(k)
            for k in flagged[:MAX_REPORTED]
        )
        method_info["n_downweighted"] = len(flagged)
        if flagged:
            shown = ", ".join(downweighted[:10]) + (" ..." if len(flagged) > 10 else "")
            warnings.warn(
                f"the robust fit down-weighted {len(flagged)} condition(s): {shown}",
                RobustWarning,
                stacklevel=2,
            )
    if weights is not None:
        method_info["weighted"] = True
    if threaded:
        hasher.join()
    return Calibration(
        M=coef[:, :3],
        b=coef[:, 3],
        covariance=covariance,
        residuals=residuals,
        sigma=sigma_out,
        dof=dof,
        condition_number=fit.cond,
        kind=kind,  # type: ignore[arg-type]
        input_unit=input_unit,
        output_unit=output_unit,
        frame=frame,
        method="least-squares",
        provenance=Provenance(input_sha256=digest[0], source=source, method_info=method_info),
        sensor_terms=sensor_terms_out,
        sigma_given=sig is not None,
        downweighted=downweighted,
    )


# Arguments ----------------------------------------------------------------


def known_input_rows(z_in: Any, z_out: Any) -> tuple[FloatArray, FloatArray]:
    """``z_in`` as (K, 3) and ``z_out`` as (K, N) float64; a (K,) ``z_out`` is one sensor.

    Raises ValueError naming the argument when the shapes do not match.
    """
    z = as_rows("z_in", z_in, 3)
    y = as_float_array("z_out", z_out)
    if y.ndim == 1 and y.shape[0] == z.shape[0]:
        y = y[:, np.newaxis]
    if y.ndim != 2 or y.shape[0] != z.shape[0] or y.shape[1] < 1:
        raise ValueError(f"z_out must be (K, N) with K = len(z_in) = {z.shape[0]}; got {y.shape}")
    return z, y


def check_input_units(z: FloatArray, kind: str, input_unit: str) -> None:
    """Warn (:class:`UnitWarning`) when SI known inputs look like g or deg/s.

    The judgement is :mod:`imukit.units`: accelerometer inputs whose median norm
    is about 1, gyroscope inputs faster than any rate table (known rates).
    """
    # A subsample is enough to recognise a unit (and keeps this cheap on 1e6 rows).
    sub = z[:: max(1, len(z) // 4096)]
    norms = np.sqrt(np.einsum("ij,ij->i", sub, sub))
    if kind == "accelerometer" and input_unit in ("", "m/s^2"):
        unit, why = likely_accel_unit(norms)
        if unit == "g":
            warnings.warn(
                f"the known inputs have norms near 1 ({why}): that looks like g units, not "
                "m/s^2; multiply by 9.80665 (or pass input_unit='g' if that is intended)",
                UnitWarning,
                stacklevel=3,
            )
    if kind == "gyroscope" and input_unit in ("", "rad/s"):
        unit, why = likely_gyro_unit(norms, context="table")
        if unit == "deg/s":
            warnings.warn(
                f"known rates that look like deg/s ({why}); convert with numpy.radians "
                "(or pass input_unit='deg/s' if that is intended)",
                UnitWarning,
                stacklevel=3,
            )


LACK_OF_FIT_P = 1e-3
"""p-value of the lack-of-fit F test below which a LackOfFitWarning is issued."""


@dataclass(frozen=True)
class _LackOfFit:
    f: FloatArray  # (N,) F statistic: between-condition over within-condition variance
    p_value: FloatArray  # (N,)
    dof_between: FloatArray  # (N,) R - parameters
    dof_within: FloatArray  # (N,) samples - R


def _lack_of_fit(
    design: _Design,
    weff: FloatArray,
    robust_w: FloatArray,
    r: FloatArray,
    n_rows_used: FloatArray,
    n_params: FloatArray,
) -> _LackOfFit | None:
    """F test of the condition means' residuals against the within-condition noise.

    Under white noise both variances estimate sigma^2 and their ratio follows
    F(R - p, K - R). None when the rows are not grouped or either side has no
    degrees of freedom.
    """
    if design.counts is None:
        return None
    r_used = np.sum(weff > 0, axis=0).astype(np.float64)
    dof_between = r_used - n_params
    dof_within = n_rows_used - r_used
    ss_within = np.sum(robust_w * design.ss_within, axis=0)
    if np.any(dof_between <= 0) or np.any(dof_within <= 0) or np.any(ss_within <= 0):
        return None
    within = ss_within / dof_within
    between = np.sum(weff * r**2, axis=0) / dof_between
    f = between / within
    from scipy.special import fdtrc  # the F distribution's upper tail

    return _LackOfFit(f, fdtrc(dof_between, dof_within, f), dof_between, dof_within)


def _sigma_arg(sigma: Any, n: int) -> FloatArray | None:
    if sigma is None:
        return None
    s = as_float_array("sigma", sigma, allow_nan=False)
    if s.ndim == 0:
        s = np.full(n, float(s))
    if s.shape != (n,):
        raise ValueError(f"sigma must be one number or ({n},), one per sensor; got {s.shape}")
    if np.any(s <= 0):
        raise ValueError("sigma must be > 0 (the output noise standard deviation)")
    return s


def _weights_arg(weights: Any, k: int, n: int) -> FloatArray:
    if weights is None:
        return np.ones((k, n))
    w = as_float_array("weights", weights, allow_nan=False)
    if w.shape == (k,):
        w = np.repeat(w[:, np.newaxis], n, axis=1)
    if w.shape != (k, n):
        raise ValueError(f"weights must be ({k},) or ({k}, {n}); got {w.shape}")
    if np.any(w < 0):
        raise ValueError("weights must be >= 0 (relative inverse variances)")
    return w


# Design and solve -----------------------------------------------------------


def _design(
    z: FloatArray,
    y: FloatArray,
    w: FloatArray,
    condition: Any,
    *,
    auto: bool,
    unit_weights: bool = False,
) -> _Design:
    """The rows to fit: raw rows, or sufficient statistics of conditions.

    With ``condition`` labels the rows of each label are reduced to weighted
    means, summed weights and within-condition sums of squares; without them
    (and ``auto``), runs of consecutive identical known inputs are reduced the
    same way when that shortens the design at least 8-fold. Either way the
    least-squares problem is the raw one, exactly (up to rounding).
    """
    k, n = y.shape
    if condition is None:
        if auto and k >= 64:
            ne = z[1:] != z[:-1]
            change = np.flatnonzero(ne[:, 0] | ne[:, 1] | ne[:, 2]) + 1
            if len(change) + 1 <= k // 8:
                starts = np.concatenate([[0], change])
                return _merge(*_segments(z, y, w, starts, unit_weights), None, None)
        return _Design(z, y, w, np.zeros((1, n)), None, None)
    lab = np.asarray(condition)
    if lab.shape != (k,):
        raise ValueError(f"condition must be (K,) = ({k},) labels, one per row; got {lab.shape}")
    # Samples of one condition usually come in runs: reduce the runs first.
    change = np.flatnonzero(lab[1:] != lab[:-1]) + 1
    starts = np.concatenate([[0], change]).astype(np.intp)
    seg = _segments(z, y, w, starts, unit_weights)
    seg_labels = lab[starts]
    if seg_labels.dtype.kind in "iu" and seg_labels.min() >= 0 and seg_labels.max() < 4 * k + 1024:
        present = np.bincount(seg_labels) > 0
        keys = np.flatnonzero(present)
        codes = (np.cumsum(present) - 1)[seg_labels]
    else:
        keys, codes = np.unique(seg_labels, return_inverse=True)
    return _merge(*seg, np.asarray(codes, dtype=np.intp).ravel(), [str(x) for x in keys.tolist()])


_Seg = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


def _segments(z: FloatArray, y: FloatArray, w: FloatArray, starts: Any, unit_weights: bool) -> _Seg:
    """Per run of rows: input, spread of the input, weight, mean, within-SS, count."""
    lengths = np.diff(np.append(starts, len(z)))
    # Usually every row of a run holds the very same input: one comparison pass.
    differs = z[1:] != z[:-1]
    differs[starts[1:] - 1] = False  # run boundaries may differ
    if not np.any(differs):
        zbar = z[starts]
        spread = np.zeros(len(starts))
    else:
        zbar = np.add.reduceat(z, starts, axis=0) / lengths[:, None]
        spread = np.max(
            np.maximum.reduceat(z, starts, axis=0) - np.minimum.reduceat(z, starts, axis=0), axis=1
        )
    if unit_weights:
        wsum = np.repeat(lengths[:, None].astype(np.float64), y.shape[1], axis=1)
        ybar = np.add.reduceat(y, starts, axis=0) / wsum
        dy = y - np.repeat(ybar, lengths, axis=0)
        np.square(dy, out=dy)
        ss = np.add.reduceat(dy, starts, axis=0)
        cnt = wsum
    else:
        wsum = np.add.reduceat(w, starts, axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            ybar = np.where(wsum > 0, np.add.reduceat(w * y, starts, axis=0) / wsum, 0.0)
        dy = y - np.repeat(ybar, lengths, axis=0)
        ss = np.add.reduceat(w * dy * dy, starts, axis=0)
        cnt = np.add.reduceat((w > 0).astype(np.float64), starts, axis=0)
    return zbar, spread, wsum, ybar, ss, cnt


def _merge(
    zbar: FloatArray,
    spread: FloatArray,
    wsum: FloatArray,
    ybar: FloatArray,
    ss: FloatArray,
    cnt: FloatArray,
    codes: np.ndarray[Any, np.dtype[np.intp]] | None,
    labels: list[str] | None,
) -> _Design:
    """Pool runs that share a condition label (parallel sums of squares)."""
    tol = 1e-12 * max(float(np.max(np.abs(zbar))), 1e-300)
    dev = float(np.max(spread))
    if codes is not None and len(labels or ()) < len(codes):
        c = len(labels or ())
        zc = (
            np.column_stack([np.bincount(codes, zbar[:, j], c) for j in range(3)])
            / np.bincount(codes, minlength=c)[:, None]
        )
        dev = max(dev, float(np.max(np.abs(zbar - zc[codes]))))
        n = ybar.shape[1]
        wc = np.column_stack([np.bincount(codes, wsum[:, i], c) for i in range(n)])
        with np.errstate(invalid="ignore", divide="ignore"):
            yc = (
                np.column_stack([np.bincount(codes, wsum[:, i] * ybar[:, i], c) for i in range(n)])
                / wc
            )
        yc = np.where(wc > 0, yc, 0.0)
        d = ybar - yc[codes]
        ssc = np.column_stack(
            [np.bincount(codes, ss[:, i] + wsum[:, i] * d[:, i] ** 2, c) for i in range(n)]
        )
        cc = np.column_stack([np.bincount(codes, cnt[:, i], c) for i in range(n)])
        zbar, ybar = zc.astype(np.float64), yc.astype(np.float64)
        wsum, ss, cnt = wc.astype(np.float64), ssc.astype(np.float64), cc.astype(np.float64)
    elif codes is not None and labels is not None:
        labels = [labels[int(c)] for c in codes]  # one run per label: rows in run order
    if dev > tol:
        raise ValueError(
            f"condition groups rows whose known inputs differ (by up to {dev:.3g}): every "
            "row of one condition must have the same z_in; fix the labels or leave "
            "condition out to fit the rows as they are"
        )
    return _Design(zbar, ybar, wsum, ss, labels, cnt)


def _rows_used(design: _Design, weff: FloatArray) -> FloatArray:
    """(N,) number of raw rows with positive weight per sensor (the dof's K)."""
    if design.counts is None:
        used: FloatArray = np.sum(weff > 0, axis=0).astype(np.float64)
        return used
    out: FloatArray = np.sum(np.where(weff > 0, design.counts, 0.0), axis=0)
    return out


def _solve(
    z: FloatArray,
    y: FloatArray,
    w: FloatArray,
    n: int,
    kind: str,
    n_names: int | None = None,
) -> _Fit:
    """Weighted LS of every sensor by QR of the column-scaled design.

    One Householder QR of the augmented matrix ``[A | Y]`` (``mode="r"``) gives
    R of the design and ``Q^T Y`` without forming Q; the columns are scaled to
    unit maximum first so inputs of any magnitude are solved to rounding.
    """
    coef = np.empty((n, 4))
    unit_cov = np.empty((n, 4, 4))
    cond = 0.0
    shared = bool(np.all(w == w[:, :1]))
    groups: list[tuple[list[int], FloatArray]] = (
        [(list(range(n)), w[:, 0])] if shared else [([i], w[:, i]) for i in range(n)]
    )
    for sensors, wi in groups:
        m = len(sensors)
        if np.all(wi > 0):
            zk, yk = z, (y if m == n else y[:, sensors])
            sw = None if np.all(wi == 1.0) else np.sqrt(wi)
        else:
            keep = wi > 0
            zk, yk = z[keep], y[keep][:, sensors]
            sw = np.sqrt(wi[keep])
        rows = zk.shape[0]
        aug = np.empty((rows, 4 + m), order="F")  # LAPACK's layout: no copy in qr
        aug[:, :3] = zk
        aug[:, 3] = 1.0
        aug[:, 4:] = yk
        if sw is not None:
            aug *= sw[:, None]
        scale = np.max(np.abs(aug[:, :4]), axis=0) if rows else np.ones(4)
        scale[scale == 0] = 1.0
        aug[:, :4] /= scale
        if rows < 4:
            _raise_singular(aug[:, :4], zk, scale, n_names or n, kind)
        # In place on the Fortran-ordered buffer: no copy of the 1e6-row matrix.
        (r_qr,) = scipy.linalg.qr(aug, mode="r", overwrite_a=True, check_finite=False)
        r_aug: FloatArray = np.asarray(r_qr, dtype=np.float64)
        r = r_aug[:4, :4]
        s = np.linalg.svd(r, compute_uv=False)
        if s[-1] <= SINGULAR_RTOL * s[0]:
            _raise_singular(r, zk, scale, n_names or n, kind)
        cond = max(cond, float(s[0] / s[-1]))
        # LAPACK's triangular inverse: exact back-substitution, no solver overhead.
        rinv, info = scipy.linalg.lapack.dtrtri(np.array(r, order="F"), lower=0)
        if info != 0:
            _raise_singular(r, zk, scale, n_names or n, kind)
        sol = rinv @ r_aug[:4, 4:]
        ucov = (rinv @ rinv.T) / np.outer(scale, scale)
        for jj, i in enumerate(sensors):
            coef[i] = sol[:, jj] / scale
            unit_cov[i] = ucov
    return _Fit(coef, unit_cov, cond)


def design_covariance(
    z_in: Any, *, weights: Any = None, kind: str = "accelerometer", n_sensors: int = 1
) -> tuple[FloatArray, float]:
    """Unit covariance ``(Z W Z^T)^-1`` (4, 4) of one sensor's [m_i1, m_i2, m_i3, b_i].

    The covariance of a calibration from inputs ``z_in`` (K, 3) is this matrix
    times sigma_i^2 (the noise variance of one row). Returns it with the
    condition number of the scaled design; raises UnobservableError (naming
    ``n_sensors`` sensors' parameters) when the inputs cannot determine them.
    """
    z = as_rows("z_in", z_in, 3)
    if not np.all(np.isfinite(z)):
        raise ValueError("z_in must contain only finite numbers")
    w = _weights_arg(weights, z.shape[0], 1)
    fit = _solve(z, np.zeros((z.shape[0], 1)), w, 1, kind, n_names=n_sensors)
    return fit.unit_cov[0], fit.cond


def _raise_singular(
    r: FloatArray, z_used: FloatArray, scale: FloatArray, n: int, kind: str
) -> None:
    """Raise the UnobservableError for the (scaled) design's triangular factor ``r``
    (or the few rows themselves when there are fewer than 4).
    """
    if r.shape[0] == 0:
        null = np.eye(4)
    else:
        small = np.vstack([r, np.zeros((max(0, 4 - r.shape[0]), 4))])
        _, s, vt = np.linalg.svd(small)
        null = vt[s <= SINGULAR_RTOL * max(s[0], 1e-300)].T
    raise unobservable_error(null, scale, n, kind=kind, n_distinct=count_distinct(z_used))


def _huber(
    design: _Design,
    fit: _Fit,
    sigma: FloatArray | None,
    n: int,
    kind: str,
    max_iterations: int,
) -> tuple[_Fit, FloatArray, dict[str, Any]]:
    """Huber IRLS over the design rows (conditions when grouped)."""
    # Scale: the within-condition scatter when there is one (outliers in the
    # known inputs leave it clean), else the MAD of the standardised residuals.
    counts = design.counts[:, 0] if design.counts is not None else np.ones(design.z.shape[0])
    within_dof = float(np.sum(counts) - design.z.shape[0])
    hw = np.ones_like(design.w)
    a = np.column_stack([design.z, np.ones(design.z.shape[0])])
    iterations = 0
    scale_src = "given sigma"
    for iterations in range(1, max_iterations + 1):  # noqa: B007
        r = design.y - a @ fit.coef.T
        u = r * np.sqrt(design.w)
        if sigma is not None:
            s = sigma
        elif within_dof > 0 and np.all(np.sum(design.ss_within, axis=0) > 0):
            s = np.sqrt(np.sum(design.ss_within, axis=0) / within_dof)
            scale_src = "within-condition scatter"
        else:
            med = np.median(u, axis=0)
            s = 1.4826 * np.median(np.abs(u - med), axis=0)
            s = np.where(s > 0, s, np.finfo(float).tiny)
            scale_src = "median absolute deviation"
        t = np.abs(u) / s
        new = np.where(t <= HUBER_C, 1.0, HUBER_C / np.maximum(t, 1e-300))
        old_coef = fit.coef
        fit = _solve(design.z, design.y, design.w * new, n, kind)
        change = np.max(np.abs(fit.coef - old_coef) / (np.abs(old_coef) + 1e-300))
        hw = new
        if change < 1e-12:
            break
    info = {
        "robust": "huber",
        "huber_threshold": HUBER_C,
        "robust_scale": scale_src,
        "iterations": iterations,
    }
    return fit, hw, info


# Sensor-level terms ---------------------------------------------------------

_TERM_ORDER = ("asymmetry", "k2", "k3", "dead_zone")


def _response(
    u: FloatArray, b: float, vals: dict[str, float]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Output, d y / d u, d y / d dead_zone and the dead-zoned response w."""
    d = vals.get("dead_zone", 0.0)
    outside = np.abs(u) > d
    w = np.where(outside, u - d * np.sign(u), 0.0)
    a, k2, k3 = vals.get("asymmetry", 0.0), vals.get("k2", 0.0), vals.get("k3", 0.0)
    yv = w + 0.5 * a * np.abs(w) + k2 * w**2 + k3 * w**3 + b
    dydw = 1.0 + 0.5 * a * np.sign(w) + 2.0 * k2 * w + 3.0 * k3 * w**2
    dydu = np.where(outside, dydw, 0.0)
    dydd = np.where(outside, -dydw * np.sign(u), 0.0)
    return yv, dydu, dydd, w


def _predict(z: FloatArray, coef: FloatArray, terms: tuple[SensorTerms, ...] | None) -> FloatArray:
    if terms is None:
        out_lin: FloatArray = _core.affine_rows(
            z, np.ascontiguousarray(coef[:, :3]), np.ascontiguousarray(coef[:, 3])
        )
        return out_lin
    lin: FloatArray = _core.affine_rows(
        z, np.ascontiguousarray(coef[:, :3]), np.zeros(coef.shape[0])
    )
    out = np.empty_like(lin)
    for i, t in enumerate(terms):
        vals = {k: float(getattr(t, k)) for k in _TERM_ORDER if getattr(t, k) is not None}
        out[:, i] = _response(lin[:, i], float(coef[i, 3]), vals)[0]
    return out


def _unpack(th: FloatArray, fitted: list[str]) -> dict[str, float]:
    return {name: float(th[4 + j]) for j, name in enumerate(fitted)}


def _terms_residual(
    th: FloatArray, zi: FloatArray, yi: FloatArray, sw: FloatArray, fitted: list[str]
) -> tuple[FloatArray, FloatArray]:
    """Weighted residuals and Jacobian of one sensor's model (see sensor_terms)."""
    u = zi @ th[:3]
    yv, dydu, dydd, w = _response(u, float(th[3]), _unpack(th, fitted))
    regressors = {"asymmetry": 0.5 * np.abs(w), "k2": w**2, "k3": w**3, "dead_zone": dydd}
    cols = [dydu[:, None] * zi, np.ones((len(u), 1))]
    cols += [regressors[name][:, None] for name in fitted]
    jac = np.hstack(cols) * sw[:, None]
    return (yi - yv) * sw, jac


def _fit_terms(
    design: _Design,
    coef0: FloatArray,
    terms: tuple[str, ...],
    kind: str,
    max_iterations: int,
) -> tuple[FloatArray, FloatArray, tuple[SensorTerms, ...], FloatArray]:
    """Gauss-Newton per sensor over [m_i, b_i, terms] on the (grouped) rows."""
    fitted = [t for t in _TERM_ORDER if t in terms]
    n = coef0.shape[0]
    p = 4 + len(fitted)
    coef = coef0.copy()
    unit_cov = np.empty((n, p, p))
    results = []
    z = design.z
    for i in range(n):
        wi = design.w[:, i]
        keep = wi > 0
        zi, yi, sw = z[keep], design.y[keep, i], np.sqrt(wi[keep])
        theta = np.concatenate([coef[i], np.zeros(len(fitted))])

        def resid_jac(
            th: FloatArray, zi: FloatArray = zi, yi: FloatArray = yi, sw: FloatArray = sw
        ) -> tuple[FloatArray, FloatArray]:
            return _terms_residual(th, zi, yi, sw, fitted)

        res, jac = resid_jac(theta)
        cost = float(res @ res)
        for _ in range(max_iterations):
            scale = np.max(np.abs(jac), axis=0)
            scale[scale == 0] = 1.0
            step_s, *_ = np.linalg.lstsq(jac / scale, res, rcond=None)
            step = step_s / scale
            lam = 1.0
            improved = False
            while lam > 1e-6:
                trial = theta + lam * step
                if "dead_zone" in fitted:
                    j = 4 + fitted.index("dead_zone")
                    trial[j] = max(trial[j], 0.0)
                r2, j2 = resid_jac(trial)
                c2 = float(r2 @ r2)
                if c2 <= cost:
                    improved = True
                    break
                lam *= 0.5
            if not improved:
                break
            rel = np.max(np.abs(trial - theta) / (np.abs(theta) + 1e-300))
            theta, res, jac, cost = trial, r2, j2, c2
            if rel < 1e-12:
                break
        scale = np.max(np.abs(jac), axis=0)
        scale[scale == 0] = 1.0
        js = jac / scale
        _, s, vt = np.linalg.svd(js, full_matrices=False)
        if len(s) < p or s[-1] <= 1e-8 * s[0]:
            raise _terms_unobservable(i, fitted, s, vt, zi @ theta[:3], kind)
        vinv = (vt.T / s**2) @ vt
        unit_cov[i] = vinv / np.outer(scale, scale)
        coef[i] = theta[:4]
        vals = _unpack(theta, fitted)
        results.append(
            SensorTerms(**{k: v for k, v in vals.items()}, **{k + "_std": 0.0 for k in vals})
        )
    return coef, unit_cov, tuple(results), np.full(n, p)


def _terms_unobservable(
    i: int, fitted: list[str], s: FloatArray, vt: FloatArray, u: FloatArray, kind: str
) -> Exception:
    from imukit.calibrate.errors import UnobservableError

    names = ["m_{}1", "m_{}2", "m_{}3", "b_{}", *[f + "_{}" for f in fitted]]
    null = vt[s <= 1e-8 * s[0]] if len(s) == len(names) else vt[-1:]
    weight = np.sqrt(np.sum(null**2, axis=0))
    bad = [names[j].format(i + 1) for j in range(len(names)) if weight[j] > 1e-6]
    scale = float(np.max(np.abs(u))) or 1.0
    levels = len(np.unique(np.round(u / (scale * 1e-6))))
    signs = "both signs" if np.any(u > 0) and np.any(u < 0) else "one sign only"
    advice = "add conditions at more distinct input levels of that sensor, of both signs " + (
        "(tilted positions between up and down)"
        if kind == "accelerometer"
        else "(more table rates, small and large)"
    )
    if "dead_zone" in fitted:
        advice += (
            "; rows whose response lies inside the dead zone carry no information, so "
            "misalignments need conditions where the other axes' inputs are large while "
            "this sensor's response is outside the zone"
        )
    return UnobservableError(
        f"sensor {i + 1}: the sensor-level terms {fitted} cannot be fitted: its own input "
        f"takes {levels} distinct level(s) ({signs}), so {', '.join(bad)} are not separable; "
        + advice,
        parameters=tuple(bad),
        advice=advice,
    )


def _with_std(t: SensorTerms, cov: FloatArray, terms: tuple[str, ...]) -> SensorTerms:
    fitted = [x for x in _TERM_ORDER if x in terms]
    kw: dict[str, float | None] = {}
    for j, name in enumerate(fitted):
        kw[name] = getattr(t, name)
        kw[name + "_std"] = (
            float(math.sqrt(max(cov[4 + j, 4 + j], 0.0)))
            if np.isfinite(cov[4 + j, 4 + j])
            else math.nan
        )
    return SensorTerms(**kw)


def _replace_quantum(t: SensorTerms, q: float, q_std: float) -> SensorTerms:
    from dataclasses import replace

    return replace(t, quantum=q, quantum_std=q_std)
