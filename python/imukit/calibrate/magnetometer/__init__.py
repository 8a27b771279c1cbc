"""The magnetometer: hard and soft iron, disturbance, coverage, alignment to the IMU.

Model, raw from true: ``z_out = M z_in + b`` (``b`` the hard iron, ``M`` the soft iron
with scale and misalignment; ``docs/model.md`` section 9). :func:`magnetometer` fits it
from samples taken through many orientations: the core's ellipsoid fit to start, then
the maximum-likelihood fit of the norm residuals with the covariance of every
parameter, disturbed samples flagged and left out (:func:`imukit._core.magnetometer_fit`);
a session of turns about one axis only gets the reduced level-turn fit
(:func:`imukit._core.magnetometer_level_turns`) and says what it does not determine.
With a calibrated IMU on the same clock the rotation to the IMU frame is estimated
from the rests (:mod:`~imukit.calibrate.magnetometer.alignment`).

- :mod:`~imukit.calibrate.magnetometer.earth_field`: the World Magnetic Model;
- :mod:`~imukit.calibrate.magnetometer.result`: :class:`MagnetometerCalibration`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from imukit._arrays import FloatArray, as_rows
from imukit._core import magnetometer_fit, magnetometer_level_turns, magnetometer_scatter
from imukit.calibrate.magnetometer.alignment import ImuRests, align
from imukit.calibrate.magnetometer.earth_field import (
    EarthField,
    given_norm,
    world_magnetic_model,
)
from imukit.calibrate.magnetometer.result import (
    PARAMETER_NAMES,
    LevelTurns,
    MagnetometerAlignment,
    MagnetometerCalibration,
)
from imukit.errors import BadInputError, DataError
from imukit.io.magnetometer import check_raw_norm
from imukit.units import COUNTS, require_unit

PLANAR_RATIO = 0.1
"""Below this ratio of the samples' smallest to largest spread the session is taken as
turns about one axis only (a car, a boat): the full fit is not determined."""

TURNED_SPREAD = 0.05
"""The samples' largest spread, as a fraction of their norm, below which the sensor was
not turned (a rest sees one direction: nothing to fit)."""

LACK_OF_FIT = 5.0
"""Norm scatter beyond this many times the sensor's sample-to-sample noise: the field was
disturbed throughout (or the sensor does not follow the model), refused."""

MOSTLY_DISTURBED = 0.5
"""Above this fraction of disturbed samples the session is refused."""

LOW_COVERAGE = 0.3
"""Coverage of the sphere below which the result says the fit leans on the model."""


class MagnetometerError(DataError):
    """The data cannot support the magnetometer calibration asked for (exit code 1)."""


def noise_floor(z: FloatArray) -> float:
    """The sensor's white-noise std per axis from second differences of consecutive
    samples, ``sqrt(mean(d2^2) / 6)`` (motion contributes its curvature, small at
    magnetometer rates), raw units; NaN with fewer than 3 finite samples in a row.
    """
    d2 = z[2:] - 2.0 * z[1:-1] + z[:-2]
    d2 = d2[np.all(np.isfinite(d2), axis=1)]
    if d2.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean(d2**2) / 6.0))


def _spans(
    flagged: np.ndarray[Any, np.dtype[np.bool_]], t: FloatArray | None
) -> tuple[tuple[float, float], ...]:
    """Runs of flagged samples as ``(t_start, t_end)`` (sample indices without time)."""
    f = np.concatenate([[False], flagged, [False]]).astype(np.int8)
    d = np.diff(f)
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    x = np.arange(len(flagged), dtype=float) if t is None else t
    return tuple((float(x[a]), float(x[b])) for a, b in zip(starts, ends, strict=True))


MIN_FINITE_SAMPLES = 2 * len(PARAMETER_NAMES)
"""Finite samples a fit needs at the least: two per parameter of the model (the
residuals must also carry the noise estimate); fewer is refused, not fitted."""


def nonfinite_note(mag: Any) -> str | None:
    """The note saying how many samples are left out as not finite (None: all finite).

    Parameters
    ----------
    mag
        (n, 3) samples, any unit.

    Raises
    ------
    MagnetometerError
        Fewer than :data:`MIN_FINITE_SAMPLES` finite samples are left.
    """
    z = np.asarray(mag, dtype=np.float64).reshape(-1, 3)
    dropped = int(z.shape[0] - np.count_nonzero(np.all(np.isfinite(z), axis=1)))
    if not dropped:
        return None
    left = z.shape[0] - dropped
    if left < MIN_FINITE_SAMPLES:
        raise MagnetometerError(
            f"{dropped} of {z.shape[0]} magnetometer samples are not finite (NaN or inf): "
            f"{left} left, the fit needs at least {MIN_FINITE_SAMPLES}; check the "
            "recording's magnetometer columns"
        )
    return f"{dropped} of {z.shape[0]} magnetometer samples left out: not finite (NaN or inf)"


def magnetometer(
    mag: Any,
    *,
    unit: str = "uT",
    t: Any = None,
    field_norm: float | None = None,
    earth: EarthField | None = None,
    imu: ImuRests | None = None,
    sigma: float | None = None,
    threshold: float = 5.0,
    window: int = 32,
    planar_ratio: float = PLANAR_RATIO,
) -> MagnetometerCalibration:
    """Calibrate a magnetometer from samples taken through many orientations.

    Parameters
    ----------
    mag
        (n, 3) raw samples in ``unit``.
    unit
        ``T``, ``mT``, ``uT``, ``nT``, ``G``, ``mG`` (converted to tesla) or ``counts``.
    t
        (n,) stamps, s (on the IMU's clock for the alignment); needed with ``imu``.
    field_norm
        The field's magnitude, uT (``--field-norm``); or ``earth`` (the World Magnetic
        Model's, :func:`world_magnetic_model`, which gives the dip too). Without either
        ``M`` is known up to a scale, and the result says so.
    imu
        The calibrated IMU's rests (:class:`ImuRests`): estimates the rotation to the
        IMU frame and the dip.
    sigma
        Noise std per axis in the raw unit (tesla for physical units); default:
        estimated from the residuals.
    threshold, window
        Disturbance flags: samples (and block means of ``window`` samples) beyond
        ``threshold`` noise stds of the norm are left out.
    planar_ratio
        Below this spread ratio the session is turns about one axis (level-turn fit).

    Returns
    -------
    MagnetometerCalibration

    Raises
    ------
    ValueError
        Bad input (shape, unit, stamps).
    MagnetometerError
        The data cannot support the calibration (too few samples, disturbed throughout).
    """
    u = require_unit(unit, "mag", "the magnetometer unit")
    raw = as_rows("mag", mag, 3)
    z = raw if u.scale is None else raw * u.scale
    raw_unit = COUNTS if u.scale is None else "T"
    notes: list[str] = []
    left_out = nonfinite_note(z)
    if left_out is not None:
        notes.append(left_out)
    if u.scale is not None:
        check_raw_norm(z, u.name)
    tt: FloatArray | None = None
    if t is not None:
        tt = np.asarray(t, dtype=np.float64).reshape(-1)
        if tt.shape[0] != z.shape[0]:
            raise BadInputError(f"t has {tt.shape[0]} stamps for {z.shape[0]} samples")
        dt = np.diff(tt[np.isfinite(tt)])
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0))
            raise BadInputError(
                f"the magnetometer stamps do not increase (sample {k + 1}: {tt[k + 1]!r} after "
                f"{tt[k]!r}); sort the stream by time or drop the repeated rows"
            )
    if earth is None and field_norm is not None:
        earth = given_norm(field_norm)
    norm = None if earth is None else earth.norm
    if norm is not None and raw_unit == COUNTS:
        pass  # M in counts per tesla
    try:
        shape = magnetometer_scatter(z)
    except ValueError as e:
        raise MagnetometerError(str(e)) from None
    finite_rows = np.all(np.isfinite(z), axis=1)
    median_norm = float(np.median(np.linalg.norm(z[finite_rows], axis=1)))
    if shape.spread[0] < TURNED_SPREAD * median_norm:
        raise MagnetometerError(
            "the magnetometer was not turned: its samples spread "
            f"{shape.spread[0] / median_norm:.2%} of their norm (a sensor at rest sees one "
            "direction); turn it through many orientations (a figure eight, every face up) "
            "and record again"
        )
    try:
        if shape.planarity < planar_ratio:
            radius = None
            if earth is not None and math.isfinite(earth.inclination):
                radius = earth.horizontal
                notes.append(
                    "level turns: the circle's radius is the horizontal field of the model"
                )
            elif norm is not None:
                notes.append(
                    "level turns with a field norm but no dip: the circle's radius (the field "
                    "across the turn axis) is unknown, M is known up to a scale"
                )
            fit_p = magnetometer_level_turns(z, radius=radius, threshold=threshold, window=window)
            flagged = fit_p.flagged
            res = fit_p.residuals
            cal = MagnetometerCalibration(
                params=fit_p.model.params,
                covariance=fit_p.sphere_covariance,
                raw_unit=raw_unit,
                field_norm=norm if radius is not None else None,
                mode="level-turns",
                sigma=fit_p.sigma,
                coverage=float("nan"),
                planarity=shape.planarity,
                flagged=flagged,
                disturbances=_spans(flagged & np.all(np.isfinite(z), axis=1), tt),
                residual_rms=float(np.sqrt(np.nanmean(res[~flagged] ** 2))),
                chi2=fit_p.chi2,
                dof=fit_p.dof,
                undetermined=tuple(fit_p.undetermined),
                turn_axis=fit_p.normal,
                earth=earth,
                notes=(
                    *notes,
                    f"turns about one axis only (spread ratio {shape.planarity:.3f} < "
                    f"{planar_ratio}): the yaw-only fit; its covariance holds the 5 determined "
                    "directions, null_directions the 4 the data do not determine",
                ),
                null_directions=fit_p.null_directions,
                level_turns=LevelTurns(
                    plane=fit_p.plane,
                    normal=fit_p.normal,
                    origin=fit_p.origin,
                    params=fit_p.params,
                    covariance=fit_p.covariance,
                    radius=fit_p.radius,
                    radius_known=fit_p.radius_known,
                ),
            )
            return cal
        fit = magnetometer_fit(
            z,
            field_norm=norm,
            sigma=sigma,
            threshold=threshold,
            window=window,
        )
    except ValueError as e:
        raise MagnetometerError(str(e)) from None
    if norm is None:
        notes.append(
            "the field's magnitude is unknown: M is known up to a scale (per unit of the norm)"
        )
    flagged = fit.flagged
    finite = fit.finite
    if fit.coverage < LOW_COVERAGE:
        notes.append(
            f"the samples' directions cover {fit.coverage:.0%} of the sphere: the fit leans on "
            "the model where the data are thin; turn through more orientations"
        )
    if flagged[finite].mean() > MOSTLY_DISTURBED:
        raise MagnetometerError(
            f"the field was disturbed over {flagged[finite].mean():.0%} of the session (its "
            "norm left the noise band there): no calibration rests on the rest; record away "
            "from steel, motors and currents"
        )
    if flagged[finite].mean() > 0.2:
        notes.append(
            f"{flagged[finite].mean():.0%} of the samples were disturbed and left out: "
            "record away from steel and motors"
        )
    alignment: MagnetometerAlignment | None = None
    if imu is not None:
        if tt is None:
            raise BadInputError("the alignment to the IMU needs the magnetometer's stamps t")
        field = fit.model.compensate(np.where(np.isfinite(z), z, 0.0))
        model_incl = earth.inclination if earth is not None else float("nan")
        alignment = align(imu, tt, field, ~flagged, model_incl)
    res = fit.residuals
    return MagnetometerCalibration(
        params=fit.params,
        covariance=fit.covariance,
        raw_unit=raw_unit,
        field_norm=norm,
        mode="full",
        sigma=fit.sigma,
        coverage=fit.coverage,
        planarity=shape.planarity,
        flagged=flagged,
        disturbances=_spans(flagged & finite, tt),
        residual_rms=float(np.sqrt(np.mean(res[~flagged] ** 2))),
        chi2=fit.chi2,
        dof=fit.dof,
        alignment=alignment,
        earth=earth,
        notes=tuple(notes),
    )


__all__ = [
    "PARAMETER_NAMES",
    "EarthField",
    "ImuRests",
    "LevelTurns",
    "MagnetometerAlignment",
    "MagnetometerCalibration",
    "MagnetometerError",
    "given_norm",
    "magnetometer",
    "nonfinite_note",
    "world_magnetic_model",
]
