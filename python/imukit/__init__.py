"""imukit: calibrate and compensate inertial sensors, with honest uncertainty.

The model (see the README and ``docs/model.md``)::

    z_out = M z_in + b        raw output from true input (M is N x 3, b is N)
    z_in  = M^+ (z_out - b)   compensation

Sensor-level errors of one axis live in :class:`SensorModel`, the cluster in
:class:`ClusterModel`, both together in :class:`CompositeModel`; simulation in
:mod:`imukit.sim`. Units are SI throughout (m/s^2, rad/s, s).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from imukit._core import __version__

if TYPE_CHECKING:
    from imukit import io
    from imukit.calibration_file import ImuCalibration, load_calibration
    from imukit.models import ClusterModel, CompositeModel, SensorModel
    from imukit.statics import StaticIntervals, static_intervals

# Loaded on first use, so that ``import imukit`` (and every CLI command's
# start-up) does not pay for scipy and the file readers it may not need.
_LAZY = {
    "ClusterModel": ("imukit.models", "ClusterModel"),
    "CompositeModel": ("imukit.models", "CompositeModel"),
    "SensorModel": ("imukit.models", "SensorModel"),
    "io": ("imukit.io", None),
    "ImuCalibration": ("imukit.calibration_file", "ImuCalibration"),
    "load_calibration": ("imukit.calibration_file", "load_calibration"),
    "StaticIntervals": ("imukit.statics", "StaticIntervals"),
    "static_intervals": ("imukit.statics", "static_intervals"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module_name, attr = _LAZY[name]
        module = importlib.import_module(module_name)
        value = module if attr is None else getattr(module, attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'imukit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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
