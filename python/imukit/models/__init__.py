"""The systematic-error models of docs/model.md sections 1 and 2.

- :class:`SensorModel`: one sensing axis (bias, scale factor, sign asymmetry,
  nonlinearity, dead zone, saturation, quantization), forward and inverse.
- :class:`ClusterModel`: N >= 3 sensors, ``z_out = M z_in + b``, and its
  compensation by the pseudo-inverse; builders in :mod:`imukit.models.geometry`.
- :class:`CompositeModel`: both together, in one documented order.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from imukit.models.cluster import ClusterModel
    from imukit.models.composite import CompositeModel
    from imukit.models.sensor import Dither, Quantizer, SensorModel

# Loaded on first use: importing one model (imukit.models.sensor) does not load the others.
_LAZY = {
    "ClusterModel": "imukit.models.cluster",
    "CompositeModel": "imukit.models.composite",
    "Dither": "imukit.models.sensor",
    "Quantizer": "imukit.models.sensor",
    "SensorModel": "imukit.models.sensor",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'imukit.models' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["ClusterModel", "CompositeModel", "Dither", "Quantizer", "SensorModel"]
