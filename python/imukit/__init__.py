"""imukit: calibrate and compensate inertial sensors, with honest uncertainty.

The model (see the README and ``MODEL.md``)::

    z_out = M z_in + b        raw output from true input (M is N x 3, b is N)
    z_in  = M^+ (z_out - b)   compensation

Sensor-level errors of one axis live in :class:`SensorModel`, the cluster in
:class:`ClusterModel`, both together in :class:`CompositeModel`; simulation in
:mod:`imukit.sim`. Units are SI throughout (m/s^2, rad/s, s).
"""

from __future__ import annotations

from imukit import io
from imukit._core import __version__
from imukit.calibration_file import ImuCalibration, load_calibration
from imukit.models import ClusterModel, CompositeModel, SensorModel
from imukit.statics import StaticIntervals, static_intervals

__all__ = [
    "ClusterModel",
    "CompositeModel",
    "ImuCalibration",
    "SensorModel",
    "StaticIntervals",
    "__version__",
    "io",
    "load_calibration",
    "static_intervals",
]
