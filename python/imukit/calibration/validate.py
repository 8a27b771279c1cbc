"""Held-out validation of an IMU calibration on a hand-held recording.

Calibrate on the first part of a recording, then judge the calibration on the
later rests, with two figures that need no reference equipment:

- the RMS over the rests of ``|calibrated rest mean| - g`` (m/s^2): the
  accelerometer's scale, bias and misalignment at once;
- the RMS over the motions between consecutive rests of the angle between the
  gravity direction predicted by integrating the calibrated gyroscope from one
  rest to the next and the one measured there (deg): the gyroscope's scale and
  misalignment (and its frame relative to the accelerometer's).

The gyroscope integration is the core's exact one (the fit uses the same).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from imukit import _core
from imukit._arrays import FloatArray, as_rows
from imukit.calibration.apply import compensate
from imukit.calibration.result import ImuCalibration
from imukit.errors import BadInputError, DataError
from imukit.statics import IntArray, StaticIntervals, check_time, static_intervals


@dataclass(frozen=True, eq=False)
class Validation:
    """Held-out figures of a calibration.

    Attributes
    ----------
    norm_errors
        (R,) ``|calibrated rest mean| - g`` per evaluated rest, m/s^2.
    norm_rms
        Their RMS, m/s^2.
    angle_errors
        (K,) angle between predicted and measured gravity direction per motion, rad
        (empty without a gyroscope calibration).
    angle_rms_deg
        Their RMS, degrees (NaN when there are none).
    rest_spans
        (R, 2) sample ranges of the evaluated rests.
    statics
        The rests found in the whole recording.
    rest_means
        (R, 3) the calibrated accelerometer's mean at each evaluated rest, m/s^2 (its
        "up"; the magnetometer's dip is judged against it).
    """

    norm_errors: FloatArray
    norm_rms: float
    angle_errors: FloatArray
    angle_rms_deg: float
    rest_spans: IntArray
    statics: StaticIntervals
    rest_means: FloatArray


def validate(
    calibration: ImuCalibration,
    t: Any,
    accel: Any,
    gyro: Any = None,
    *,
    g: float | None = None,
    latitude: float | None = None,
    start_fraction: float = 0.0,
    static_options: dict[str, Any] | None = None,
    temperature: Any = None,
    kelvin: bool = False,
) -> Validation:
    """Evaluate ``calibration`` on the rests (and motions) after ``start_fraction``.

    Parameters
    ----------
    calibration
        The calibration (accelerometer required; gyroscope and S_g optional).
    t
        (n,) seconds or int64 nanoseconds, strictly increasing.
    accel, gyro
        (n, 3) raw outputs in the units the calibration expects.
    g
        Local gravity, m/s^2. Default: normal gravity at ``latitude``, or standard
        gravity (9.80665) when it is not given either, as in
        :func:`~imukit.calibrate.calibrate_field`.
    latitude
        Site latitude, degrees (for the default ``g``).
    start_fraction
        Only rests starting after this fraction of the recording (e.g. 0.6 after
        calibrating on the first 60 %) are evaluated, and motions between them.
    static_options
        Options of :func:`imukit.statics.static_intervals`.
    temperature
        (n,) sensor temperature of every sample, in the unit of the file's temperature
        models; required when it holds one of the accelerometer or the gyroscope
        (applied as :func:`~imukit.calibration.apply.compensate` applies it).
    kelvin
        ``temperature`` is in K (as the :mod:`imukit.io` readers give it), converted to
        the models' unit as :func:`~imukit.calibration.apply.compensate` converts it.
    """
    if calibration.accelerometer is None:
        raise BadInputError("calibration has no accelerometer; validation needs one")
    if not 0.0 <= start_fraction < 1.0:
        raise BadInputError(f"start_fraction must be in [0, 1); got {start_fraction}")
    from imukit.earth import local_gravity

    g = local_gravity(g, latitude=latitude)
    tf = check_time(t)
    a_raw = as_rows("accel", accel, 3)
    w_raw = None if gyro is None else as_rows("gyro", gyro, 3)
    st = static_intervals(tf, a_raw, w_raw, **(static_options or {}))
    spans = st.group_spans()
    first = int(start_fraction * tf.size)
    keep = spans[:, 0] >= first
    groups = [idx for idx, k in zip(st.group_samples(), keep, strict=True) if k]
    spans = spans[keep]
    if len(groups) == 0:
        raise DataError(
            f"no rest after {100 * start_fraction:.0f} % of the recording; nothing to validate on"
        )
    with_gyro = w_raw is not None and calibration.gyroscope is not None and len(groups) >= 2
    comp = compensate(
        calibration,
        a_raw,
        w_raw if with_gyro else None,
        temperature=temperature,
        t=None if temperature is None else tf,
        kelvin=kelvin,
    )
    a_cal = comp.accelerometer
    assert a_cal is not None
    means = np.array([a_cal[idx].mean(axis=0) for idx in groups])
    norm_err = np.linalg.norm(means, axis=1) - g
    angles = np.zeros(0)
    if comp.gyroscope is not None:
        w = comp.gyroscope
        motion = np.column_stack([spans[:-1, 1] - 1, spans[1:, 0]]).astype(np.int64)
        clean = np.array([not st.excluded[s : e + 1].any() for s, e in motion], dtype=bool)
        rots = _core.rotations_over(tf, w, motion[clean])
        u = means / np.linalg.norm(means, axis=1, keepdims=True)
        pred = np.einsum("kji,kj->ki", rots, u[:-1][clean])
        angles = np.arccos(np.clip(np.sum(pred * u[1:][clean], axis=1), -1.0, 1.0))
    return Validation(
        norm_errors=norm_err,
        norm_rms=float(np.sqrt(np.mean(norm_err**2))),
        angle_errors=angles,
        angle_rms_deg=float(np.degrees(np.sqrt(np.mean(angles**2)))) if angles.size else math.nan,
        rest_spans=spans,
        statics=st,
        rest_means=means,
    )
