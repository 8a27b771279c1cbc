"""The calibration Kalman filter with temperature: ``kalman(..., temperature=T)``
and ``KalmanCalibrator(thermal=True)`` against least squares, the coverage of
their intervals, chunking and stop/resume, priors in the model's layout, and the
calibration file.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from imukit.calibrate import UnobservableError, least_squares
from imukit.calibrate.kalman import KalmanCalibrator, kalman
from imukit.calibrate.kalman_thermal import KalmanThermalFit
from imukit.calibration_file import ImuCalibration, load_calibration
from imukit.thermal.model import ThermalModel
from imukit.thermal.record import ThermalRecord

G = 9.80665
SIGMA = 2e-3
DIRECTIONS = np.array(
    [
        [1, 0, 0],
        [-1, 0, 0],
        [0, 1, 0],
        [0, -1, 0],
        [0, 0, 1],
        [0, 0, -1],
        [1, 1, 0],
        [0, -1, 1],
        [-1, 0, -1],
    ],
    dtype=np.float64,
)


def truth_model(order: int = 2, scale_order: int = 1) -> ThermalModel:
    """An accelerometer temperature model with every term non-zero."""
    bias = np.zeros((order + 1, 3))
    bias[0] = [0.05, -0.03, 0.02]
    for k in range(1, order + 1):
        bias[k] = np.array([2e-3, -1e-3, 1.5e-3]) / 10.0 ** (k - 1) / k
    matrix = np.zeros((scale_order + 1, 3, 3))
    matrix[0] = np.eye(3) + np.array(
        [[0.01, 2e-3, -1e-3], [1e-3, -0.02, 3e-3], [-2e-3, 1e-3, 0.015]]
    )
    for a in range(1, scale_order + 1):
        matrix[a] = np.array([[1.0, 0.2, -0.1], [0.1, -1.5, 0.3], [-0.2, 0.1, 0.8]]) * 1e-4 / a
    return ThermalModel(bias, matrix, 20.0, -10.0, 50.0, kind="accelerometer")


def chamber(
    rng: np.random.Generator, model: ThermalModel, levels: int = 6, repeats: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Known inputs repeated at evenly spaced temperatures, equal samples per
    level: every temperature band least squares uses holds the same count, so
    its band weights are all exactly 1.
    """
    unit = DIRECTIONS / np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)
    temps = np.linspace(-10.0, 50.0, levels)
    z_in = np.tile(np.repeat(G * unit, repeats, axis=0), (levels, 1))
    temp = np.repeat(temps, unit.shape[0] * repeats)
    z_out = model.forward(z_in, temp).values + rng.normal(0.0, SIGMA, (z_in.shape[0], 3))
    return z_in, z_out, temp


def test_kalman_with_temperature_equals_least_squares() -> None:
    rng = np.random.default_rng(1)
    truth = truth_model()
    z_in, z_out, temp = chamber(rng, truth)
    ls = least_squares(z_in, z_out, temperature=temp, order=2, scale_order=1, reference=20.0)
    kf = kalman(z_in, z_out, sigma=SIGMA, temperature=temp, order=2, scale_order=1)
    assert isinstance(kf, KalmanThermalFit)
    assert kf.model.reference == ls.model.reference == 20.0  # the middle of the range
    assert (kf.model.low, kf.model.high) == (ls.model.low, ls.model.high)
    std = kf.model.std
    assert std is not None and ls.model.covariance is not None
    # Same estimate: the QR (filter) and normal-equation (least squares) routes
    # differ by rounding, far below a millionth of a std.
    np.testing.assert_array_less(np.abs(kf.model.params - ls.model.params), 1e-6 * std)
    # Same covariance, up to the noise: given to the filter, estimated by least
    # squares (sigma_hat), so sensor i's block scales by (sigma / sigma_hat_i)^2.
    n = 3
    per_sensor = np.r_[
        np.tile(np.arange(n), 3), np.repeat(np.arange(n), 3), np.repeat(np.arange(n), 3)
    ]
    scale = (SIGMA / ls.sigma)[per_sensor]
    assert kf.model.covariance is not None
    np.testing.assert_allclose(
        kf.model.covariance,
        ls.model.covariance * np.outer(scale, scale),
        rtol=1e-7,
        atol=1e-12 * float(np.max(np.abs(kf.model.covariance))),
    )
    # Residual figures of the same fit (white noise: about sigma per axis).
    np.testing.assert_allclose(kf.residual_rms, ls.residual_rms, rtol=1e-6)
    assert kf.weighting == "samples" and kf.n_samples == z_in.shape[0]


def test_95_percent_intervals_cover_the_truth() -> None:
    truth = truth_model(order=1, scale_order=1)
    inside = total = 0
    for seed in range(200):
        rng = np.random.default_rng(1000 + seed)
        z_in, z_out, temp = chamber(rng, truth, levels=4, repeats=1)
        fit = kalman(
            z_in, z_out, sigma=SIGMA, temperature=temp, order=1, scale_order=1, reference=20.0
        )
        std = fit.model.std
        assert std is not None
        inside += int(np.sum(np.abs(fit.model.params - truth.params) < 1.96 * std))
        total += truth.n_params
    assert 0.91 <= inside / total <= 0.98, inside / total


def test_chunked_and_resumed_calibrator_equals_one_call() -> None:
    rng = np.random.default_rng(3)
    z_in, z_out, temp = chamber(rng, truth_model())
    one = kalman(z_in, z_out, sigma=SIGMA, temperature=temp, order=2, scale_order=1)
    cal = KalmanCalibrator(sigma=SIGMA, thermal=True, order=2, scale_order=1, reference=20.0)
    cuts = [0, 17, 40, 41, z_in.shape[0]]
    for a, b in itertools.pairwise(cuts[:3]):
        cal.update(z_in[a:b], z_out[a:b], temperature=temp[a:b])
    saved = json.loads(json.dumps(cal.state(), allow_nan=False))
    resumed = KalmanCalibrator.from_state(saved)
    for a, b in itertools.pairwise(cuts[2:]):
        resumed.update(z_in[a:b], z_out[a:b], temperature=temp[a:b])
    got = resumed.result()
    assert isinstance(got, KalmanThermalFit)
    np.testing.assert_allclose(got.model.params, one.model.params, rtol=1e-12, atol=1e-15)
    assert got.model.covariance is not None and one.model.covariance is not None
    np.testing.assert_allclose(got.model.covariance, one.model.covariance, rtol=1e-10, atol=1e-20)
    assert (got.model.low, got.model.high) == (one.model.low, one.model.high)
    assert np.all(np.isnan(got.residual_rms))  # a stream keeps no samples


def test_a_prior_in_the_model_layout_carries_the_first_half() -> None:
    """The first half's model with its covariance as the prior of the second
    half gives the fit of all the data (information adds up), which checks the
    permutation between the filter's order and the model's layout.
    """
    rng = np.random.default_rng(4)
    z_in, z_out, temp = chamber(rng, truth_model(), levels=6, repeats=2)
    half = z_in.shape[0] // 2
    order = rng.permutation(z_in.shape[0])  # both halves see every temperature
    first, second = order[:half], order[half:]
    args: dict[str, Any] = {"sigma": SIGMA, "order": 2, "scale_order": 1, "reference": 20.0}
    a = kalman(z_in[first], z_out[first], temperature=temp[first], **args)
    both = kalman(z_in[second], z_out[second], temperature=temp[second], prior=a.model, **args)
    whole = kalman(z_in, z_out, temperature=temp, **args)
    std = whole.model.std
    assert std is not None
    np.testing.assert_array_less(np.abs(both.model.params - whole.model.params), 1e-6 * std)
    assert both.model.std is not None
    np.testing.assert_allclose(both.model.std, std, rtol=1e-6)


def test_the_result_goes_into_the_calibration_file(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    z_in, z_out, temp = chamber(rng, truth_model())
    fit = kalman(z_in, z_out, sigma=SIGMA, temperature=temp, order=2, scale_order=1)
    base = least_squares(z_in, z_out)
    cal = ImuCalibration(
        accelerometer=base, temperature={"accelerometer": ThermalRecord.from_fit(fit)}
    )
    path = tmp_path / "thermal.json"
    cal.save(path)
    back = load_calibration(path)
    assert back.temperature is not None
    model = back.temperature["accelerometer"].model
    np.testing.assert_allclose(model.params, fit.model.params, rtol=1e-15)
    assert back.temperature["accelerometer"].weighting == "samples"
    raw = z_out[:5]
    out = back.compensate(accel=raw, temperature=temp[:5])
    assert out.accelerometer is not None
    np.testing.assert_allclose(out.accelerometer, z_in[:5], atol=6 * SIGMA)


def test_temperature_arguments_are_checked() -> None:
    rng = np.random.default_rng(6)
    z_in, z_out, temp = chamber(rng, truth_model())
    with pytest.raises(ValueError, match="pass temperature="):
        KalmanCalibrator(sigma=SIGMA, n_sensors=3, thermal=True, reference=20.0).update(z_in, z_out)
    with pytest.raises(ValueError, match="thermal=True"):
        KalmanCalibrator(sigma=SIGMA, n_sensors=3).update(z_in, z_out, temperature=temp)
    with pytest.raises(ValueError, match="sensor_terms"):
        kalman(z_in, z_out, sigma=SIGMA, temperature=temp, sensor_terms=("k2",))
    with pytest.raises(ValueError, match="order must be an integer"):
        kalman(z_in, z_out, sigma=SIGMA, temperature=temp, order=-1)
    one_level = temp == temp[0]
    with pytest.raises(UnobservableError, match="temperatures"):
        kalman(z_in[one_level], z_out[one_level], sigma=SIGMA, temperature=temp[one_level], order=2)
