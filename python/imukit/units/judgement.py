"""Likely unit mistakes: whether data looks like g or m/s^2, deg/s or rad/s.

The one place where imukit judges the unit values were most likely recorded in;
the thresholds are defined here once. Each caller reports the judgement its own
way: the file readers guess a unit the file does not state
(:func:`guess_accel_unit`, :func:`guess_gyro_unit`) and warn when the data
contradicts the stated one, the calibrations warn
(:class:`imukit.calibrate.UnitWarning`), the CLI commands refuse or warn.

This module judges; it does not convert. Unit names, spellings and SI factors,
those of noise terms included, are :mod:`imukit.units.registry`.

Accelerometer: the norm of specific force at rest is gravity, 9.78 to 9.83 m/s^2,
that is 1 g. A median norm within :data:`G_NORM_BAND` of the values means g, within
:data:`MS2_NORM_BAND` m/s^2; the bands are wide (a factor of about 1.5 either side)
so that a moving recording, a biased sensor or a centrifuge input still reads
right, and far apart (a factor of 3.3) so that the two never overlap.

Raw accelerometer output (:func:`likely_raw_accel_unit`, for the field and
known-angle calibrations, which fit a sensor's own output): the norm is taken
after the fit (bias removed, scaled to standard gravity), so it is the sensor's
scale to within its scale-factor error, a few per cent. Besides g and m/s^2 (the
bands above) it may be mg, within :data:`MG_NORM_BAND`, or counts (anything
else, e.g. 16384 LSB/g). The mg band is kept narrow (10 %) because counts
scales of that size exist: 1024 LSB/g (+/-32 g parts, 16 bits) lies inside it and
reads as mg, a label only (the fit is the same); the g and m/s^2 bands meet no
counts scale (no part has 0.5 to 15 LSB/g).

Gyroscope: rates have no natural scale, so the judgement depends on what the
rates are (``context``):

- ``"resting"``: a sensor at rest reads its bias and the Earth rate, well under
  0.05 rad/s for any MEMS part; a median norm above :data:`RESTING_RATE` rad/s
  (11.5 deg/s) is deg/s read as rad/s.
- ``"moving"``: hand-held or vehicle motion stays under a few rad/s, rarely
  10; a 99th-percentile norm above :data:`MOVING_RATE` rad/s (573 deg/s) is deg/s.
- ``"recording"``: not known whether the sensor moves: deg/s when either of
  the two above says so (what a reader guesses for a file that does not state
  its unit).
- ``"table"``: known input rates of a rate table or simulation, where fast rates
  are the point: only a largest norm above :data:`TABLE_RATE` rad/s (2292 deg/s,
  beyond rate tables and the +/-2000 deg/s range of MEMS parts) is deg/s.

A gyroscope scale factor fitted from known rotations (field calibration, turns
of a known angle), in rad/s per raw unit, is a different statistic: it names a
unit when within :data:`GYRO_SCALE_TOLERANCE` of the unit's size (the caller
has the sizes), else the raw output is counts. MEMS scale-factor errors are
1 to 3 %; the units named (rad/s, deg/s, mrad/s) differ by factors of 17 or more.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from imukit._arrays import FloatArray, as_float_array
from imukit._order import median
from imukit.earth import STANDARD_GRAVITY
from imukit.errors import BadInputError
from imukit.units.registry import ACCEL_SI, COUNTS, Unit, parse_unit, si

G_NORM_BAND = (0.5, 1.5)
"""Median accelerometer norms (in the data's own unit) read as g: 1 g within a factor 1.5-2."""

MS2_NORM_BAND = (5.0, 15.0)
"""Median accelerometer norms (in the data's own unit) read as m/s^2: 9.8 within about 1.5-2."""

MG_NORM_BAND = (900.0, 1100.0)
"""Raw accelerometer norms (fitted, per 1 g) read as mg: 1000 within 10 %."""

GYRO_SCALE_TOLERANCE = 0.04
"""A fitted gyro scale (rad/s per raw unit) within this fraction of a unit's size is that unit."""

RESTING_RATE = 0.2
"""rad/s: a resting gyro's median rate norm above this (11.5 deg/s) is deg/s read as rad/s."""

MOVING_RATE = 10.0
"""rad/s: a moving gyro's 99th-percentile rate norm above this (573 deg/s) is deg/s."""

TABLE_RATE = 40.0
"""rad/s: a known table rate above this (2292 deg/s) is deg/s passed as rad/s."""

RAW_NORM = 50.0
"""Values whose norm passes this are neither g (~1) nor m/s^2 (~9.8) nor any
rate in rad/s a sensor reports: raw counts (ADC codes)."""

GyroContext = Literal["recording", "resting", "moving", "table"]
GYRO_CONTEXTS: tuple[str, ...] = ("recording", "resting", "moving", "table")


def _norms(name: str, norms: Any) -> FloatArray:
    x = np.atleast_1d(as_float_array(name, norms))
    if x.ndim != 1:
        raise BadInputError(f"{name} must be (K,) vector norms; got shape {x.shape}")
    out: FloatArray = np.abs(x[np.isfinite(x)])
    return out


def are_whole_numbers(values: Any) -> bool:
    """True when every finite value is an integer (and there is one): raw ADC codes."""
    x = as_float_array("values", values)
    finite = x[np.isfinite(x)]
    return bool(finite.size) and bool(np.all(finite == np.round(finite)))


def likely_accel_unit(norms: Any) -> tuple[str | None, str]:
    """The unit accelerometer data most likely is in, judged from its norms.

    Parameters
    ----------
    norms
        (K,) norms of accelerometer samples (or of their mean, or known input
        specific forces), in the data's own unit. Non-finite and zero norms (a
        missing sample, a zero known input) are ignored.

    Returns
    -------
    unit, reason
        ``"g"`` when the median norm is within :data:`G_NORM_BAND`, ``"m/s^2"``
        within :data:`MS2_NORM_BAND`, None when it is neither (counts, mg, or
        not a specific force); ``reason`` quotes the median, without a verdict,
        for the caller's own message ("...: read as g", "...: pass --accel-unit g").
    """
    x = _norms("norms", norms)
    x = x[x > 0]
    if x.size == 0:
        return None, "no finite nonzero accelerometer norm to judge the unit by"
    med = median(x)
    if G_NORM_BAND[0] <= med <= G_NORM_BAND[1]:
        return "g", f"median accelerometer norm {med:.3g}, about 1 (g)"
    if MS2_NORM_BAND[0] <= med <= MS2_NORM_BAND[1]:
        return "m/s^2", f"median accelerometer norm {med:.3g}, about 9.8 (m/s^2)"
    return None, (
        f"median accelerometer norm {med:.3g} is neither about 1 (g) nor about 9.8 (m/s^2)"
    )


def likely_raw_accel_unit(norm: float) -> tuple[str, str]:
    """The unit of raw accelerometer output, judged from its fitted norm at rest.

    Parameters
    ----------
    norm
        Median norm of the bias-free rest means, in raw units, scaled to standard
        gravity (``raw_norm * STANDARD_GRAVITY / g``): the sensor's raw units per g.

    Returns
    -------
    unit, message
        ``"g"`` or ``"m/s^2"`` as :func:`likely_accel_unit` judges, ``"mg"`` within
        :data:`MG_NORM_BAND`, else ``"counts"``; ``message`` is the sentence that
        says so (for counts with the LSB/g).
    """
    unit, _ = likely_accel_unit([norm])
    if unit == "g":
        return unit, f"static norm {norm:.4g}: raw accelerometer in g (standard gravity units)"
    if unit is not None:
        return unit, f"static norm {norm:.4g}: raw accelerometer in {unit}"
    if MG_NORM_BAND[0] <= norm <= MG_NORM_BAND[1]:
        return "mg", f"static norm {norm:.4g}: raw accelerometer in mg"
    return "counts", f"static norm {norm:.4g}: raw accelerometer in counts, about {norm:.5g} LSB/g"


def likely_gyro_unit(norms: Any, *, context: GyroContext = "recording") -> tuple[str, str]:
    """The unit gyro data (or known rates) most likely is in: ``"deg/s"`` or ``"rad/s"``.

    Parameters
    ----------
    norms
        (K,) norms of rate samples (or of their mean, or known input rates), in
        the data's own unit. Non-finite norms are ignored.
    context
        What the rates are: ``"resting"``, ``"moving"``, ``"recording"`` (either)
        or ``"table"`` (known input rates); see the module docstring for the
        thresholds :data:`RESTING_RATE`, :data:`MOVING_RATE`, :data:`TABLE_RATE`.

    Returns
    -------
    unit, reason
        ``"deg/s"`` when the rates are too large for rad/s in that context, else
        ``"rad/s"``; ``reason`` quotes the statistic that decided.
    """
    if context not in GYRO_CONTEXTS:
        raise BadInputError(f"context must be one of {', '.join(GYRO_CONTEXTS)}; got {context!r}")
    x = _norms("norms", norms)
    if x.size == 0:
        return "rad/s", "no finite gyro rates to judge the unit by"
    if context == "table":
        top = float(np.max(x))
        if top > TABLE_RATE:
            return "deg/s", (
                f"rates up to {top:.3g} are beyond {TABLE_RATE:g} rad/s "
                f"({math.degrees(TABLE_RATE):.0f} deg/s), faster than any rate table"
            )
        return "rad/s", f"rates up to {top:.3g} fit rad/s"
    med = float(np.median(x))
    p99 = float(np.percentile(x, 99))
    resting = context in ("resting", "recording") and med > RESTING_RATE
    moving = context in ("moving", "recording") and p99 > MOVING_RATE
    stats = {
        "resting": f"median {med:.3g}",
        "moving": f"99th percentile {p99:.3g}",
        "recording": f"median {med:.3g}, 99th percentile {p99:.3g}",
    }[context]
    if resting or moving:
        return "deg/s", f"gyro norms ({stats}) are large for rad/s"
    return "rad/s", f"gyro norms ({stats}) fit rad/s"


MOTION_SPREAD = 0.10
"""Accelerometer samples whose 5th to 95th percentile spread (the norm of the three
axes' spreads) passes this fraction of their median norm are no resting sensor's:
at rest the specific force is constant within the noise (well under 1 % of g for
any MEMS part at 100 Hz); a rotation turns it (a 10 % spread is a tilt of ~6 deg),
hand-held translation changes its size by tens of %."""


def motion_evidence(accel: Any = None, gyro_norms: Any = None) -> str | None:
    """Why the samples show a sensor that moved, or None when they fit one at rest.

    Parameters
    ----------
    accel
        (K, 3) accelerometer samples in any one unit, or None.
    gyro_norms
        (K,) per-sample gyroscope norms in rad/s, or None.

    Returns
    -------
    str or None
        The statistic that shows motion: an accelerometer spread (5th to 95th
        percentile per axis) beyond :data:`MOTION_SPREAD` of its median norm (the
        sensor turned or was carried), or gyroscope rates whose 95th percentile passes
        :data:`RESTING_RATE` while their median does not (rotation for part of the
        record; a median above it is also a unit question, :func:`likely_gyro_unit`).
        None for fewer than 20 samples.
    """
    if accel is not None:
        a = np.asarray(accel, dtype=np.float64).reshape(-1, 3)
        a = a[np.all(np.isfinite(a), axis=1)]
        if len(a) >= 20:
            lo, hi = np.percentile(a, [5, 95], axis=0)
            spread = float(np.linalg.norm(hi - lo))
            med = median(np.linalg.norm(a, axis=1))
            if med > 0 and spread > MOTION_SPREAD * med:
                return (
                    f"the accelerometer's 5th to 95th percentile spread is {spread:.3g} "
                    f"against a median norm of {med:.3g}"
                )
    if gyro_norms is not None:
        w = _norms("gyro_norms", gyro_norms)
        if w.size >= 20:
            med, p95 = (float(v) for v in np.percentile(w, [50, 95]))
            if med <= RESTING_RATE < p95:
                return (
                    f"gyroscope rates up to {p95:.3g} rad/s (95th percentile; median "
                    f"{med:.3g}), beyond the {RESTING_RATE:g} rad/s of a sensor at rest"
                )
    return None


def time_unit_not_given(stamps: Any, *, integer: bool) -> tuple[str, str]:
    """:func:`likely_time_unit` of a column no unit was given for, and the note a
    reader gives for it: ``(unit, note)``.
    """
    name, why = likely_time_unit(stamps, integer=integer)
    if not integer and name != "s":
        why = f"the time stamps cannot be seconds ({why})"
    return name, f"time unit not given: read as {name} ({why}); give time_unit= if wrong"


KELVIN_ABOVE = 150.0
"""A temperature column no unit was given for whose median is above this is in K (no
sensor works at 150 deg C; 150 K is -123 deg C), else deg C."""


def temperature_unit_not_given(values: Any) -> tuple[str, str]:
    """The unit of a temperature column no unit was given for (``"K"`` or ``"degC"``,
    :data:`KELVIN_ABOVE`), and the note a reader gives for it: ``(unit, note)``.
    """
    med = float(np.nanmedian(np.asarray(values, dtype=np.float64)))
    name = "K" if med > KELVIN_ABOVE else "degC"
    return name, f"temperature unit not given: read as {name} (median {med:.4g})"


def override_hint(quantity: str) -> str:
    """The end of :func:`unit_not_given`'s note: how to give ``quantity``'s unit."""
    return f" (give {quantity}_unit= to override)"


def unit_not_given(quantity: str, why: str) -> str:
    """The note a reader gives when it judged ``quantity``'s unit (``accel``, ``gyro``):
    ``why`` is the judgement's reason (:func:`guess_accel_unit`, :func:`guess_gyro_unit`).
    """
    return f"{quantity} unit not given: {why}{override_hint(quantity)}"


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
    med = median(finite)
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


# Time stamps ---------------------------------------------------------------

MAX_STEP_S = 60.0
"""s: a median sample interval above this (one sample a minute) is no IMU recording's."""

MIN_STEP_S = 1e-6
"""s: a median sample interval below this (faster than 1 MHz) is no IMU recording's."""

MAX_STAMP_S = 1e11
"""s: a time stamp beyond this (the year 5100 as Unix time) cannot be seconds."""

SLOW_STEP_S = 2.0
"""s: a median interval of this or more (under 0.5 Hz) over more than :data:`SLOW_SPAN_S`..."""

SLOW_SPAN_S = 86400.0
"""s: ...(a day) is milliseconds read as seconds: an IMU does not log that slowly that long
(``--time-unit s`` says otherwise)."""

_TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def _step_unit(step: float) -> str:
    """The unit of integer-valued stamps by their median step (what a reader guesses).

    20 kHz or slower in each unit: a step of 5e4 or more is ns, 50 or more us, 1 or more ms.
    """
    if step >= 5e4:
        return "ns"
    if step >= 50:
        return "us"
    if step >= 1:
        return "ms"
    return "s"


def implausible_seconds(t: Any, *, samples: int | None = None, slow: bool = True) -> str | None:
    """Why time stamps in seconds cannot be an IMU recording's, or None when they can be.

    Parameters
    ----------
    t
        (K,) time stamps, s (absolute or from the first sample). Non-finite values
        are ignored.
    samples
        Samples in the whole record when ``t`` is its first part: the span is then
        judged as the median interval times ``samples - 1``.
    slow
        False leaves out the slow-and-long rule (for a unit the user named: a slow
        recording is possible, stamps beyond the year 5100 are not).

    Returns
    -------
    str or None
        The sentence that says why (quoting the statistic): a median interval above
        :data:`MAX_STEP_S` or (nonzero) below :data:`MIN_STEP_S`, a stamp beyond
        :data:`MAX_STAMP_S`, or a median interval of :data:`SLOW_STEP_S` or more over a
        span above :data:`SLOW_SPAN_S`; None else.
    """
    x = np.atleast_1d(as_float_array("t", t))
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    top = float(np.max(np.abs(x)))
    if top > MAX_STAMP_S:
        return f"time stamps reach {top:.4g}, beyond {MAX_STAMP_S:g} s (the year 5100)"
    if x.size < 2:
        return None
    step = median(np.diff(x))
    if step > MAX_STEP_S:
        return f"the median interval is {step:.4g} s, longer than {MAX_STEP_S:g} s"
    if 0 < step < MIN_STEP_S:
        return f"the median interval is {step:.4g} s, shorter than {MIN_STEP_S:g} s"
    span = float(x[-1] - x[0]) if samples is None else step * (max(samples, x.size) - 1)
    if slow and step >= SLOW_STEP_S and span > SLOW_SPAN_S:
        return (
            f"the median interval is {step:.4g} s over a span of {span:.4g} s "
            f"({span / 86400:.3g} days)"
        )
    return None


def likely_time_unit(stamps: Any, *, integer: bool) -> tuple[str, str]:
    """The unit time stamps most likely are in: ``"s"``, ``"ms"``, ``"us"`` or ``"ns"``.

    The one judgement of a time column's unit. Integer stamps are judged by their
    median step (:func:`_step_unit`: 20 kHz or slower in each unit). Floating-point
    stamps are seconds unless seconds are implausible (:func:`implausible_seconds`:
    float nanoseconds such as 1.7e18 or a 1e7 step, epoch milliseconds), and then
    judged by their step as integers are.

    Parameters
    ----------
    stamps
        (K,) time stamps in the file's own unit (absolute or relative).
    integer
        True when the column holds integers (written without a decimal point).

    Returns
    -------
    unit, reason
        The unit name and the reason in words (for the caller's message).
    """
    x = np.atleast_1d(as_float_array("stamps", stamps))
    x = x[np.isfinite(x)]
    d = np.diff(x)
    step = median(d)
    if integer:
        name = _step_unit(step) if math.isfinite(step) else "s"
        return name, f"integer stamps with median step {step:.6g}"
    why = implausible_seconds(x)
    if why is None:
        return "s", f"median step {step:.6g} s is plausible"
    name = _step_unit(step) if math.isfinite(step) else "ns"
    if name == "s":
        # a huge stamp with a small step: the largest unit that brings the stamps in range
        name = next(
            (u for u in ("ms", "us", "ns") if implausible_seconds(x * _TIME_SCALE[u]) is None),
            "ns",
        )
    return name, f"{why} if seconds; median step {step:.6g}"


def time_unit_doubt(stamps: Any, unit: str, *, integer: bool, slow: bool = True) -> str | None:
    """A sentence when stamps said (or assumed) to be in ``unit`` cannot be; else None.

    ``stamps`` (K,) in the file's own unit; ``unit`` one of s, ms, us, ns; ``slow`` as
    :func:`implausible_seconds` takes it. The sentence names the likely unit
    (:func:`likely_time_unit`); the caller adds the fix.
    """
    if unit not in _TIME_SCALE:
        raise BadInputError(f"unit must be one of {', '.join(_TIME_SCALE)}; got {unit!r}")
    x = np.atleast_1d(as_float_array("stamps", stamps))
    why = implausible_seconds(x * _TIME_SCALE[unit], slow=slow)
    if why is None:
        return None
    likely, _ = likely_time_unit(x, integer=integer)
    return f"the time stamps read as {unit}: {why}; they look like {likely}"


LARGEST_VALUE = 1e150
"""Sample magnitudes beyond this are no sensor's output in any unit: their squares overflow."""
