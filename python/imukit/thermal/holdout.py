"""Hold-out comparison: fit on part of a temperature run, compensate the rest,
against the per-axis cubic polynomial of temperature the autopilots fit.

The autopilots' fit (PX4 thermal calibration, ArduPilot INS_TCAL) is a plain
per-sample least-squares cubic of each axis against the temperature; PX4
clamps the temperature to its calibrated range, so both the extrapolated and
the clamped cubic are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray
from imukit.thermal.fit import ThermalFit, thermal


@dataclass(frozen=True)
class Holdout:
    """RMS (N,) of the compensated held-out samples, output units.

    Attributes
    ----------
    fit
        imukit's fit on the training samples.
    imukit_rms
        imukit's model (equal weight per band, clamped) on the held-out samples.
    cubic_rms
        the plain per-sample cubic of each axis, extrapolated.
    cubic_clamped_rms
        the same cubic with the temperature clamped to the training range.
    clamped
        Held-out samples outside the training range (flagged by imukit).
    held_out
        Number of held-out samples.
    """

    fit: ThermalFit
    imukit_rms: FloatArray
    cubic_rms: FloatArray
    cubic_clamped_rms: FloatArray
    clamped: int
    held_out: int


def holdout(
    t: FloatArray,
    temperature: FloatArray,
    z_out: FloatArray,
    train: npt.NDArray[np.bool_],
    *,
    kind: str,
    order: int = 3,
    temperature_unit: str = "degC",
) -> Holdout:
    """Fit imukit's model and the autopilots' cubic on ``train``, compare on the rest.

    Parameters
    ----------
    t, temperature
        (K,) time (s) and temperature (``temperature_unit``).
    z_out
        (K, N) outputs at rest, output units.
    train
        (K,) True for the samples to fit on; the others are compensated.
    """
    fit = thermal(
        t[train],
        temperature[train],
        z_out[train],
        kind=kind,
        order=order,
        temperature_unit=temperature_unit,
    )
    test = ~train
    model = fit.model
    out = model.compensate(z_out[test], temperature[test])
    # Compensated outputs of a gyroscope at rest are the constant input: judge
    # the scatter about the model's prediction, i.e. the output minus b(T).
    ours = z_out[test] - model.bias_at(temperature[test]).values
    ref = model.reference
    lo, hi = model.low, model.high
    cubic = np.empty(ours.shape)
    clamped = np.empty(ours.shape)
    x_train = temperature[train] - ref
    for i in range(z_out.shape[1]):
        c = np.polynomial.polynomial.polyfit(x_train, z_out[train, i], order)
        x = temperature[test] - ref
        cubic[:, i] = z_out[test, i] - np.polynomial.polynomial.polyval(x, c)
        xc = np.clip(temperature[test], lo, hi) - ref
        clamped[:, i] = z_out[test, i] - np.polynomial.polynomial.polyval(xc, c)

    def rms(a: FloatArray) -> FloatArray:
        return np.asarray(np.sqrt(np.mean(a**2, axis=0)))

    return Holdout(fit, rms(ours), rms(cubic), rms(clamped), out.clamped, int(test.sum()))
