"""Temperature models of bias, scale factor and misalignment.

- :class:`ThermalModel`: ``z_out = M(T) z_in + b(T)`` with polynomial b(T),
  M(T) about a reference T_0, clamped to the fitted range (one type: layout,
  forward map, compensation, Jacobian); :func:`die_temperature` for a lag.
- :func:`thermal` (also ``imukit.calibrate.thermal``): fit from a static soak
  or ramp in one pose, equal weight per temperature band; :class:`ThermalFit`.
"""

from imukit.thermal.bands import Bands, bands
from imukit.thermal.fit import ThermalFit, thermal
from imukit.thermal.hysteresis import Hysteresis
from imukit.thermal.model import ThermalModel, ThermalOutput, die_temperature

__all__ = [
    "Bands",
    "Hysteresis",
    "ThermalFit",
    "ThermalModel",
    "ThermalOutput",
    "bands",
    "die_temperature",
    "thermal",
]
