"""Benchmark rows of the foundation issue: cluster compensation against the
memory-bandwidth limit (a numpy copy of the same array), and the sensor model's
elementwise map on 1e7 samples against the same maps written in numpy: the
forward map against a numpy forward pipeline, the inverse against a numpy inverse
(cell centre, bias, Newton on the cubic, dead zone), like with like."""

from __future__ import annotations

import numpy as np

from imukit import ClusterModel, SensorModel
from imukit.models import geometry
from timing import best_of

K = 10_000_000


def _numpy_sensor(m: SensorModel, x: np.ndarray) -> np.ndarray:
    d = m.dead_zone
    u = np.where(np.abs(x) <= d, 0.0, x - d * np.sign(x))
    g = np.where(u >= 0, 1 + m.scale_factor + m.asymmetry / 2, 1 + m.scale_factor - m.asymmetry / 2)
    w = np.clip(u * (g + u * (m.k2 + u * m.k3)) + m.bias, -m.saturation, m.saturation)
    return m.quantum * np.round(w / m.quantum)


def _numpy_sensor_inverse(m: SensorModel, y: np.ndarray, iterations: int = 6) -> np.ndarray:
    v = m.quantum * np.round(y / m.quantum) - m.bias
    g = np.where(v >= 0, 1 + m.scale_factor + m.asymmetry / 2, 1 + m.scale_factor - m.asymmetry / 2)
    u = v / g
    for _ in range(iterations):  # Newton on g u + k2 u^2 + k3 u^3 = v (quadratic convergence)
        u = u - (u * (g + u * (m.k2 + u * m.k3)) - v) / (g + u * (2 * m.k2 + 3 * m.k3 * u))
    out: np.ndarray = np.where(u == 0, 0.0, u + m.dead_zone * np.sign(u))
    return out


def rows() -> list[dict[str, object]]:
    rng = np.random.default_rng(0)
    # Separate functions, so each 240 MB input is freed before the next.
    return _compensate_rows(rng) + _sensor_rows(rng)


def _compensate_rows(rng: np.random.Generator) -> list[dict[str, object]]:
    cluster = ClusterModel.from_errors(
        [0.01, -0.02, 0.005], 1e-3 * (1 - np.eye(3)), [0.1, 0.2, 0.3], gain=208.8
    )
    z_c = rng.normal(size=(K, 3)) * 2000.0
    z_f = np.asfortranarray(z_c)
    out = []
    for name, z in (("C-ordered", z_c), ("Fortran-ordered", z_f)):
        t_imukit = best_of(lambda z=z: cluster.compensate(z))
        t_copy = best_of(lambda z=z: z.copy(order="K"))
        out.append(
            {
                "figure": f"ClusterModel.compensate 1e7x3 {name} vs numpy copy",
                "imukit": t_imukit,
                "reference": t_copy,
                "ratio": t_imukit / t_copy,
                "unit": "s (ratio = imukit/copy)",
                "target": "ratio <= 3",
            }
        )
    redundant = ClusterModel.from_axes(geometry.dodecahedron(), gain=100.0)
    z6 = rng.normal(size=(K, 6))
    t_imukit = best_of(lambda: redundant.compensate(z6), 3)
    t_copy = best_of(lambda: z6.copy(), 3)
    out.append(
        {
            "figure": "ClusterModel.compensate 1e7x6 (dodecahedron) vs numpy copy",
            "imukit": t_imukit,
            "reference": t_copy,
            "ratio": t_imukit / t_copy,
            "unit": "s (ratio = imukit/copy)",
            "target": "(informative)",
        }
    )
    return out


def _sensor_rows(rng: np.random.Generator) -> list[dict[str, object]]:
    out = []
    sensor = SensorModel(
        bias=0.1,
        scale_factor=0.01,
        asymmetry=1e-3,
        k2=1e-4,
        k3=-1e-6,
        dead_zone=1e-3,
        quantum=1e-3,
        saturation=150.0,
    )
    x = rng.normal(size=K) * 20
    y = sensor.output(x)
    np.testing.assert_allclose(y, _numpy_sensor(sensor, x), atol=1e-3 * 1.0001)
    ok = ~sensor.ambiguous(y)
    np.testing.assert_allclose(
        sensor.input(y)[ok], _numpy_sensor_inverse(sensor, y)[ok], rtol=1e-12, atol=1e-12
    )
    for label, fn, ref, what in (
        (
            "SensorModel.output 1e7 samples",
            lambda: sensor.output(x),
            lambda: _numpy_sensor(sensor, x),
            "numpy forward pipeline",
        ),
        (
            "SensorModel.input 1e7 samples",
            lambda: sensor.input(y),
            lambda: _numpy_sensor_inverse(sensor, y),
            "numpy inverse (Newton, 6 steps)",
        ),
    ):
        t_imukit = best_of(fn, 3)
        t_np = best_of(ref, 3)
        out.append(
            {
                "figure": f"{label} vs {what}",
                "imukit": t_imukit,
                "reference": t_np,
                "ratio": t_imukit / t_np,
                "unit": "s (ratio = imukit/numpy)",
                "target": "imukit well under 1 s",
            }
        )
    return out
