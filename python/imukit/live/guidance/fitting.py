"""The plan's fit on what was recorded so far: imukit's own calibrations, run again.

``field``: :func:`imukit.calibrate.calibrate_field`; where it refuses the data but
the rests are enough for the accelerometer fit, the fits it is made of
(:func:`~imukit.calibrate.field.fit_accelerometer`,
:func:`~imukit.calibrate.field.fit_gyroscope`) give their Fisher (information
matrix) std as the prediction. ``six-position``: the rests on the six faces, each
with its known gravity, through :func:`imukit.calibrate.least_squares`. ``allan``:
the Allan deviation at the chosen tau over the longest rest
(:func:`imukit.noise.allan`), its std from its equivalent degrees of freedom.
``thermal``: :func:`imukit.thermal.fit.thermal` on the rests, the bias change across
the temperature span covered and its std.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.calibrate.field import (
    FieldCalibrationError,
    calibrate_field,
    fit_accelerometer,
    fit_gyroscope,
    rest_summary,
)
from imukit.earth import local_gravity
from imukit.live.guidance.coverage import FACE_AXES, face_of
from imukit.live.guidance.targets import plan_layout
from imukit.statics import StaticIntervals, static_intervals
from imukit.units.registry import ZERO_CELSIUS


@dataclass(frozen=True, eq=False)
class FitOutcome:
    """Estimates and std of a plan's parameters (in :func:`plan_layout` order).

    ``source``: ``"fit"`` (the calibration itself), ``"prediction"`` (information
    matrix of a partial fit), ``"none"`` (not determined yet: std inf).
    ``at`` is the time of the last sample fitted, s; ``message`` what stops a fit.
    """

    values: FloatArray
    stds: FloatArray
    source: str
    at: float
    message: str = ""
    result: Any = field(default=None, repr=False)


def _none(plan: str, at: float, message: str) -> FitOutcome:
    n = len(plan_layout(plan))
    return FitOutcome(np.full(n, np.nan), np.full(n, np.inf), "none", at, message)


def _lower(m: FloatArray) -> FloatArray:
    return np.array([m[i, j] for i in range(3) for j in range(i + 1)])


def _field_vectors(acc: Any, gyr: Any) -> tuple[FloatArray, FloatArray]:
    a = acc.calibration
    vals = [_lower(a.M), a.b]
    stds = [_lower(a.std_M), a.std_b]
    if gyr is None:
        vals += [np.full(21, np.nan)]
        stds += [np.full(21, np.inf)]
    else:
        gc = gyr.calibration
        vals += [gc.M.ravel(), gc.b]
        stds += [gc.std_M.ravel(), gc.std_b]
        gs = gyr.g_sensitivity
        if gs is None or gs.std is None:
            vals.append(np.full(9, np.nan))
            stds.append(np.full(9, np.inf))
        else:
            vals.append(gs.S.ravel())
            stds.append(gs.std.ravel())
    v, s = np.concatenate(vals), np.concatenate(stds)
    return v, np.where(np.isfinite(s), s, np.inf)


def fit_field(
    t: FloatArray,
    a: FloatArray,
    g: FloatArray,
    *,
    latitude: float | None = None,
    statics: StaticIntervals | None = None,
    noise: Any = None,
) -> FitOutcome:
    """The field plan's parameters from t (n,) s, a (n, 3) m/s^2, g (n, 3) rad/s
    (``statics``: their rests when already found, as :func:`imukit.static_intervals`;
    ``noise``: a noise file, as :func:`imukit.calibrate.calibrate_field` takes it).
    """
    at = float(t[-1])
    try:
        res = calibrate_field(
            t,
            a,
            g,
            gyro_unit="rad/s",
            latitude=latitude,
            earth_rate=latitude is not None,
            statics=statics,
            noise=noise,
        )
    except FieldCalibrationError as exc:
        return _field_prediction(t, a, g, latitude, str(exc), statics)
    except ValueError as exc:
        return _none("field", at, str(exc))
    v, s = _field_vectors(res.accelerometer_fit, res.gyroscope_fit)
    return FitOutcome(v, s, "fit", at, result=res)


def _field_prediction(
    t: FloatArray,
    a: FloatArray,
    g: FloatArray,
    latitude: float | None,
    why: str,
    statics: StaticIntervals | None = None,
) -> FitOutcome:
    at = float(t[-1])
    try:
        st = statics if statics is not None else static_intervals(t, a, g)
        if st.count < 9:
            return _none("field", at, why)
        arests = rest_summary(a, st)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            afit = fit_accelerometer(arests, g=local_gravity(None, latitude=latitude))
            try:
                gfit = fit_gyroscope(
                    t, g, afit, a, st, arests, gyro_unit="rad/s", latitude=latitude
                )
            except (FieldCalibrationError, ValueError):
                gfit = None
    except (FieldCalibrationError, ValueError, np.linalg.LinAlgError):
        return _none("field", at, why)
    v, s = _field_vectors(afit, gfit)
    return FitOutcome(v, s, "prediction", at, why)


def fit_six_position(
    t: FloatArray, a: FloatArray, st: StaticIntervals, *, tolerance_deg: float, g: float
) -> FitOutcome:
    """M (3, 3) and b of the accelerometer from rests on the six faces (known gravity)."""
    from imukit.calibrate.least_squares import least_squares

    at = float(t[-1])
    if st.count == 0:
        return _none("six-position", at, "no rest yet")
    rs = rest_summary(a, st)
    u = rs.means / np.linalg.norm(rs.means, axis=1, keepdims=True)
    face = face_of(u, tolerance_deg)
    on = face >= 0
    if len(set(face[on].tolist())) < 6:
        return _none("six-position", at, "needs a rest on each of the six faces")
    sigma = np.sqrt(np.diag(rs.sample_cov))
    try:
        cal = least_squares(
            g * FACE_AXES[face[on]],
            rs.means[on],
            sigma=sigma,
            weights=rs.counts[on].astype(np.float64),
            input_unit="m/s^2",
            output_unit="m/s^2",
        )
    except ValueError as exc:
        return _none("six-position", at, str(exc))
    return FitOutcome(
        np.concatenate([cal.M.ravel(), cal.b]),
        np.concatenate([cal.std_M.ravel(), cal.std_b]),
        "fit",
        at,
        result=cal,
    )


def fit_allan(
    t: FloatArray, a: FloatArray, g: FloatArray, st: StaticIntervals, *, tau_s: float
) -> FitOutcome:
    """Allan deviation at ``tau_s`` of each axis over the longest rest, and its std.

    :func:`imukit.noise.allan` (overlapping) of t (n,) s, a (n, 3) m/s^2 and g (n, 3) rad/s over
    the samples of the longest rest interval; the std of each deviation is
    ``adev / sqrt(2 edf)``, the equivalent degrees of freedom :func:`imukit.noise.allan`
    gives for the noise type that dominates there (:mod:`imukit.noise.edf`).
    """
    from imukit.noise import allan
    from imukit.noise.allan import max_factor

    at = float(t[-1])
    if st.count == 0:
        return _none("allan", at, "no rest yet")
    iv = st.intervals
    k = int(np.argmax(iv[:, 1] - iv[:, 0]))
    s, e = int(iv[k, 0]), int(iv[k, 1])
    rate = 1.0 / st.sample_interval
    m_tau = max(round(tau_s * rate), 1)
    if m_tau > max_factor(e - s, "overlapping"):
        return _none(
            "allan",
            at,
            f"the longest rest, {(e - s) / rate:.0f} s, is too short for the Allan deviation "
            f"at tau = {tau_s:g} s (it needs {2 * tau_s:g} s at the least)",
        )
    # the octaves around tau too: the noise type that dominates at tau (and so its edf)
    # comes from the slope of the whole curve
    octaves = 2.0 ** np.arange(int(math.log2(max_factor(e - s, "overlapping"))) + 1)
    taus = np.union1d(octaves, [m_tau]) / rate
    vals, stds = [], []
    for x in (a, g):
        try:
            res = allan(x[s:e], rate, taus=taus)
        except ValueError as exc:  # a constant axis (a sensor not recording): no deviation
            return _none("allan", at, str(exc))
        k_tau = int(np.argmin(np.abs(res.m - m_tau)))
        vals.append(res.adev[k_tau])
        stds.append(res.adev[k_tau] / np.sqrt(2.0 * res.edf[k_tau]))
    return FitOutcome(np.concatenate(vals), np.concatenate(stds), "fit", at)


THERMAL_ORDER = 3
"""Degree of the live thermal plan's bias polynomial: ``imukit calibrate thermal``'s default,
the calibration ``imukit record --plan thermal --calibrate`` then writes."""


def fit_thermal(
    t: FloatArray, a: FloatArray, g: FloatArray, temp: FloatArray, st: StaticIntervals
) -> FitOutcome:
    """The bias change of each axis across the temperature span covered, and its std.

    :func:`imukit.thermal.fit.thermal` (the fit of ``imukit calibrate thermal``, a bias
    polynomial of degree :data:`THERMAL_ORDER`) on the samples of the rests: t (n,) s,
    a (n, 3) m/s^2, g (n, 3) rad/s, temp (n,) K. Each parameter is the fitted
    ``b(T_high) - b(T_low)`` over the span the rests covered, its std that of the
    model's coefficients through ``(T_high - T_0)^k - (T_low - T_0)^k``.
    """
    from imukit.thermal.fit import thermal

    at = float(t[-1])
    if st.count == 0 or not np.all(np.isfinite(temp)):
        return _none("thermal", at, "needs rests with a temperature column")
    rest = np.concatenate(st.group_samples())
    celsius = temp[rest] - ZERO_CELSIUS
    vals, stds = [], []
    for x, kind in ((a, "accelerometer"), (g, "gyroscope")):
        try:
            model = thermal(t[rest], celsius, x[rest], kind=kind, order=THERMAL_ORDER).model
        except ValueError as exc:
            return _none("thermal", at, f"{kind}: {exc}")
        p1, n = model.bias.shape
        powers = np.arange(1, p1)
        jac = (model.high - model.reference) ** powers - (model.low - model.reference) ** powers
        vals.append(jac @ model.bias[1:])
        cov = model.covariance
        if cov is None:
            stds.append(np.full(n, np.inf))
            continue
        std = []
        for axis in range(n):
            idx = powers * n + axis  # the covariance's bias block is (power, axis) row-major
            std.append(math.sqrt(max(float(jac @ cov[np.ix_(idx, idx)] @ jac), 0.0)))
        stds.append(np.array(std))
    return FitOutcome(np.concatenate(vals), np.concatenate(stds), "fit", at)
