"""The systematic-error models of docs/model.md sections 1 and 2.

- :class:`SensorModel`: one sensing axis (bias, scale factor, sign asymmetry,
  nonlinearity, dead zone, saturation, quantization), forward and inverse.
- :class:`ClusterModel`: N >= 3 sensors, ``z_out = M z_in + b``, and its
  compensation by the pseudo-inverse; builders in :mod:`imukit.models.geometry`.
- :class:`CompositeModel`: both together, in one documented order.
"""

from imukit.models.cluster import ClusterModel
from imukit.models.composite import CompositeModel
from imukit.models.sensor import Dither, Quantizer, SensorModel

__all__ = ["ClusterModel", "CompositeModel", "Dither", "Quantizer", "SensorModel"]
