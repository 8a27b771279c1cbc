"""The systematic-error models of docs/model.md sections 1 and 2.

- :class:`SensorModel`: one sensing axis (bias, scale factor, sign asymmetry,
  nonlinearity, dead zone, saturation, quantization), forward and inverse.
- :class:`ClusterModel`: N >= 3 sensors, ``z_out = M z_in + b``, and its
  compensation by the pseudo-inverse; builders in :mod:`imukit.models.geometry`.
- :class:`CompositeModel`: both together, in one documented order.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from imukit._lazy import Member, lazy_members

if TYPE_CHECKING:
    from imukit.models.cluster import ClusterModel
    from imukit.models.composite import CompositeModel
    from imukit.models.sensor import Dither, Quantizer, SensorModel

# Loaded on first use: importing one model (imukit.models.sensor) does not load the others.
_LAZY: dict[str, Member] = {
    "ClusterModel": "imukit.models.cluster",
    "CompositeModel": "imukit.models.composite",
    "Dither": "imukit.models.sensor",
    "Quantizer": "imukit.models.sensor",
    "SensorModel": "imukit.models.sensor",
}


__getattr__, __dir__ = lazy_members(globals(), _LAZY)


__all__ = ["ClusterModel", "CompositeModel", "Dither", "Quantizer", "SensorModel"]
