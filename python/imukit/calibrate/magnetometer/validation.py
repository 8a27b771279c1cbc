"""A magnetometer calibration judged on held-out samples: the calibrated norm's spread
against the sensor's noise floor, and the dip at the held-out rests against the
calibration's.

The calibrated field's magnitude is constant when the calibration is right and the field
undisturbed; its spread (std / mean) over held-out samples is then the noise's. The noise
floor is the compensated field's sample-to-sample noise (second differences,
:func:`~imukit.calibrate.magnetometer.noise_floor`) over the mean norm: a ratio near 1
says the calibration leaves nothing but noise; an algebraic ellipsoid fit leaves more.

The dip (the field's inclination below the horizontal, ``asin(-cos psi)`` with ``psi``
the angle between gravity's "up" the accelerometer measures at a rest and the field) is
the same at every rest; with the alignment to the IMU, the calibrated field at a
held-out rest must show the dip the calibration found (:func:`dip_residuals`): the
alignment, the soft iron and the accelerometer's calibration at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray, as_rows
from imukit.errors import BadInputError, DataError
from imukit.io.magnetometer import check_raw_norm
from imukit.units import require_unit

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class MagnetometerValidation:
    """The held-out figures: ``samples`` used, the norm's ``spread`` (std / mean) and its
    ``floor`` (noise / mean), their ``ratio``, the ``norm_error`` (mean norm / field norm
    - 1, NaN when the norm is unknown) and the ``outliers`` beyond 5 stds of the norm.

    Of a level-turn calibration the ``measure`` is the field across the turn axis (its
    horizontal part, the circle's radius: what the fit determined) instead of the norm,
    and ``off_plane`` the spread of the field along the turn axis over the noise floor:
    well above 1, the held-out samples left the turn plane, where the directions the
    fit does not determine (the file's ``null_directions``) count; NaN otherwise.
    """

    samples: int
    spread: float
    floor: float
    ratio: float
    norm_error: float
    outliers: int
    measure: str = "norm"
    off_plane: float = math.nan


@dataclass(frozen=True, eq=False)
class DipValidation:
    """The dip at held-out rests against the calibration's.

    Attributes
    ----------
    dips
        (R,) the dip each rest shows, rad.
    residuals
        (R,) ``dips`` minus the calibration's dip, rad (NaN where a rest had too few
        magnetometer samples).
    rms
        RMS of the finite residuals, rad.
    expected, expected_std
        The calibration's dip and its std, rad.
    model
        The World Magnetic Model's dip, rad (NaN without a site).
    samples
        (R,) magnetometer samples averaged at each rest.
    """

    dips: FloatArray
    residuals: FloatArray
    rms: float
    expected: float
    expected_std: float
    model: float
    samples: IntArray


MIN_REST_SAMPLES = 3
"""Magnetometer samples a rest needs for its dip."""


def dip_residuals(
    cal: Any, mag_t: Any, mag: Any, rest_times: Any, rest_up: Any, *, unit: str = "uT"
) -> DipValidation:
    """The dip at each rest of ``rest_times`` against ``cal``'s.

    Parameters
    ----------
    cal
        A :class:`~imukit.calibrate.magnetometer.MagnetometerCalibration` with its
        alignment to the IMU.
    mag_t, mag
        (m,) stamps, s (the IMU's clock), and (m, 3) raw samples in ``unit``.
    rest_times
        (R, 2) first and last stamp of each held-out rest, s.
    rest_up
        (R, 3) the calibrated accelerometer's mean at each rest (m/s^2, IMU frame).

    Raises
    ------
    BadInputError
        No alignment in the calibration, or arrays that do not fit.
    """
    a = cal.alignment
    if a is None:
        raise BadInputError(
            "the calibration has no alignment to the IMU: the dip between gravity and the "
            "field cannot be judged (calibrate the magnetometer with the IMU)"
        )
    z = _raw_in_calibration_unit(cal, mag, unit)
    tt = np.asarray(mag_t, dtype=np.float64).reshape(-1)
    if tt.shape[0] != z.shape[0]:
        raise BadInputError(f"mag_t has {tt.shape[0]} stamps for {z.shape[0]} samples")
    spans = np.asarray(rest_times, dtype=np.float64).reshape(-1, 2)
    up = as_rows("rest_up", rest_up, 3)
    if up.shape[0] != spans.shape[0]:
        raise BadInputError(f"{up.shape[0]} rest means for {spans.shape[0]} rests")
    h = cal.compensate(z)
    ok = np.all(np.isfinite(h), axis=1)
    dips = np.full(len(spans), math.nan)
    counts = np.zeros(len(spans), dtype=np.int64)
    for k, (t0, t1) in enumerate(spans):
        sel = ok & (tt >= t0) & (tt <= t1)
        counts[k] = int(sel.sum())
        if counts[k] < MIN_REST_SAMPLES:
            continue
        f = h[sel].mean(axis=0)
        c = float(f @ up[k] / (np.linalg.norm(f) * np.linalg.norm(up[k])))
        dips[k] = math.asin(-min(1.0, max(-1.0, c)))
    res = dips - a.inclination
    finite = res[np.isfinite(res)]
    return DipValidation(
        dips=dips,
        residuals=res,
        rms=float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan,
        expected=a.inclination,
        expected_std=a.inclination_std,
        model=a.model_inclination,
        samples=counts,
    )


def _raw_in_calibration_unit(cal: Any, mag: Any, unit: str) -> FloatArray:
    """Raw samples in ``unit`` as the calibration's raw unit (T, or counts)."""
    u = require_unit(unit, "mag", "the magnetometer unit")
    raw = as_rows("mag", mag, 3)
    if (u.scale is None) != (cal.raw_unit == "counts"):
        raise BadInputError(
            f"the samples are in {u.name} but the calibration's raw unit is {cal.raw_unit}"
        )
    out: FloatArray = raw if u.scale is None else raw * u.scale
    if u.scale is not None:
        check_raw_norm(out, u.name)  # a wrong unit: said, not judged as a bad calibration
    return out


def validate_magnetometer(
    cal: Any, mag: Any, *, unit: str = "uT", start_fraction: float = 0.0
) -> MagnetometerValidation:
    """Judge ``cal`` (a MagnetometerCalibration) on raw samples ``mag`` (n, 3) in ``unit``,
    from ``start_fraction`` of them on (the part the calibration did not see).
    """
    from imukit.calibrate.magnetometer import noise_floor

    z = _raw_in_calibration_unit(cal, mag, unit)
    if not 0.0 <= start_fraction < 1.0:
        raise BadInputError(f"start_fraction must be in [0, 1); got {start_fraction}")
    z = z[int(start_fraction * len(z)) :]
    h = cal.compensate(z)
    h = h[np.all(np.isfinite(h), axis=1)]
    if len(h) < 10:
        raise DataError(f"{len(h)} finite held-out samples; at least 10 needed")
    measure, off_plane, reference = "norm", math.nan, cal.field_norm
    lt = cal.level_turns if cal.mode == "level-turns" else None
    if lt is not None:
        # the fit's M maps the turn axis n onto itself: the field along n is h . n
        along = h @ lt.normal
        h_across = h - np.outer(along, lt.normal)
        n = np.linalg.norm(h_across, axis=1)
        measure = "field across the turn axis"
        reference = lt.radius if lt.radius_known else None
        off_plane = float(np.std(along)) / max(noise_floor(h), 1e-300)
    else:
        n = np.linalg.norm(h, axis=1)
    med = float(np.median(n))
    mad = 1.4826 * float(np.median(np.abs(n - med)))
    keep = np.abs(n - med) <= 5 * max(mad, 1e-300)
    mean = float(n[keep].mean())
    spread = float(n[keep].std() / mean)
    floor = noise_floor(h) / mean
    norm_error = mean / reference - 1.0 if reference is not None else math.nan
    return MagnetometerValidation(
        samples=int(keep.sum()),
        spread=spread,
        floor=floor,
        ratio=spread / floor if floor > 0 else math.nan,
        norm_error=norm_error,
        outliers=int((~keep).sum()),
        measure=measure,
        off_plane=off_plane,
    )
