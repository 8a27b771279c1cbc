"""Field calibration without known orientations (hand-held sessions).

The user holds the IMU in many poses, resting a few seconds in each and turning
it between rests. From the rests alone (gravity norm only) the accelerometer is
fitted; from the rests the gyroscope bias and g-sensitivity; from the rotations
between rests the gyroscope scale and misalignment. The fits are in
``imukit._core`` (Levenberg-Marquardt with analytic Jacobians, exact rate
integration); this module chooses initial guesses and units, builds the
:class:`~imukit.calibrate.Calibration` results and their covariances.

Models, raw from true::

    raw_a = M_a a + b_a                 M_a lower triangular (body frame by convention)
    raw_g = M_g w + S_g a + b_g         M_g full 3 x 3, in the same body frame

Body frame: x along the accelerometer's x sensing axis, y in the plane of its x
and y axes, z completing a right-handed frame. Unknown orientations leave the
three rotations of the whole problem undetermined; this convention fixes them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imukit import _core
from imukit._arrays import FloatArray, as_rows
from imukit.calibrate.errors import UnobservableError
from imukit.calibrate.result import Calibration, GSensitivity, Provenance, sha256_of_arrays
from imukit.earth import EARTH_RATE, STANDARD_GRAVITY, normal_gravity
from imukit.statics import IntArray, StaticIntervals, static_intervals
from imukit.units import GYRO_SCALE_TOLERANCE, likely_raw_accel_unit

FIELD_FRAME = (
    "accelerometer frame: x along the accelerometer x axis, y in the plane of its x and y "
    "axes, z = x cross y (fixed by convention; the 3 rotations are unobservable without "
    "known orientations)"
)
UNOBSERVABLE_NOTE = (
    "Calibrated without known orientations: the 3 rotations between the sensor frame and "
    "any external frame are unobservable; M_a is lower triangular by convention (x along "
    "accelerometer x, y in its xy plane) and the gyroscope is expressed in that frame."
)
ACCEL_PARAMETERS = ("m_11", "m_21", "m_22", "m_31", "m_32", "m_33", "b_1", "b_2", "b_3")
"""The 9 free accelerometer parameters, in the core's order."""
_THETA_INDEX = (0, 4, 5, 8, 9, 10, 3, 7, 11)
"""Their positions in the Calibration's theta = [m_11, m_12, m_13, b_1, m_21, ...]."""

ACCEL_UNITS: dict[str, float] = {"m/s^2": 1.0, "g": STANDARD_GRAVITY, "mg": STANDARD_GRAVITY / 1e3}
"""Accelerometer units imukit names, and their size in m/s^2."""
GYRO_UNITS: dict[str, float] = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "mrad/s": 1e-3}
"""Gyroscope units imukit names, and their size in rad/s."""


class FieldCalibrationError(ValueError):
    """The recording cannot support a field calibration; the message says what to do."""


@dataclass(frozen=True)
class RestSummary:
    """Sufficient statistics of the rests of one sensor.

    Attributes
    ----------
    means
        (G, 3) mean raw output of each rest group.
    mean_cov
        (G, 3, 3) covariance of each mean (pooled within-rest covariance / samples).
    counts
        (G,) samples per rest.
    sample_cov
        (3, 3) pooled within-rest covariance of one sample.
    """

    means: FloatArray
    mean_cov: FloatArray
    counts: IntArray
    sample_cov: FloatArray


def rest_summary(x: FloatArray, statics: StaticIntervals) -> RestSummary:
    """Means and their covariance over every sample of every rest group of ``x`` (n, 3)."""
    groups = statics.group_samples()
    means = np.array([x[idx].mean(axis=0) for idx in groups]).reshape(-1, 3)
    counts = np.array([idx.size for idx in groups], dtype=np.int64)
    scatter = np.zeros((3, 3))
    # Pool within each interval (not across parts of a split rest, which may differ slightly).
    dof = 0
    for s, e in statics.intervals:
        d = x[s:e] - x[s:e].mean(axis=0)
        scatter += d.T @ d
        dof += int(e - s) - 1
    cov = scatter / max(dof, 1)
    # A coarse quantizer can make a quiet axis read one code: keep a floor of 1/12 LSB^2-like size.
    floor = max(float(np.trace(cov)) / 3.0, 1e-300) * 1e-6
    cov = cov + np.eye(3) * floor
    return RestSummary(means, cov[None, :, :] / counts[:, None, None], counts, cov)


def ellipsoid_guess(means: FloatArray, g: float) -> FloatArray:
    """Initial 9 parameters from the rest means alone (no unit hints).

    A general quadric ``r^T Q r + p^T r + c = 0`` is fitted to the means by linear
    least squares (its algebraic fit); the centre is the bias, and ``Q`` scaled to
    the gravity norm is ``M^-T M^-1``, whose lower-triangular factor gives M. When
    the rests do not determine a general quadric, an axis-aligned ellipsoid and
    then a sphere are tried.
    """
    r = np.asarray(means, dtype=np.float64)
    centre = r.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((r - centre) ** 2, axis=1)))) or 1.0
    z = (r - centre) / scale  # conditioned coordinates
    x, y, w = z[:, 0], z[:, 1], z[:, 2]
    designs = [
        np.column_stack(
            [x * x, y * y, w * w, 2 * x * y, 2 * x * w, 2 * y * w, x, y, w, np.ones_like(x)]
        ),
        np.column_stack([x * x, y * y, w * w, x, y, w, np.ones_like(x)]),
        np.column_stack([x * x + y * y + w * w, x, y, w, np.ones_like(x)]),
    ]
    for kind, d in enumerate(designs):
        if d.shape[0] < d.shape[1] - 1:
            continue
        _, s, vt = np.linalg.svd(d, full_matrices=False)
        if d.shape[0] >= d.shape[1] and s[-2] < 1e-9 * s[0]:
            continue  # a family of quadrics fits: not determined
        v = vt[-1]
        if kind == 0:
            q = np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
            p, c = v[6:9], v[9]
        elif kind == 1:
            q, p, c = np.diag(v[0:3]), v[3:6], v[6]
        else:
            q, p, c = np.eye(3) * v[0], v[1:4], v[4]
        if np.trace(q) < 0:
            q, p, c = -q, -p, -c
        try:
            ctr = -0.5 * np.linalg.solve(q, p)
        except np.linalg.LinAlgError:
            continue
        k = float(ctr @ q @ ctr - c)
        if k <= 0:
            continue
        a = q / k * scale**-2  # (r - b)^T A (r - b) = 1 in original units
        try:
            # A g^2... we want M^-T M^-1 = A g^2 with M^-1 lower triangular: flip-Cholesky.
            j = np.eye(3)[::-1]
            low = np.linalg.cholesky(j @ (a * g * g) @ j)
        except np.linalg.LinAlgError:
            continue
        minv = j @ low.T @ j  # lower triangular, minv^T minv = A g^2
        m = np.linalg.inv(minv)
        b = centre + scale * ctr
        return np.array([m[0, 0], m[1, 0], m[1, 1], m[2, 0], m[2, 1], m[2, 2], *b])
    raise FieldCalibrationError(
        "the rest means do not determine an ellipsoid: the poses are too few or all alike; "
        "rest in at least 9 (15 or more recommended) clearly different orientations"
    )


def infer_gyro_unit(scale: float) -> tuple[str, str]:
    """Name the raw gyroscope unit from the fitted rad/s per raw unit.

    The tolerance and why: :data:`imukit.units.GYRO_SCALE_TOLERANCE`.
    """
    for name, size in GYRO_UNITS.items():
        if abs(scale / size - 1.0) < GYRO_SCALE_TOLERANCE:
            return name, f"fitted scale {scale:.4g} rad/s per raw unit: raw gyroscope in {name}"
    lsb = (math.pi / 180.0) / scale
    return (
        "counts",
        f"fitted scale {scale:.4g} rad/s per raw unit: raw gyroscope in counts, "
        f"about {lsb:.4g} LSB/(deg/s)",
    )


def gyro_unit_message(fitted: float, given: str | None, *, note: str = "") -> tuple[str, str]:
    """The raw gyroscope unit and the sentence that says so, given or inferred.

    ``fitted`` is the fitted scale, rad/s per raw unit. With a ``given`` unit
    (one of :data:`GYRO_UNITS`) that the fitted scale agrees with, that unit
    stands; when the scale contradicts it, the data's unit is kept (as for the
    accelerometer: a file labelled deg/s with M = 932 per rad/s would lie) and
    the message says so; ``note`` is appended to the "given" sentence. Without
    one the unit is :func:`infer_gyro_unit`'s.
    """
    if given is None:
        return infer_gyro_unit(fitted)
    msg = f"raw gyroscope in {given} (given){note}"
    guess, _ = infer_gyro_unit(fitted)
    if guess != given:
        per = f"about {GYRO_UNITS[given] / fitted:.4g} raw units per {given}"
        msg += (
            f"; but the fitted scale {fitted:.4g} rad/s per raw unit ({per}) looks like "
            f"{guess}: kept the data's unit, {guess}"
        )
        return guess, msg
    return given, msg


def _covariance_scale(chi2: float, dof: int) -> float:
    """Inflate the Fisher covariance when the residuals are clearly larger than the noise.

    With the noise model right, chi2 ~ chi-square(dof) and the Fisher covariance
    stands. Beyond its 99 % quantile something else scatters the rests (hand
    tremor, non-white noise, nonlinearity), and the covariance is scaled by
    chi2 / dof, the usual estimate of the unmodelled variance.
    """
    if dof <= 0 or not math.isfinite(chi2):
        return 1.0
    return chi2 / dof if chi2 > _chi2_quantile_99(dof) else 1.0


def _chi2_quantile_99(dof: int) -> float:
    """99 % quantile of chi-square(dof), Wilson-Hilferty (within 1 % for dof >= 2).

    Spares importing scipy.stats (half a second) in every CLI run.
    """
    h = 2.0 / (9.0 * dof)
    return float(dof * (1.0 - h + 2.326348 * math.sqrt(h)) ** 3)


@dataclass(frozen=True, eq=False)
class AccelFieldFit:
    """The accelerometer part of a field calibration.

    Attributes
    ----------
    calibration
        M (3, 3) lower triangular (raw units per m/s^2), b (3,) raw units, the
        (12, 12) covariance over theta (zero rows for the 3 entries fixed by
        convention), residuals (G, 3) raw units per rest.
    norm_residuals
        (G,) ``|a_k| - g`` of each calibrated rest mean, m/s^2.
    norm_std
        (G,) standard deviation of each from the noise model, m/s^2.
    g
        Gravity norm used, m/s^2.
    raw_unit, unit_message
        Inferred unit of the raw accelerometer, and the sentence that says so.
    covariance_scale
        Factor applied to the Fisher covariance (1 unless chi2 is too large).
    chi2
        Sum of squared whitened norm residuals.
    fisher_covariance
        (9, 9) unscaled inverse Fisher information over ``ACCEL_PARAMETERS``.
    directions
        (G, 3) unit gravity direction (up) of each rest, body frame.
    """

    calibration: Calibration
    norm_residuals: FloatArray
    norm_std: FloatArray
    g: float
    raw_unit: str
    unit_message: str
    covariance_scale: float
    chi2: float
    fisher_covariance: FloatArray
    directions: FloatArray

    def specific_force(self, raw: FloatArray) -> FloatArray:
        """Calibrated specific force (n, 3) m/s^2 from raw (n, 3)."""
        out = np.asarray(
            (raw - self.calibration.b) @ np.linalg.inv(self.calibration.M).T, dtype=np.float64
        )
        return out


def fit_accelerometer(
    rests: RestSummary,
    *,
    g: float = STANDARD_GRAVITY,
    source: str = "",
    input_sha256: str = "",
) -> AccelFieldFit:
    """Orientation-free maximum-likelihood accelerometer fit on every rest.

    Parameters
    ----------
    rests
        Rest means and their covariance (raw units), from :func:`rest_summary`.
    g
        Local gravity norm, m/s^2.

    Returns
    -------
    AccelFieldFit

    Raises
    ------
    FieldCalibrationError
        Fewer than 9 rests, or rests that determine no ellipsoid.
    """
    k = rests.means.shape[0]
    if k < 9:
        raise FieldCalibrationError(
            f"found {k} rests; the 9 accelerometer parameters need at least 9, 15 or more "
            "recommended: rest longer or in more poses (if the IMU was held by hand during the "
            "rests, a higher static threshold, e.g. --threshold-factor 30, may find them)"
        )
    theta0 = ellipsoid_guess(rests.means, g)
    theta, fcov, res, rstd, chi2, _ = _core.field_fit_accelerometer(
        rests.means, rests.mean_cov, float(g), theta0, 200
    )
    dof = k - 9
    m = np.zeros((3, 3))
    for (i, j), v in zip(((0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)), theta[:6], strict=True):
        m[i, j] = v
    b = theta[6:9].copy()
    if fcov is None:
        fcov = np.full((9, 9), np.nan)
    scale = _covariance_scale(chi2, dof)
    cov12 = np.zeros((12, 12))
    idx = np.array(_THETA_INDEX)
    cov12[np.ix_(idx, idx)] = fcov * scale
    a = np.linalg.solve(m, (rests.means - b).T).T
    u = a / np.linalg.norm(a, axis=1, keepdims=True)
    resid = (m @ (u * res[:, None]).T).T  # raw-unit residual of each rest mean
    raw_norm = float(np.median(np.linalg.norm(rests.means - b, axis=1)))
    unit, msg = likely_raw_accel_unit(raw_norm * STANDARD_GRAVITY / g)
    with np.errstate(invalid="ignore"):
        jac = np.sqrt(np.clip(np.diag(fcov), 0, None))
    cond = float(np.linalg.cond(fcov / np.outer(jac, jac))) if np.all(jac > 0) else math.inf
    cal = Calibration(
        M=m,
        b=b,
        covariance=cov12,
        residuals=resid,
        sigma=np.sqrt(np.diag(rests.sample_cov)),
        dof=dof,
        condition_number=cond,
        kind="accelerometer",
        input_unit="m/s^2",
        output_unit=unit,
        frame=FIELD_FRAME,
        method="field",
        sigma_given=False,
        provenance=Provenance(
            input_sha256=input_sha256,
            source=source,
            method_info={
                "model": "raw = M a + b, M lower triangular (9 parameters)",
                "estimator": (
                    "maximum likelihood on every rest mean (gravity norm), Fisher covariance"
                ),
                "unobservable": UNOBSERVABLE_NOTE,
                "g_m_s2": float(g),
                "rests": int(k),
                "chi2": float(chi2),
                "covariance_scale": float(scale),
                "inferred_raw_unit": unit,
            },
        ),
    )
    return AccelFieldFit(cal, res, rstd, float(g), unit, msg, scale, float(chi2), fcov, u)


@dataclass(frozen=True, eq=False)
class GyroFieldFit:
    """The gyroscope part of a field calibration.

    Attributes
    ----------
    calibration
        M_g (3, 3) raw units per rad/s in the accelerometer's body frame, b_g (3,)
        raw units (the bias at zero specific force), covariance (12, 12).
    g_sensitivity
        S_g (raw gyro units per m/s^2) with its covariance, or None when not fitted.
    g_sensitivity_message
        Why S_g was or was not fitted.
    spans
        (K, 2) sample ranges of the motions used.
    motion_residuals
        (K, 2) residual of each motion: the predicted minus the measured gravity
        direction on the tangent plane, rad.
    motion_angles
        (K,) angle between the gravity directions at the two ends, rad.
    rest_residuals
        (G, 3) raw-unit residuals of the rest means of the bias (and S_g) fit.
    turned
        (3,) total rotation about each body axis over all motions used, rad.
    raw_unit, unit_message
        Unit of the raw gyroscope (given or inferred) and the sentence on it.
    covariance_scale, chi2
        As for the accelerometer.
    dropped_motions
        Motions not used (a gap or saturated sample inside), as (start, end).
    """

    calibration: Calibration
    g_sensitivity: GSensitivity | None
    g_sensitivity_message: str
    spans: IntArray
    motion_residuals: FloatArray
    motion_angles: FloatArray
    rest_residuals: FloatArray
    turned: FloatArray
    raw_unit: str
    unit_message: str
    covariance_scale: float
    chi2: float
    dropped_motions: tuple[tuple[int, int], ...] = ()

    def rate(self, raw: FloatArray, specific_force: FloatArray | None = None) -> FloatArray:
        """Calibrated angular rate (n, 3) rad/s from raw (n, 3) (and specific force, m/s^2)."""
        y = raw - self.calibration.b
        if self.g_sensitivity is not None and specific_force is not None:
            y = y - specific_force @ self.g_sensitivity.S.T
        out = np.asarray(y @ np.linalg.inv(self.calibration.M).T, dtype=np.float64)
        return out


def _gyro_rest_fit(
    wmeans: FloatArray,
    wcounts: IntArray,
    accel_means: FloatArray,
    earth_vertical: FloatArray | None,
    estimate_s: bool,
) -> tuple[
    FloatArray, FloatArray, FloatArray | None, FloatArray | None, FloatArray, str, FloatArray
]:
    """Bias (and S_g) from the rest means: w_k = b + S a_k, weighted by samples.

    The weights are the sample counts; the variance of one sample-weight is
    estimated from the residuals (so bias drift and the horizontal Earth rate,
    which scatter the rests beyond the white noise, are in the uncertainty).
    Returns b, cov_b (3, 3), S or None, cov_S (9, 9) or None, residuals (G, 3), the
    message, and the joint covariance (12, 12) of [b, vec(S)] (S rows zero if not fitted).
    """
    y = wmeans if earth_vertical is None else wmeans - earth_vertical
    w = wcounts.astype(np.float64)
    k = y.shape[0]
    joint = np.zeros((12, 12))
    if estimate_s:
        design = np.column_stack([accel_means, np.ones(k)])
        sw = np.sqrt(w)[:, None]
        scaled = design * sw
        sv = np.linalg.svd(scaled / np.linalg.norm(scaled, axis=0), compute_uv=False)
        if k >= 6 and sv[-1] > 1e-3 * sv[0]:
            coef, *_ = np.linalg.lstsq(scaled, y * sw, rcond=None)
            res = y - design @ coef
            s2 = np.sum(w[:, None] * res**2, axis=0) / (k - 4)
            inv = np.linalg.inv(scaled.T @ scaled)
            cov_s = np.zeros((9, 9))
            for i in range(3):
                cov_s[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = s2[i] * inv[:3, :3]
                idx = [3 + 3 * i, 4 + 3 * i, 5 + 3 * i, i]
                joint[np.ix_(idx, idx)] = s2[i] * inv
            msg = (
                f"g-sensitivity S_g estimated from {k} rests (turn it off with --no-g-sensitivity)"
            )
            return coef[3], np.diag(s2 * inv[3, 3]), coef[:3].T, cov_s, res, msg, joint
        msg = (
            f"g-sensitivity S_g not estimated: the {k} rests do not span enough gravity "
            "directions (need 6 or more in clearly different poses)"
        )
    else:
        msg = "g-sensitivity S_g not estimated (turned off)"
    b = (w[:, None] * y).sum(axis=0) / w.sum()
    res = y - b
    s2 = np.sum(w[:, None] * res**2, axis=0) / max(k - 1, 1)
    cov_b = np.diag(s2 / w.sum())
    joint[:3, :3] = cov_b
    return b, cov_b, None, None, res, msg, joint


def fit_gyroscope(
    t: FloatArray,
    gyro: FloatArray,
    accel_fit: AccelFieldFit,
    accel_raw: FloatArray,
    statics: StaticIntervals,
    accel_rests: RestSummary,
    *,
    gyro_unit: str | None = None,
    g_sensitivity: bool = True,
    latitude: float | None = None,
    source: str = "",
    input_sha256: str = "",
) -> GyroFieldFit:
    """Gyroscope bias, g-sensitivity and scale/misalignment from rests and rotations.

    Parameters
    ----------
    t
        (n,) seconds.
    gyro
        (n, 3) raw gyroscope.
    accel_fit, accel_raw, statics, accel_rests
        The accelerometer fit, the raw accelerometer (n, 3), the rests and their
        accelerometer summary.
    gyro_unit
        Unit of the raw gyroscope (``"rad/s"``, ``"deg/s"``, ``"mrad/s"``); None
        finds the scale from the rotations and names the unit.
    g_sensitivity
        Estimate S_g when the rests determine it (default True).
    latitude
        Degrees; when given, the vertical Earth rate ``Omega sin(lat)`` along the
        measured gravity direction is removed from the rest means (the horizontal
        part needs the unknown heading and is left in the rest scatter).
    """
    cal_a = accel_fit.calibration
    a_cal = accel_fit.specific_force(accel_raw)
    a_means = np.asarray(
        np.linalg.solve(cal_a.M, (accel_rests.means - cal_a.b).T).T, dtype=np.float64
    )
    u_rest = a_means / np.linalg.norm(a_means, axis=1, keepdims=True)
    g_rests = rest_summary(gyro, statics)
    if gyro_unit is not None and gyro_unit not in GYRO_UNITS:
        raise ValueError(
            f"gyro_unit must be one of {sorted(GYRO_UNITS)} or None; got {gyro_unit!r}"
        )
    scale0 = GYRO_UNITS[gyro_unit] if gyro_unit is not None else None

    # Motions between consecutive rest groups, unless a gap or saturation lies inside.
    gspans = statics.group_spans()
    spans_all = np.column_stack([gspans[:-1, 1] - 1, gspans[1:, 0]]).astype(np.int64)
    ok = np.array([not statics.excluded[s : e + 1].any() for s, e in spans_all], dtype=bool)
    dropped = tuple(
        (int(s), int(e)) for (s, e), good in zip(spans_all, ok, strict=True) if not good
    )
    spans = spans_all[ok]
    u_from, u_to = u_rest[:-1][ok], u_rest[1:][ok]
    if spans.shape[0] < 5:
        raise FieldCalibrationError(
            f"found {spans.shape[0]} usable motions between rests; the 9 gyroscope parameters "
            "need at least 5, 15 or more recommended (turn about every axis between rests)"
        )

    # The vertical Earth rate Omega sin(lat) along "up" is (Omega sin(lat) / g) a in body axes
    # (at rest, and during a motion up to the hand's linear acceleration): it is removed with
    # the nominal M_g wherever a latitude is given; the horizontal part needs the heading.
    e_gain = (
        0.0 if latitude is None else EARTH_RATE * math.sin(math.radians(latitude)) / accel_fit.g
    )

    def rest_fit(m_g: FloatArray) -> tuple[Any, ...]:
        ev = None if latitude is None else (m_g @ (a_means * e_gain).T).T
        return _gyro_rest_fit(g_rests.means, g_rests.counts, a_means, ev, g_sensitivity)

    # Noise of one residual component: the two gravity directions and the integrated rate noise.
    acov = np.linalg.solve(cal_a.M, np.linalg.solve(cal_a.M, accel_rests.sample_cov).T)
    tang = (np.trace(acov) - np.einsum("ki,ij,kj->k", u_rest, acov, u_rest)) / 2.0
    var_u = tang / accel_rests.counts / accel_fit.g**2
    dts = np.diff(t)

    def fit_with(m_g0: FloatArray) -> tuple[Any, ...]:
        b, cov_b, s_mat, cov_s, rres, msg, joint = rest_fit(m_g0)
        y = gyro - b
        if s_mat is not None:
            y = y - a_cal @ s_mat.T
        if e_gain:
            y = y - (m_g0 @ (a_cal * e_gain).T).T
        t0 = np.linalg.inv(m_g0)
        w_cov = t0 @ g_rests.sample_cov @ t0.T
        w_var = float(np.trace(w_cov)) / 3.0
        b_var = float(np.trace(t0 @ cov_b @ t0.T)) / 3.0
        dur = t[spans[:, 1]] - t[spans[:, 0]]
        dt2 = np.array([np.sum(dts[s:e] ** 2) for s, e in spans])
        # The bias term is a floor for the chi-square test only; its common effect on all
        # motions is propagated into the covariance below.
        sig = np.sqrt(var_u[:-1][ok] + var_u[1:][ok] + w_var * dt2 + b_var * dur**2)
        return b, cov_b, s_mat, cov_s, rres, msg, y, sig, joint

    def scale_search() -> float:
        # The best isotropic scale from a coarse log search on the first rotations.
        y = fit_with(np.eye(3))[6]
        grid = np.logspace(-7, 1, 81)
        few = slice(0, min(10, spans.shape[0]))
        unit_sigma = np.full(spans[few].shape[0], 1e-2)
        costs = [
            _core.field_gyro_cost(
                t, y, spans[few], u_from[few], u_to[few], unit_sigma, (np.eye(3) * s).ravel()
            )
            for s in grid
        ]
        return float(grid[int(np.argmin(costs))])

    unit_mismatch = ""
    if scale0 is None:
        scale0 = scale_search()
    b, cov_b, s_mat, cov_s, rres, msg, y, sig, joint = fit_with(np.eye(3) / scale0)
    theta, tcov, mres, rots, bases, jac, chi2, _ = _core.field_fit_gyroscope(
        t, y, spans, u_from, u_to, sig, (np.eye(3) * scale0).ravel(), 200
    )
    # One bad motion (a bump, an unflagged clipped peak) must not drag the others: motions
    # far outside the robust spread of the rest are dropped and the fit repeated once.
    norm2 = np.sum((mres / sig[:, None]) ** 2, axis=1)
    robust = max(float(np.median(norm2)) / 1.386, 1e-300)  # median of chi-square(2) is 1.386
    outlier = norm2 / robust > 18.4  # chi-square(2) at 1e-4
    if outlier.any() and (~outlier).sum() >= 5 and outlier.sum() <= 0.2 * len(outlier):
        dropped = dropped + tuple((int(a), int(b)) for a, b in spans[outlier])
        where = np.flatnonzero(ok)[outlier]
        ok[where] = False
        spans, u_from, u_to = spans[~outlier], u_from[~outlier], u_to[~outlier]
        b, cov_b, s_mat, cov_s, rres, msg, y, sig, joint = fit_with(np.eye(3) / scale0)
        theta, tcov, mres, rots, bases, jac, chi2, _ = _core.field_fit_gyroscope(
            t, y, spans, u_from, u_to, sig, theta, 200
        )
    if gyro_unit is not None and chi2 > 100.0 * (2 * spans.shape[0]):
        # The given unit does not fit the rotations at all: start again from the data.
        found = scale_search()
        b, cov_b, s_mat, cov_s, rres, msg, y, sig, joint = fit_with(np.eye(3) / found)
        theta, tcov, mres, rots, bases, jac, chi2, _ = _core.field_fit_gyroscope(
            t, y, spans, u_from, u_to, sig, (np.eye(3) * found).ravel(), 200
        )
        unit_mismatch = (
            f"; it does not fit the rotations (scale search found {found:.4g} rad/s per raw unit)"
        )
    m_g = np.asarray(np.linalg.inv(theta.reshape(3, 3)), dtype=np.float64)
    if latitude is not None:
        # Earth rate removal used the nominal M_g; redo the rests and the rotations once.
        b, cov_b, s_mat, cov_s, rres, msg, y, sig, joint = fit_with(m_g)
        theta, tcov, mres, rots, bases, jac, chi2, _ = _core.field_fit_gyroscope(
            t, y, spans, u_from, u_to, sig, theta, 200
        )
        m_g = np.asarray(np.linalg.inv(theta.reshape(3, 3)), dtype=np.float64)
    k = spans.shape[0]
    dof = 2 * k - 9
    scale = _covariance_scale(chi2, dof)
    scale_applied = False
    if tcov is None:
        tcov = np.full((9, 9), np.nan)
    else:
        # The gravity directions come from the accelerometer fit, whose errors also tilt the
        # body frame itself: propagate its covariance, d theta_T = -(J^T J)^-1 J^T dr/d theta_a.
        d_res = _direction_jacobian(cal_a.M, a_means, ok, rots, bases, sig)
        gain = -tcov @ jac.T @ d_res
        j_rest = _core.field_gyro_rest_jacobian(t, y, a_cal, spans, u_from, u_to, sig, theta)
        gain_rest = -tcov @ jac.T @ j_rest
        # Consecutive motions share a rest's gravity direction, so their residuals are
        # correlated: the sandwich (J^T J)^-1 J^T C J (J^T J)^-1 with that C is the
        # covariance of this estimator.
        c = _residual_correlation(u_rest, var_u, ok, rots, bases, sig)
        sandwich = tcov @ (jac.T @ c @ jac) @ tcov
        tcov = (
            sandwich * scale
            + gain @ accel_fit.fisher_covariance @ gain.T * accel_fit.covariance_scale
            + gain_rest @ joint @ gain_rest.T
        )
        scale_applied = True
    # M = T^-1: dM = -M dT M, i.e. d vec(M) = -(M kron M^T) d vec(T) (row-major vec).
    jm = -np.kron(m_g, m_g.T)
    mcov = jm @ (tcov if scale_applied else tcov * scale) @ jm.T
    cov12 = np.zeros((12, 12))
    for i in range(3):
        for j in range(3):
            cov12[4 * i : 4 * i + 3, 4 * j : 4 * j + 3] = mcov[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
            cov12[4 * i + 3, 4 * j + 3] = cov_b[i, j]
    w_cal = (theta.reshape(3, 3) @ y.T).T
    turned = np.zeros(3)
    for s, e in spans:
        turned += np.abs(np.sum(w_cal[s:e] * dts[s:e, None], axis=0))
    angles = np.arccos(np.clip(np.sum(u_from * u_to, axis=1), -1.0, 1.0))
    unit, umsg = gyro_unit_message(
        float(np.mean(np.diag(theta.reshape(3, 3)))), gyro_unit, note=unit_mismatch
    )
    s_obj = (
        None
        if s_mat is None
        else GSensitivity(S=s_mat, covariance=cov_s, input_unit="m/s^2", output_unit=unit)
    )
    cal = Calibration(
        M=m_g,
        b=b,
        covariance=cov12,
        residuals=rres,
        sigma=np.sqrt(np.diag(g_rests.sample_cov)),
        dof=dof,
        condition_number=float(np.linalg.cond(jac)) if np.all(np.isfinite(jac)) else math.inf,
        kind="gyroscope",
        input_unit="rad/s",
        output_unit=unit,
        frame=FIELD_FRAME,
        method="field",
        provenance=Provenance(
            input_sha256=input_sha256,
            source=source,
            method_info={
                "model": "raw_g = M_g w + S_g a + b_g",
                "estimator": (
                    "b_g and S_g: weighted least squares on the rest means; M_g: gravity "
                    "directions across the rotations between rests (exact SO(3) integration, "
                    "Levenberg-Marquardt), Fisher covariance"
                ),
                "motions": int(k),
                "chi2": float(chi2),
                "covariance_scale": float(scale),
                "earth_rate_removed": latitude is not None,
                "g_sensitivity": msg,
            },
        ),
    )
    return GyroFieldFit(
        calibration=cal,
        g_sensitivity=s_obj,
        g_sensitivity_message=msg,
        spans=spans,
        motion_residuals=mres,
        motion_angles=angles,
        rest_residuals=rres,
        turned=turned,
        raw_unit=unit,
        unit_message=umsg,
        covariance_scale=scale,
        chi2=float(chi2),
        dropped_motions=dropped,
    )


def _residual_correlation(
    u_rest: FloatArray,
    var_u: FloatArray,
    used: Any,
    rots: FloatArray,
    bases: FloatArray,
    sig: FloatArray,
) -> FloatArray:
    """(2K, 2K) covariance of the whitened motion residuals with the shared rests.

    Motion k ends and motion k + 1 starts at the same rest when both are used and
    adjacent: the noise of that rest's direction (tangential covariance
    ``var_u (I - u u^T)``) enters the first with a minus sign and the second
    through ``R_{k+1}^T``.
    """
    idx = np.flatnonzero(used)
    k = len(idx)
    c = np.eye(2 * k)
    for row in range(k - 1):
        if idx[row + 1] != idx[row] + 1:
            continue
        j = idx[row] + 1  # the shared rest
        u = u_rest[j]
        cov_u = var_u[j] * (np.eye(3) - np.outer(u, u))
        block = bases[row] @ (-cov_u) @ rots[row + 1] @ bases[row + 1].T / (sig[row] * sig[row + 1])
        c[2 * row : 2 * row + 2, 2 * row + 2 : 2 * row + 4] = block
        c[2 * row + 2 : 2 * row + 4, 2 * row : 2 * row + 2] = block.T
    return c


def _direction_jacobian(
    m_a: FloatArray,
    a_means: FloatArray,
    used: Any,
    rots: FloatArray,
    bases: FloatArray,
    sig: FloatArray,
) -> FloatArray:
    """d(whitened motion residuals)/d(accelerometer parameters), (2K, 9).

    ``u = a/|a|`` with ``a = M^-1 (r - b)``: ``du = -(I - u u^T)/|a| M^-1 (dM a + db)``.
    """
    minv = np.linalg.inv(m_a)
    du = np.zeros((a_means.shape[0], 3, 9))
    for k, a in enumerate(a_means):
        n = np.linalg.norm(a)
        u = a / n
        p = -(np.eye(3) - np.outer(u, u)) / n @ minv
        for c, (i, j) in enumerate(((0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2))):
            du[k, :, c] = p[:, i] * a[j]
        du[k, :, 6:9] = p
    idx = np.flatnonzero(used)
    out = np.zeros((2 * len(idx), 9))
    for row, kk in enumerate(idx):
        d = np.swapaxes(rots[row], 0, 1) @ du[kk] - du[kk + 1]
        out[2 * row : 2 * row + 2] = bases[row] @ d / sig[row]
    return out


@dataclass(frozen=True, eq=False)
class FieldCalibration:
    """Accelerometer and gyroscope calibrated from a hand-held session.

    Attributes
    ----------
    accelerometer
        :class:`AccelFieldFit`.
    gyroscope
        :class:`GyroFieldFit`, or None when no gyroscope was given.
    statics
        The rests found.
    diagnostics
        What the data says and what to do, see :mod:`imukit.calibrate.diagnostics`.
    """

    accelerometer: AccelFieldFit
    gyroscope: GyroFieldFit | None
    statics: StaticIntervals
    diagnostics: tuple[Any, ...] = field(default=())

    def to_file(self) -> Any:
        """The :class:`imukit.ImuCalibration` to save (both kinds, S_g, the frame note)."""
        from imukit.calibration_file import UNKNOWN_ORIENTATION_NOTE, ImuCalibration

        return ImuCalibration(
            accelerometer=self.accelerometer.calibration,
            gyroscope=None if self.gyroscope is None else self.gyroscope.calibration,
            gyro_g_sensitivity=None if self.gyroscope is None else self.gyroscope.g_sensitivity,
            body_frame={
                "convention": FIELD_FRAME,
                "note": UNKNOWN_ORIENTATION_NOTE,
                "gyroscope": "expressed in the accelerometer's body frame",
            },
            # what the run said about the data travels with the result (the report shows it)
            extra={
                "diagnostics": [
                    {"level": d.level, "code": d.code, "message": d.message}
                    for d in self.diagnostics
                ]
            }
            if self.diagnostics
            else {},
        )


def local_gravity(
    g: float | None = None, latitude: float | None = None, height: float = 0.0
) -> float:
    """Gravity norm, m/s^2: ``g``, else WGS-84 normal gravity at the site, else standard."""
    if g is not None:
        if not (math.isfinite(g) and 9.7 < g < 9.9):
            raise ValueError(f"g must be the local gravity in m/s^2 (about 9.78-9.83); got {g}")
        return float(g)
    if latitude is not None:
        return normal_gravity(latitude, height)
    return STANDARD_GRAVITY


def calibrate_field(
    t: Any,
    accel: Any,
    gyro: Any = None,
    *,
    g: float | None = None,
    latitude: float | None = None,
    height: float = 0.0,
    gyro_unit: str | None = None,
    g_sensitivity: bool = True,
    earth_rate: bool = True,
    require_initial_rest: bool = True,
    statics: StaticIntervals | None = None,
    static_options: dict[str, Any] | None = None,
    source: str = "",
) -> FieldCalibration:
    """Calibrate accelerometer and gyroscope from a hand-held session.

    Parameters
    ----------
    t
        (n,) seconds (float) or nanoseconds (int64), strictly increasing.
    accel
        (n, 3) raw accelerometer in any unit (counts, g, m/s^2: inferred and reported).
    gyro
        (n, 3) raw gyroscope, or None for the accelerometer only.
    g
        Local gravity, m/s^2. Default: normal gravity at ``latitude``/``height``, or
        standard gravity when neither is given.
    latitude, height
        Site, degrees and metres.
    gyro_unit
        ``"rad/s"``, ``"deg/s"``, ``"mrad/s"`` or None (found from the rotations).
    g_sensitivity
        Estimate the gyro g-sensitivity S_g when the rests determine it.
    earth_rate
        Remove the vertical Earth rate from the gyro rest means (needs ``latitude``).
    require_initial_rest
        Refuse a recording that does not start at rest (the noise level and the
        detection threshold come from the initial rest).
    statics
        Rests already found (default: :func:`imukit.static_intervals` with
        ``static_options``).

    Returns
    -------
    FieldCalibration

    Raises
    ------
    FieldCalibrationError
        When the data cannot support the calibration (too few rests or motions,
        no initial rest, a recording that never moves); the message says what to do.
    ValueError
        Malformed input (shapes, timestamps, NaN).
    """
    from imukit.calibrate.diagnostics import diagnose

    a = as_rows("accel", accel, 3)
    w = None if gyro is None else as_rows("gyro", gyro, 3)
    if statics is not None and not isinstance(statics, StaticIntervals):
        raise TypeError(
            "statics must be the StaticIntervals of imukit.statics.static_intervals "
            f"(or None to detect them); got {type(statics).__name__}"
        )
    st = statics or static_intervals(t, a, w, **(static_options or {}))
    from imukit.statics import check_time

    tf = check_time(t)
    if st.count == 0:
        raise FieldCalibrationError("no rest found: the IMU never stood still for the minimum rest")
    never_moves = st.count == 1 and st.intervals[-1, 1] - st.intervals[0, 0] > 0.9 * tf.size
    if never_moves:
        raise FieldCalibrationError(
            "the recording never moves: it is one long rest; turn the IMU into 9 or more "
            "(15+ recommended) different poses, resting a few seconds in each"
        )
    if require_initial_rest and st.initial_rest is None:
        raise FieldCalibrationError(
            "no initial rest: the recording must start with the IMU still for at least the "
            "initial-rest time (the noise level and detection threshold come from it); record "
            "again starting at rest, or allow it (require_initial_rest=False / --no-initial-rest)"
        )
    gnorm = local_gravity(g, latitude, height)
    sha = sha256_of_arrays(tf, a) if w is None else sha256_of_arrays(tf, a, w)
    arests = rest_summary(a, st)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        afit = fit_accelerometer(arests, g=gnorm, source=source, input_sha256=sha)
    gfit = None
    if w is not None:
        try:
            gfit = fit_gyroscope(
                tf,
                w,
                afit,
                a,
                st,
                arests,
                gyro_unit=gyro_unit,
                g_sensitivity=g_sensitivity,
                latitude=latitude if earth_rate else None,
                source=source,
                input_sha256=sha,
            )
        except UnobservableError as exc:  # pragma: no cover - the rest fit handles rank itself
            raise FieldCalibrationError(str(exc)) from exc
    result = FieldCalibration(afit, gfit, st)
    diagnostics = tuple(diagnose(result))
    _refuse_unsupported(result, diagnostics)
    return FieldCalibration(afit, gfit, st, diagnostics)


def distinct_poses(u: FloatArray, angle_deg: float = 10.0) -> int:
    """Number of clearly different gravity directions among unit vectors (K, 3)."""
    centres: list[FloatArray] = []
    cos = math.cos(math.radians(angle_deg))
    for v in u:
        if all(float(v @ c) < cos for c in centres):
            centres.append(v)
    return len(centres)


MAX_RELATIVE_STD = 0.05
"""A scale factor known worse than this (1 sigma) is no calibration: refuse it."""


def _refuse_unsupported(result: FieldCalibration, diagnostics: tuple[Any, ...]) -> None:
    """Raise FieldCalibrationError when the fit exists but the data do not support it."""
    acc = result.accelerometer
    why = []
    poses = distinct_poses(acc.directions)
    if poses < 9:
        why.append(
            f"found {len(acc.directions)} rests but only {poses} clearly different poses; the 9 "
            "accelerometer parameters need at least 9 different poses, 15 or more recommended"
        )
    cal = acc.calibration
    if (
        not np.all(np.isfinite(cal.std_M))
        or np.max(np.diag(cal.std_M) / np.abs(np.diag(cal.M))) > MAX_RELATIVE_STD
    ):
        why.append("the accelerometer scale factors are not determined by these rests")
    gy = result.gyroscope
    if gy is not None:
        gcal = gy.calibration
        rel = np.diag(gcal.std_M) / np.abs(np.diag(gcal.M))
        if not np.all(np.isfinite(rel)) or np.max(rel) > MAX_RELATIVE_STD:
            why.append("the gyroscope scale factors are not determined by these motions")
        if gy.covariance_scale > 100.0:
            why.append(
                f"the motions disagree with the gyro model {math.sqrt(gy.covariance_scale):.0f}x "
                "beyond the noise (wrong time stamps or units, rests not at rest, or a 360 deg "
                "turn between rests, which gravity cannot see)"
            )
    if why:
        details = "; ".join(str(d) for d in diagnostics if getattr(d, "level", "") == "warning")
        raise FieldCalibrationError("; ".join(why) + (f" [{details}]" if details else ""))
