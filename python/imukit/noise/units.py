"""Units of noise terms, said in full, converted both ways.

imukit keeps noise terms in SI continuous-time units (see
:func:`imukit.noise.terms.term_units`); datasheets and filters use others. Every
unit here is a string written out in full, with a dimension ``(base, p)``
meaning ``base * s^p`` (``base`` is ``rad`` for gyroscopes, ``m`` for
accelerometers), so that a conversion between units of different quantities is
refused instead of silently producing a number.

=====================  ====================================================
quantity               units
=====================  ====================================================
noise density N        rad/s/sqrt(Hz) (= rad/sqrt(s)), deg/s/sqrt(Hz),
(angle random walk)    deg/h/sqrt(Hz), deg/sqrt(h) (ARW), deg/sqrt(s)
noise density N        m/s^2/sqrt(Hz) (= m/s/sqrt(s)), m/s/sqrt(h) (VRW),
(velocity r. w.)       ug/sqrt(Hz), mg/sqrt(Hz)
bias instability B     rad/s, deg/s, deg/h; m/s^2, ug, mg, g
random walk K          rad/s^2/sqrt(Hz), deg/s^2/sqrt(Hz), deg/h/sqrt(h);
                       m/s^3/sqrt(Hz), m/s^2/sqrt(h), ug/sqrt(s)
quantization Q         rad, deg, arcsec; m/s
ramp R                 rad/s^2, deg/h^2; m/s^3, ug/s
=====================  ====================================================

Here ``ug`` and ``mg`` are micro- and milli-g of standard gravity,
9.80665 m/s^2, and ``h`` is the hour (3600 s).

Discrete time, for filters running at ``rate`` Hz: a white noise of density N
is a sample std ``N sqrt(rate)``; a random walk of density K is a per-sample
step std ``K / sqrt(rate)``.
"""

from __future__ import annotations

import math
from typing import Any

from imukit._arrays import FloatArray, as_float_array, finite_scalar
from imukit.earth import STANDARD_GRAVITY

_DEG = math.pi / 180.0
_HOUR = 3600.0
_UG = 1e-6 * STANDARD_GRAVITY
_MG = 1e-3 * STANDARD_GRAVITY

UNITS: dict[str, tuple[str, float, float]] = {
    # unit: (base, time exponent p, factor to SI)
    # angle
    "rad": ("rad", 0.0, 1.0),
    "deg": ("rad", 0.0, _DEG),
    "arcsec": ("rad", 0.0, _DEG / 3600.0),
    # angle / sqrt(time): noise density of gyroscopes (angle random walk)
    "rad/s/sqrt(Hz)": ("rad", -0.5, 1.0),
    "rad/sqrt(s)": ("rad", -0.5, 1.0),
    "deg/s/sqrt(Hz)": ("rad", -0.5, _DEG),
    "deg/sqrt(s)": ("rad", -0.5, _DEG),
    "deg/h/sqrt(Hz)": ("rad", -0.5, _DEG / _HOUR),
    "deg/sqrt(h)": ("rad", -0.5, _DEG / math.sqrt(_HOUR)),
    # angular rate: bias instability
    "rad/s": ("rad", -1.0, 1.0),
    "deg/s": ("rad", -1.0, _DEG),
    "deg/h": ("rad", -1.0, _DEG / _HOUR),
    # angle / time^1.5: rate random walk
    "rad/s^2/sqrt(Hz)": ("rad", -1.5, 1.0),
    "deg/s^2/sqrt(Hz)": ("rad", -1.5, _DEG),
    "deg/h/sqrt(h)": ("rad", -1.5, _DEG / _HOUR**1.5),
    # angular acceleration: rate ramp
    "rad/s^2": ("rad", -2.0, 1.0),
    "deg/h^2": ("rad", -2.0, _DEG / _HOUR**2),
    # velocity: quantization of accelerometers
    "m/s": ("m", -1.0, 1.0),
    # velocity / sqrt(time): noise density of accelerometers (velocity random walk)
    "m/s^2/sqrt(Hz)": ("m", -1.5, 1.0),
    "m/s/sqrt(s)": ("m", -1.5, 1.0),
    "m/s/sqrt(h)": ("m", -1.5, 1.0 / math.sqrt(_HOUR)),
    "ug/sqrt(Hz)": ("m", -1.5, _UG),
    "mg/sqrt(Hz)": ("m", -1.5, _MG),
    # acceleration: bias instability
    "m/s^2": ("m", -2.0, 1.0),
    "ug": ("m", -2.0, _UG),
    "mg": ("m", -2.0, _MG),
    "g": ("m", -2.0, STANDARD_GRAVITY),
    # acceleration / sqrt(time): acceleration random walk
    "m/s^3/sqrt(Hz)": ("m", -2.5, 1.0),
    "m/s^2/sqrt(s)": ("m", -2.5, 1.0),
    "m/s^2/sqrt(h)": ("m", -2.5, 1.0 / math.sqrt(_HOUR)),
    "ug/sqrt(s)": ("m", -2.5, _UG),
    # jerk: acceleration ramp
    "m/s^3": ("m", -3.0, 1.0),
    "ug/s": ("m", -3.0, _UG),
}
"""Every known unit: its dimension (base, time exponent) and factor to SI."""


def _unit(unit: str) -> tuple[str, float, float]:
    try:
        return UNITS[unit]
    except KeyError:
        raise ValueError(f"unknown unit {unit!r}; known units: {', '.join(UNITS)}") from None


def si_unit(unit: str) -> str:
    """The SI unit of the quantity ``unit`` measures (``"deg/sqrt(h)"`` -> ``"rad/s/sqrt(Hz)"``)."""
    base, p, _ = _unit(unit)
    for name, (b, q, f) in UNITS.items():
        if b == base and q == p and f == 1.0:
            return name
    raise AssertionError(f"no SI unit for {unit}")  # pragma: no cover


def convert(value: Any, from_unit: str, to_unit: str) -> FloatArray:
    """Convert ``value`` from ``from_unit`` to ``to_unit`` (same quantity).

    Parameters
    ----------
    value
        Scalar or array.
    from_unit, to_unit
        Unit strings of :data:`UNITS`, e.g. ``"rad/s/sqrt(Hz)"`` and ``"deg/sqrt(h)"``.

    Returns
    -------
    The converted value(s), float64, shape of ``value``.

    Raises
    ------
    ValueError
        Unknown unit, or units of different quantities.
    """
    b1, p1, f1 = _unit(from_unit)
    b2, p2, f2 = _unit(to_unit)
    if (b1, p1) != (b2, p2):
        raise ValueError(
            f"cannot convert {from_unit!r} to {to_unit!r}: they measure different quantities "
            f"({b1}*s^{p1:g} vs {b2}*s^{p2:g})"
        )
    return as_float_array("value", value) * (f1 / f2)


def to_si(value: Any, unit: str) -> FloatArray:
    """``value`` in ``unit`` -> SI (see :func:`si_unit`)."""
    return convert(value, unit, si_unit(unit))


def from_si(value: Any, unit: str) -> FloatArray:
    """``value`` in SI -> ``unit``."""
    return convert(value, si_unit(unit), unit)


def _rate(rate: Any) -> float:
    r = finite_scalar("rate", rate)
    if r <= 0:
        raise ValueError(f"rate must be the filter's sample rate in Hz (> 0); got {r}")
    return r


def white_noise_std(noise_density: Any, rate: float) -> FloatArray:
    """Discrete-time std of each sample of a white noise of density N at ``rate``.

    Parameters
    ----------
    noise_density
        N in SI continuous time (rad/s/sqrt(Hz) or m/s^2/sqrt(Hz)).
    rate
        Sample rate of the filter (Hz).

    Returns
    -------
    ``N sqrt(rate)`` (rad/s or m/s^2).
    """
    return as_float_array("noise_density", noise_density) * math.sqrt(_rate(rate))


def noise_density_from_std(sample_std: Any, rate: float) -> FloatArray:
    """Inverse of :func:`white_noise_std`: ``std / sqrt(rate)`` (unit/sqrt(Hz))."""
    return as_float_array("sample_std", sample_std) / math.sqrt(_rate(rate))


def random_walk_step_std(random_walk: Any, rate: float) -> FloatArray:
    """Discrete-time std of the per-sample bias step of a random walk K at ``rate``.

    Parameters
    ----------
    random_walk
        K in SI continuous time (rad/s^2/sqrt(Hz) or m/s^3/sqrt(Hz)).
    rate
        Sample rate of the filter (Hz).

    Returns
    -------
    ``K / sqrt(rate)`` (rad/s or m/s^2 per sample).
    """
    return as_float_array("random_walk", random_walk) / math.sqrt(_rate(rate))


def random_walk_from_step_std(step_std: Any, rate: float) -> FloatArray:
    """Inverse of :func:`random_walk_step_std`: ``step_std sqrt(rate)``."""
    return as_float_array("step_std", step_std) * math.sqrt(_rate(rate))


def arw_deg_per_sqrt_hour(noise_density: Any) -> FloatArray:
    """Angle random walk (deg/sqrt(h)) from a gyroscope noise density (rad/s/sqrt(Hz))."""
    return convert(noise_density, "rad/s/sqrt(Hz)", "deg/sqrt(h)")


def bias_instability_deg_per_hour(bias_instability: Any) -> FloatArray:
    """Gyroscope bias instability (deg/h) from rad/s."""
    return convert(bias_instability, "rad/s", "deg/h")


def bias_instability_ug(bias_instability: Any) -> FloatArray:
    """Accelerometer bias instability (ug) from m/s^2."""
    return convert(bias_instability, "m/s^2", "ug")


__all__ = [
    "UNITS",
    "arw_deg_per_sqrt_hour",
    "bias_instability_deg_per_hour",
    "bias_instability_ug",
    "convert",
    "from_si",
    "noise_density_from_std",
    "random_walk_from_step_std",
    "random_walk_step_std",
    "si_unit",
    "to_si",
    "white_noise_std",
]
