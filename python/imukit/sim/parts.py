"""Noise of real parts at their data-sheet levels, for studies under bias drift.

Each :class:`Part` holds what the maker publishes for one IMU: the white noise (angle /
velocity random walk, or the rate noise density) and the in-run bias stability (the
minimum of the Allan deviation). No data sheet below gives a rate random walk; it is set
so that its Allan line ``K sqrt(tau/3)`` meets the bias-stability floor at
``tau = 1000 s`` (as in the Allan plots of such parts), ``K = floor sqrt(3 / 1000)``.
The in-run bias stability becomes a first-order Gauss-Markov bias of correlation time
:data:`INSTABILITY_TIME_S` whose Allan deviation peaks at the published floor (the peak
is :data:`GAUSS_MARKOV_PEAK` times its std).

Data sheets (values as published):

- **Bosch BMI160** (consumer 6-axis; data sheet BST-BMI160-DS000, rev. 0.9, table 1 and
  2): gyroscope output noise 0.007 deg/s/sqrt(Hz), accelerometer noise density
  180 ug/sqrt(Hz). The data sheet gives no bias stability: 5 deg/h and 50 ug, the
  Allan floors imukit's MEMS preset uses (:mod:`imukit.sim.truth`), stand in. 16-bit
  outputs at +/-2000 deg/s and +/-16 g.
- **Analog Devices ADIS16470** (drone / industrial grade; data sheet rev. C, table 1):
  gyroscope in-run bias stability 8 deg/h, angle random walk 0.34 deg/sqrt(h);
  accelerometer in-run bias stability 13 ug, velocity random walk 0.037 m/s/sqrt(h).
  32-bit outputs (quantization negligible, not simulated).
- **Analog Devices ADIS16495-1** (tactical grade; data sheet rev. C, table 1):
  gyroscope in-run bias stability 0.8 deg/h, angle random walk 0.09 deg/sqrt(h);
  accelerometer in-run bias stability 3.2 ug, velocity random walk 0.008 m/s/sqrt(h).
  32-bit outputs. Its range is +/-125 deg/s: saturation is not simulated, so studies
  keep the turns below it (a 4 s minimum-jerk turn of 180 deg peaks at 84 deg/s).

The systematic errors (scale factors, misalignments, biases) are those of
:meth:`ImuTruth.mems` with the same seed, so the parts differ only in their noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.earth import STANDARD_GRAVITY
from imukit.models import CompositeModel, SensorModel
from imukit.noise.noise_file import NoiseFile, SensorNoise
from imukit.noise.terms import NoiseTerms, SlopeReadoffs
from imukit.sim.scenarios import HandheldResult, handheld
from imukit.sim.truth import (
    MEMS_ACCEL_INSTABILITY,
    MEMS_GYRO_INSTABILITY,
    ImuTruth,
    NoiseModel,
    SensorTruth,
)

GAUSS_MARKOV_PEAK = 0.6174
"""Peak of a first-order Gauss-Markov process's Allan deviation per unit std (at
``tau = 1.89 T``)."""

INSTABILITY_TIME_S = 100.0
"""Correlation time of the simulated bias instability, s (Allan floor near 190 s)."""

RANDOM_WALK_CROSSING_S = 1000.0
"""Averaging time where the rate random walk's Allan line meets the floor, s."""

_UG = 1e-6 * STANDARD_GRAVITY
_DEG_H = math.radians(1.0) / 3600.0
_ARW = math.radians(1.0) / 60.0  # 1 deg/sqrt(h) in rad/s/sqrt(Hz)
_VRW = 1.0 / 60.0  # 1 m/s/sqrt(h) in m/s^2/sqrt(Hz)


@dataclass(frozen=True)
class Part:
    """One IMU's published noise, SI.

    Attributes
    ----------
    name, grade, source
        Part number, class (consumer, drone-grade, tactical-grade), the data sheet.
    gyro_white, accel_white
        White noise density, rad/s/sqrt(Hz) and m/s^2/sqrt(Hz).
    gyro_floor, accel_floor
        In-run bias stability (Allan minimum), rad/s and m/s^2.
    gyro_quantum, accel_quantum
        Output step (rad/s, m/s^2); 0 for none.
    """

    name: str
    grade: str
    source: str
    gyro_white: float
    gyro_floor: float
    accel_white: float
    accel_floor: float
    gyro_quantum: float = 0.0
    accel_quantum: float = 0.0

    def noise(self, kind: str) -> NoiseModel:
        """The :class:`NoiseModel` of ``kind`` (``"accelerometer"`` or ``"gyroscope"``)."""
        white, floor = (
            (self.gyro_white, self.gyro_floor)
            if kind == "gyroscope"
            else (self.accel_white, self.accel_floor)
        )
        return NoiseModel(
            white_noise_density=white,
            bias_random_walk=floor * math.sqrt(3.0 / RANDOM_WALK_CROSSING_S),
            bias_instability_std=floor / GAUSS_MARKOV_PEAK,
            bias_instability_time_s=INSTABILITY_TIME_S,
        )

    def noise_file(self, rate_hz: float = 100.0) -> NoiseFile:
        """The noise file an ideal Allan fit of this part's output at ``rate_hz`` would
        give: for each sensor the white density (with the output step's ``q^2 / 12`` per
        sample, white too), the random walk and the Gauss-Markov term it is simulated
        with (no flicker term), SI.
        """
        sensors = {}
        for kind, unit, q in (
            ("gyroscope", "rad/s", self.gyro_quantum),
            ("accelerometer", "m/s^2", self.accel_quantum),
        ):
            m = self.noise(kind)
            white = math.sqrt(m.white_noise_density**2 + q * q / 12.0 / rate_hz)
            three = np.full(3, 1.0)
            zero, nan = 0.0 * three, np.full(3, np.nan)
            terms = NoiseTerms(
                quantization=zero,
                quantization_std=zero,
                noise_density=white * three,
                noise_density_std=zero,
                bias_instability=zero,
                bias_instability_std=zero,
                random_walk=m.bias_random_walk * three,
                random_walk_std=zero,
                ramp=zero,
                ramp_std=zero,
                gauss_markov_sigma=m.bias_instability_std * three,
                gauss_markov_sigma_std=zero,
                correlation_time=m.bias_instability_time_s * three,
                correlation_time_std=zero,
                readoff=SlopeReadoffs(nan, nan, nan),
                unit=unit,
                rate=rate_hz,
                chi2_reduced=three,
                tau_range=(0.01, 1e4),
            )
            sensors[kind] = SensorNoise(terms, ("x", "y", "z"))
        return NoiseFile(sensors, source=f"{self.name} data sheet")

    def truth(self, seed: int = 0, *, gyro_g_sensitivity: float = 0.0) -> ImuTruth:
        """An IMU with this part's noise and the MEMS preset's errors drawn with ``seed``
        (SI outputs on this part's output step; ``gyro_g_sensitivity`` as in
        :meth:`ImuTruth.mems`).
        """
        base = ImuTruth.mems(seed, gyro_g_sensitivity=gyro_g_sensitivity)

        def sensor(s: SensorTruth, quantum: float) -> SensorTruth:
            model = CompositeModel(s.model.cluster, [SensorModel(quantum=quantum)] * 3)
            return replace(s, model=model, noise=self.noise(s.kind))

        return ImuTruth(
            sensor(base.accelerometer, self.accel_quantum),
            sensor(base.gyroscope, self.gyro_quantum),
            name=self.name,
            seed=seed,
        )


PARTS: dict[str, Part] = {
    "BMI160": Part(
        "BMI160",
        "consumer",
        "Bosch Sensortec BMI160 data sheet BST-BMI160-DS000 rev. 0.9 (no bias stability given)",
        gyro_white=math.radians(0.007),
        gyro_floor=MEMS_GYRO_INSTABILITY,
        accel_white=180.0 * _UG,
        accel_floor=MEMS_ACCEL_INSTABILITY,
        gyro_quantum=math.radians(1.0 / 16.4),
        accel_quantum=STANDARD_GRAVITY / 2048.0,
    ),
    "ADIS16470": Part(
        "ADIS16470",
        "drone-grade",
        "Analog Devices ADIS16470 data sheet rev. C",
        gyro_white=0.34 * _ARW,
        gyro_floor=8.0 * _DEG_H,
        accel_white=0.037 * _VRW,
        accel_floor=13.0 * _UG,
    ),
    "ADIS16495": Part(
        "ADIS16495-1",
        "tactical-grade",
        "Analog Devices ADIS16495 data sheet rev. C (ADIS16495-1, +/-125 deg/s)",
        gyro_white=0.09 * _ARW,
        gyro_floor=0.8 * _DEG_H,
        accel_white=0.008 * _VRW,
        accel_floor=3.2 * _UG,
    ),
}
"""The three parts of the drift study (``benchmarks/bench_drift.py``)."""


@dataclass(frozen=True, eq=False)
class DriftSession:
    """A hand-held session with a wandering bias, and the truth of what a field
    calibration reports (docs/model.md section 4, "When the bias wanders").

    Attributes
    ----------
    run
        The session (:func:`imukit.sim.handheld` with the part's noise).
    accel_drift, gyro_drift
        (n, 3) the realised bias drift (random walk plus Gauss-Markov), output units.
    M_a, b_a, M_g, b_g, S_g
        The true parameters in the field calibration's frame (x along the
        accelerometer's x axis, y in its x-y plane): ``M_a`` (3, 3) lower triangular,
        ``M_g`` (3, 3), ``S_g`` (3, 3) output units per m/s^2, and the biases (3,) as
        imukit defines them under drift: the turn-on bias plus the drift's mean over
        the recording.
    """

    run: HandheldResult
    accel_drift: FloatArray
    gyro_drift: FloatArray
    M_a: FloatArray
    b_a: FloatArray
    M_g: FloatArray
    b_g: FloatArray
    S_g: FloatArray


def drift_session(
    part: Part, seed: int, *, gyro_g_sensitivity: float = 1e-4, **handheld_options: Any
) -> DriftSession:
    """Simulate a hand-held session of ``part`` (errors and noise drawn with ``seed``)
    keeping the realised drift; ``handheld_options`` go to :func:`imukit.sim.handheld`.
    """
    truth = part.truth(seed, gyro_g_sensitivity=gyro_g_sensitivity)
    quiet = ImuTruth(
        replace(truth.accelerometer, noise=NoiseModel()),
        replace(truth.gyroscope, noise=NoiseModel()),
    )
    geometry = handheld(quiet, seed=seed, **handheld_options)
    n = geometry.t.size
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    outputs = {}
    drifts = {}
    for kind, z in (("accelerometer", geometry.true_accel), ("gyroscope", geometry.true_gyro)):
        s: SensorTruth = getattr(truth, kind)
        white, drift = s.noise.sample_parts(geometry.rate_hz, n, 3, rng)
        outputs[kind] = s.output(
            z, rate_hz=geometry.rate_hz, specific_force=geometry.true_accel, noise=white + drift
        )
        drifts[kind] = drift * np.linalg.norm(s.model.cluster.M, axis=1)
    run = replace(geometry, truth=truth, accel=outputs["accelerometer"], gyro=outputs["gyroscope"])
    # M = L Q with L lower triangular (positive diagonal): the field frame is Q's.
    q1, r1 = np.linalg.qr(truth.accelerometer.model.cluster.M.T)
    d = np.diag(np.sign(np.diag(r1)))
    lower, q = r1.T @ d, d @ q1.T
    sg = truth.gyroscope.g_sensitivity
    return DriftSession(
        run=run,
        accel_drift=drifts["accelerometer"],
        gyro_drift=drifts["gyroscope"],
        M_a=lower,
        b_a=truth.accelerometer.model.cluster.b + drifts["accelerometer"].mean(axis=0),
        M_g=truth.gyroscope.model.cluster.M @ q.T,
        b_g=truth.gyroscope.model.cluster.b + drifts["gyroscope"].mean(axis=0),
        S_g=np.zeros((3, 3)) if sg is None else sg @ q.T,
    )
