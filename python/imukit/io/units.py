"""Units of the quantities a recording holds, as written in files, and their SI factors.

Files spell units many ways (``m/s^2``, ``m s^-2``, ``[g]``, ``dps``, ``deg/s``,
``rad s^-1``); :func:`parse_unit` maps a spelling to a canonical name and the
factor that converts it to SI. Raw sensor outputs (``counts``, ``LSB``) have no
SI factor: they stay as they are and only a calibration in counts applies to them.

:func:`guess_accel_unit` and :func:`guess_gyro_unit` are the auto-detection used
when a file does not say: a static accelerometer norm near 1 means g, near 9.8
means m/s^2; gyro rates that are large for rad/s mean deg/s. The judgement and its
thresholds are :mod:`imukit.units`; this module adds raw counts.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from imukit._arrays import FloatArray
from imukit.earth import STANDARD_GRAVITY
from imukit.units import RAW_NORM, are_whole_numbers, likely_accel_unit, likely_gyro_unit

ACCEL_SI = "m/s^2"
GYRO_SI = "rad/s"
TIME_SI = "s"
TEMPERATURE_SI = "K"
COUNTS = "counts"

QUANTITY_SI = {"accel": ACCEL_SI, "gyro": GYRO_SI, "t": TIME_SI, "temperature": TEMPERATURE_SI}


@dataclass(frozen=True)
class Unit:
    """One unit: canonical ``name``, ``quantity`` and SI conversion ``si = scale * x + offset``.

    ``scale`` is None for raw outputs (counts), which have no SI equivalent.
    """

    name: str
    quantity: str
    scale: float | None
    offset: float = 0.0

    @property
    def is_si(self) -> bool:
        """True when values in this unit are already SI."""
        return self.scale == 1.0 and self.offset == 0.0

    def to_si(self, x: FloatArray) -> FloatArray:
        """Convert ``x`` to SI (a copy; counts are returned unchanged)."""
        if self.scale is None or self.is_si:
            return x
        out: FloatArray = x * self.scale + self.offset
        return out


_COUNTS_SPELLINGS = ("counts", "count", "lsb", "raw", "adc", "digits", "cnt")

# normalised spelling -> (canonical name, quantity, scale to SI, offset)
_TABLE: dict[str, tuple[str, str, float, float]] = {}


def _add(
    names: tuple[str, ...], canonical: str, quantity: str, scale: float, offset: float = 0.0
) -> None:
    for n in names:
        _TABLE[n] = (canonical, quantity, scale, offset)


_add(
    ("m/s^2", "m/s2", "ms^-2", "ms-2", "mps2", "mpss", "m/s/s", "m/sec^2", "ms2"),
    ACCEL_SI,
    "accel",
    1.0,
)
_add(("g", "gee", "g0"), "g", "accel", STANDARD_GRAVITY)
_add(("mg", "milli-g", "millig"), "mg", "accel", STANDARD_GRAVITY * 1e-3)
_add(("rad/s", "rads^-1", "rads-1", "rad/sec", "rps", "rads", "radps"), GYRO_SI, "gyro", 1.0)
_add(
    (
        "deg/s",
        "degs^-1",
        "degs-1",
        "dps",
        "°/s",
        "deg/sec",
        "degps",
        "degs",
        "degree/s",
        "degrees/s",
    ),
    "deg/s",
    "gyro",
    math.pi / 180.0,
)
_add(("s", "sec", "second", "seconds"), "s", "t", 1.0)
_add(("ms", "msec", "millisecond", "milliseconds"), "ms", "t", 1e-3)
_add(("us", "µs", "μs", "usec", "microsecond", "microseconds"), "us", "t", 1e-6)
_add(("ns", "nsec", "nanosecond", "nanoseconds"), "ns", "t", 1e-9)
_add(("k", "kelvin"), "K", "temperature", 1.0)
_add(("c", "degc", "°c", "celsius", "degreesc", "deg_c"), "degC", "temperature", 1.0, 273.15)


def normalise_spelling(text: str) -> str:
    """Lower-case ``text`` without spaces, ``*``, ``²`` written as ``^2``."""
    s = text.strip().lower().replace("²", "^2").replace("³", "^3")
    return re.sub(r"[\s*]", "", s)


def parse_unit(text: str, quantity: str | None = None) -> Unit | None:
    """The :class:`Unit` a file's spelling ``text`` names, or None if unknown.

    ``quantity`` (``"accel"``, ``"gyro"``, ``"t"``, ``"temperature"``) resolves
    spellings shared between quantities (``ms`` is milliseconds, not m/s) and
    accepts ``counts`` for any quantity.
    """
    s = normalise_spelling(text)
    if s in _COUNTS_SPELLINGS and quantity in ("accel", "gyro"):
        return Unit(COUNTS, quantity, None)
    hit = _TABLE.get(s)
    if hit is None and quantity == "accel" and s in ("ms2", "m/s²"):
        hit = _TABLE["m/s^2"]
    if hit is None:
        return None
    name, q, scale, offset = hit
    if quantity is not None and q != quantity:
        return None
    return Unit(name, q, scale, offset)


def require_unit(text: str, quantity: str, what: str) -> Unit:
    """:func:`parse_unit`, raising ValueError naming ``what`` when the spelling is unknown."""
    unit = parse_unit(text, quantity)
    if unit is None:
        known = sorted({v[0] for v in _TABLE.values() if v[1] == quantity})
        if quantity in ("accel", "gyro"):
            known.append(COUNTS)
        raise ValueError(f"{what}: unknown {quantity} unit {text!r}; use one of {', '.join(known)}")
    return unit


def si(quantity: str) -> Unit:
    """The SI unit of ``quantity``."""
    unit = parse_unit(QUANTITY_SI[quantity], quantity)
    assert unit is not None
    return unit


def guess_accel_unit(accel: FloatArray) -> tuple[Unit, str]:
    """Guess the unit of accelerometer samples (K, 3) from their norm.

    Returns the unit and the reason in words. The judgement g / m/s^2 is
    :func:`imukit.units.likely_accel_unit` on the median norm over the samples
    (the static norm for a recording that rests most of the time, and within a
    factor of a few of it for a moving one); integer samples, or a median norm
    above 50 that is neither, are raw counts.
    """
    norms = np.linalg.norm(accel[:, :3], axis=1)
    likely, why = likely_accel_unit(norms)
    if likely == "g":
        return Unit("g", "accel", STANDARD_GRAVITY), f"{why}: read as g"
    if likely == ACCEL_SI:
        return si("accel"), f"{why}: read as m/s^2"
    finite = norms[np.isfinite(norms)]
    med = float(np.median(finite)) if finite.size else math.nan
    if are_whole_numbers(accel) or med > RAW_NORM:
        return Unit(COUNTS, "accel", None), f"{why}: read as raw counts"
    return si("accel"), f"{why}: assumed m/s^2; give the unit if that is wrong"


def guess_gyro_unit(gyro: FloatArray, accel_unit: Unit | None) -> tuple[Unit, str]:
    """Guess the unit of gyro samples (K, 3).

    Raw counts when the accelerometer is in counts and the rates are integers.
    Otherwise :func:`imukit.units.likely_gyro_unit` for a recording that may or
    may not move: deg/s when the rates are large for rad/s (a 99th-percentile
    norm above 10 rad/s, or a median norm above 0.2 rad/s), rad/s else.
    """
    if accel_unit is not None and accel_unit.name == COUNTS and are_whole_numbers(gyro):
        return Unit(COUNTS, "gyro", None), "integer rates beside an accelerometer in counts: counts"
    norms = np.linalg.norm(gyro[:, :3], axis=1)
    likely, why = likely_gyro_unit(norms, context="recording")
    if likely == "deg/s":
        return parse_unit("deg/s", "gyro") or si("gyro"), f"{why}: read as deg/s"
    return si("gyro"), f"{why}: read as rad/s"
