"""Temperature in the simulator: profiles, temperature-dependent bias and
scale factor, a die that lags its thermometer, and the truth as JSON.

Profiles (all return a :class:`TemperatureProfile`, time in s, temperature in
deg C unless stated):

- :func:`warm_up`: power-on self-heating, ``T = T_end + (T_start - T_end) e^{-t/tau}``;
- :func:`chamber_cycle`: a chamber ramp up and back down with an uneven rate
  (``unevenness`` bends the ramp: slow at one end, fast at the other), ``cycles``
  times;
- :func:`soak_steps`: steps between temperature levels with dwells.

:func:`static_soak` simulates a sensor kind at rest in one pose through a
profile: ``z_out = M(T_die) z_in + b(T_die) + noise`` with ``T_die`` the
first-order response of the thermometer with time constant ``tau``;
:func:`gradient_truth` adds the thermal-gradient hysteresis (a slower package
state S: ``b = b(T_die) + c_g (T_die - S)``), so heating and cooling differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.errors import BadInputError
from imukit.thermal.dynamics import Dynamics
from imukit.thermal.model import ThermalModel, die_temperature


@dataclass(frozen=True)
class TemperatureProfile:
    """Thermometer temperature against time.

    Attributes
    ----------
    t
        (K,) time, s.
    temperature
        (K,) thermometer reading, deg C.
    name
        What the profile is (``"warm-up"``, ``"chamber cycle"``, ``"soak steps"``).
    """

    t: FloatArray
    temperature: FloatArray
    name: str


def _times(duration: float, rate: float) -> FloatArray:
    if not (duration > 0 and rate > 0):
        raise BadInputError(f"duration and rate must be > 0; got {duration} s, {rate} Hz")
    n = round(duration * rate)
    if n < 2:  # a profile is a change of temperature over time: two samples at least
        raise BadInputError(
            f"duration {duration:g} s at rate {rate:g} Hz gives {n} sample(s): a temperature "
            "profile needs two or more (a longer duration or a higher rate)"
        )
    return np.arange(n) / rate


def warm_up(
    duration: float = 1800.0,
    rate: float = 10.0,
    *,
    start: float = 20.0,
    end: float = 45.0,
    tau: float = 400.0,
) -> TemperatureProfile:
    """Power-on self-heating: exponential approach from ``start`` to ``end`` deg C."""
    t = _times(duration, rate)
    return TemperatureProfile(t, end + (start - end) * np.exp(-t / tau), "warm-up")


def chamber_cycle(
    duration: float = 3600.0,
    rate: float = 10.0,
    *,
    low: float = -20.0,
    high: float = 60.0,
    unevenness: float = 0.0,
    cycles: int = 1,
) -> TemperatureProfile:
    """A chamber ramp from ``low`` up to ``high`` and back, uneven in rate,
    ``cycles`` times in ``duration`` s.

    ``unevenness`` in [0, 1): 0 is a constant rate; larger values bend each
    leg as ``u^(1 + 3 unevenness)`` so the ramp is slow near ``low`` and fast
    near ``high`` (the case that biases a per-sample fit).
    """
    if not 0.0 <= unevenness < 1.0:
        raise BadInputError(f"unevenness must be in [0, 1); got {unevenness}")
    if not (isinstance(cycles, int) and cycles >= 1):
        raise BadInputError(f"cycles must be an integer >= 1; got {cycles!r}")
    t = _times(duration, rate)
    phase = (cycles * t / t[-1]) % 1.0 if t[-1] > 0 else t
    if t[-1] > 0:
        phase[-1] = 1.0
    u = 1.0 - np.abs(2.0 * phase - 1.0)  # 0 -> 1 -> 0, each cycle
    bent = u ** (1.0 + 3.0 * unevenness)
    return TemperatureProfile(t, low + (high - low) * bent, "chamber cycle")


def soak_steps(
    levels: tuple[float, ...] = (-10.0, 5.0, 20.0, 35.0, 50.0),
    *,
    dwell: float = 600.0,
    transition: float = 300.0,
    rate: float = 10.0,
) -> TemperatureProfile:
    """Soaks at ``levels`` (deg C), ``dwell`` s each, joined by linear ramps."""
    if len(levels) < 1:
        raise BadInputError("soak_steps needs at least one level")
    knots_t, knots_v = [0.0], [levels[0]]
    for k, level in enumerate(levels):
        if k > 0:
            knots_t.append(knots_t[-1] + transition)
            knots_v.append(level)
        knots_t.append(knots_t[-1] + dwell)
        knots_v.append(level)
    t = _times(knots_t[-1], rate)
    return TemperatureProfile(t, np.interp(t, knots_t, knots_v), "soak steps")


@dataclass(frozen=True)
class ThermalSoak:
    """One simulated static run through a temperature profile.

    Attributes
    ----------
    t, temperature
        (K,) time (s) and thermometer reading (deg C).
    die
        (K,) the die temperature the sensor actually felt.
    z_in
        (3,) the constant true input (gravity or the earth's rate), SI.
    z_out
        (K, N) the outputs, SI.
    truth
        The true :class:`ThermalModel` (its range covers the whole profile).
    sigma
        (N,) white-noise standard deviation per sample.
    """

    t: FloatArray
    temperature: FloatArray
    die: FloatArray
    z_in: FloatArray
    z_out: FloatArray
    truth: ThermalModel
    sigma: FloatArray

    def truth_dict(self) -> dict[str, Any]:
        """The truth as JSON-ready numbers: the polynomials, T_0, tau, noise."""
        m = self.truth
        return {
            "format": "imukit.thermal-truth",
            "version": 1,
            "equation": "z_out = M(T) z_in + b(T), T the die temperature"
            + ("" if m.dynamics is None else "; b adds c_g (T_die - S), S the slow state"),
            "kind": m.kind,
            "reference": m.reference,
            "temperature_unit": m.temperature_unit,
            "bias": m.bias.tolist(),
            "matrix": m.matrix.tolist(),
            "tau": m.tau,
            "dynamics": None if m.dynamics is None else m.dynamics.to_dict(),
            "z_in": self.z_in.tolist(),
            "sigma": self.sigma.tolist(),
        }


def truth_model(d: dict[str, Any]) -> ThermalModel:
    """The :class:`ThermalModel` of a truth written by :meth:`ThermalSoak.truth_dict`
    (one kind's object of ``imukit simulate thermal``'s truth JSON).
    """
    if not isinstance(d, dict) or d.get("format") != "imukit.thermal-truth":
        raise BadInputError("not an imukit.thermal-truth object")
    dyn = d.get("dynamics")
    return ThermalModel(
        np.asarray(d["bias"], dtype=np.float64),
        np.asarray(d["matrix"], dtype=np.float64),
        float(d["reference"]),
        -1e3,
        1e3,
        kind=str(d["kind"]),
        temperature_unit=str(d["temperature_unit"]),
        tau=d.get("tau"),
        dynamics=None if dyn is None else Dynamics.from_dict(dyn),
    )


def mems_truth(
    kind: str = "gyroscope",
    *,
    reference: float = 25.0,
    seed: int | None = 0,
    tau: float | None = None,
) -> ThermalModel:
    """Plausible MEMS temperature coefficients (random per seed).

    Gyroscope bias: b_0 ~ 5 mrad/s, drift ~ 2e-4 rad/s/K, curvature ~1e-6,
    cubic ~2e-8; accelerometer: b_0 ~ 0.05 m/s^2, drift ~ 1e-3 m/s^2/K; scale
    factor drift ~ 1e-4 /K (q = 1).
    """
    rng = np.random.default_rng(seed)
    big = 5e-3 if kind == "gyroscope" else 5e-2
    drift = 2e-4 if kind == "gyroscope" else 1e-3
    bias = np.stack(
        [
            rng.normal(0, big, 3),
            rng.normal(0, drift, 3),
            rng.normal(0, drift * 5e-3, 3),
            rng.normal(0, drift * 1e-4, 3),
        ]
    )
    m0 = np.eye(3) + rng.normal(0, 2e-3, (3, 3))
    m1 = np.diag(rng.normal(0, 1e-4, 3))
    return ThermalModel(bias, np.stack([m0, m1]), reference, -1e3, 1e3, kind=kind, tau=tau)


def gradient_truth(
    kind: str = "gyroscope",
    *,
    reference: float = 25.0,
    seed: int | None = 0,
    tau: float | None = 60.0,
    tau_slow: float = 900.0,
) -> ThermalModel:
    """:func:`mems_truth` with a thermal-gradient hysteresis: the die lags the
    thermometer (``tau`` s) and the bias also follows the gradient from the die to
    a slower package and board state (``tau_slow`` s, minutes to tens of minutes),
    ``b = b(T_die) + c_g (T_die - S)``, ``c_g`` about 0.15 of the linear drift
    (random per seed, either sign): a heating and a cooling sweep differ by
    ``2 c_g`` times the gradient (tens of K on a chamber ramp).
    """
    base = mems_truth(kind, reference=reference, seed=seed, tau=tau)
    rng = np.random.default_rng(None if seed is None else seed + 1000)
    drift = 2e-4 if kind == "gyroscope" else 1e-3
    c_g = 0.15 * drift * rng.choice([-1.0, 1.0], 3) * rng.uniform(0.5, 1.5, 3)
    return replace(base, dynamics=Dynamics(("gradient",), c_g[None, :], tau_slow=tau_slow))


def static_soak(
    profile: TemperatureProfile,
    truth: ThermalModel,
    z_in: Any,
    *,
    sigma: Any,
    seed: int | None = 0,
) -> ThermalSoak:
    """The outputs of ``truth`` at rest (constant ``z_in``, (3,)) through ``profile``.

    ``sigma`` is the white-noise std per sample (scalar or (N,)); the die
    follows the thermometer with the truth's ``tau`` (none: it is the thermometer).
    """
    rng = np.random.default_rng(seed)
    zin = np.asarray(z_in, dtype=np.float64)
    if zin.shape != (3,):
        raise BadInputError(f"z_in must be (3,); got {zin.shape}")
    t, temp = profile.t, profile.temperature
    k, n = t.size, truth.n_sensors
    sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (n,)).copy()
    if truth.dynamics is not None:
        die = truth.temperature_seen(temp, t)
        clean = truth.forward(np.broadcast_to(zin, (k, 3)), temp, t).values
    else:
        die = die_temperature(t, temp, truth.tau) if truth.tau else temp.copy()
        # The die temperature is computed here, so the map takes it as it is.
        clean = replace(truth, tau=None).forward(np.broadcast_to(zin, (k, 3)), die).values
    if math.isfinite(float(sig.sum())):
        clean = clean + rng.normal(size=(k, n)) * sig
    return ThermalSoak(t, temp, die, zin, clean, truth, sig)
