"""Compensation with a temperature model is the constant compensation's chain
with M and b replaced by M(T) and b(T): sensor-level terms and the
g-sensitivity included, in one core pass (lag and unit offset inside it).
"""

from __future__ import annotations

import math

import numpy as np

from imukit import CompositeModel
from imukit.calibrate import least_squares
from imukit.calibration.apply import compensate
from imukit.calibration.result import GSensitivity, ImuCalibration
from imukit.calibration.stream import apply_calibration
from imukit.calibration.temperature import ThermalRecord
from imukit.io import Recording
from imukit.thermal.apply import StreamState
from imukit.thermal.model import ThermalModel, die_temperature

G = 9.80665


def _lag_rounding(h: float, tau: float, y_max: float) -> float:
    """How far (model unit) the die temperatures of a stream cut into chunks can
    be from those of one pass, for steps of ``h`` s and ``|T|, |T_die| <=
    y_max / 2``: the core runs the lag's recurrence ``y_k = d_k y_(k-1) + c_k``
    (``d = exp(-h / tau)``) by a scan over runs of 128 samples from where a
    chunk starts, so the same sums in another order. Each rounding (at most
    ``eps y_max``) reaches later samples multiplied by the decays, which sum to
    at most ``1 / (1 - d)``; the scan rounds at most 9.5 times a step, the
    sample-by-sample chain twice (``scan_tolerance`` in
    ``crates/imukit-core/src/thermal/block_tests.rs``)."""
    total = 1.0 / (1.0 - math.exp(-h / tau))
    return 12.0 * float(np.finfo(float).eps) * y_max * (total + 1.0)


def _record(model: ThermalModel) -> ThermalRecord:
    nan = np.full(model.n_sensors, math.nan)
    return ThermalRecord(
        model=model,
        sigma=nan,
        residual_rms=nan,
        residual_worst=nan,
        band_residual_rms=nan,
        band_residual_worst=nan,
        tau_std=None,
        hysteresis_difference=nan,
        hysteresis_std=nan,
        undetermined=(),
        notes=(),
        n_samples=0,
    )


def _calibrations() -> tuple[ImuCalibration, ImuCalibration]:
    """An accelerometer with asymmetry and nonlinearity, a gyroscope with a
    g-sensitivity; the same file with temperature models whose temperature
    terms are all zero (b cubic, M linear).
    """
    rng = np.random.default_rng(0)
    unit = rng.normal(size=(200, 3))
    z_in = G * unit / np.linalg.norm(unit, axis=1, keepdims=True) * rng.uniform(0.3, 2.0, (200, 1))
    m = np.eye(3) * 1000.0 + rng.normal(0.0, 5.0, (3, 3))
    b = np.array([12.0, -7.0, 3.0])
    raw = z_in @ m.T + b + 0.02 * (z_in @ m.T) ** 2 * 1e-3 + 0.5 * np.abs(z_in @ m.T) * 4e-3
    raw += rng.normal(0.0, 0.05, raw.shape)
    accel = least_squares(z_in, raw, sensor_terms=("asymmetry", "k2", "k3"), output_unit="counts")
    assert accel.applies_sensor_terms
    w_in = rng.normal(0.0, 1.0, (200, 3))
    gyro = least_squares(w_in, w_in @ (np.eye(3) * 1.01).T + 0.01, kind="gyroscope")
    s_g = GSensitivity(S=np.full((3, 3), 1e-4) + np.eye(3) * 3e-4, output_unit="rad/s")
    plain = ImuCalibration(accelerometer=accel, gyroscope=gyro, g_sensitivity=s_g)

    def flat(c: object, order: int = 3) -> ThermalModel:
        cal = plain[c]  # type: ignore[index]
        bias = np.zeros((order + 1, 3))
        bias[0] = cal.b
        matrix = np.zeros((2, 3, 3))
        matrix[0] = cal.M
        return ThermalModel(bias, matrix, 20.0, 0.0, 40.0, kind=str(c))

    thermal = ImuCalibration(
        accelerometer=accel,
        gyroscope=gyro,
        g_sensitivity=s_g,
        temperature={
            "accelerometer": _record(flat("accelerometer")),
            "gyroscope": _record(flat("gyroscope")),
        },
    )
    return plain, thermal


def test_zero_temperature_terms_give_the_constant_compensation() -> None:
    plain, thermal = _calibrations()
    rng = np.random.default_rng(1)
    k = 5000
    composite: CompositeModel = plain.accelerometer.composite  # type: ignore[union-attr]
    a_true = rng.normal(0.0, 12.0, (k, 3))
    raw_a = composite.output(a_true)
    raw_g = rng.normal(0.0, 1.0, (k, 3))
    temp = rng.uniform(-20.0, 60.0, k)  # a third outside the range: clamped, flagged
    want = compensate(plain, accel=raw_a, gyro=raw_g)
    got = compensate(thermal, accel=raw_a, gyro=raw_g, temperature=temp)
    assert want.accelerometer is not None and got.accelerometer is not None
    assert want.gyroscope is not None and got.gyroscope is not None
    # The same chain: only the 3x3 inverse differs (adjugate against the SVD
    # pseudo-inverse), at rounding: 1e-12 of the magnitude.
    scale_a = float(np.max(np.abs(want.accelerometer)))
    np.testing.assert_allclose(got.accelerometer, want.accelerometer, rtol=0, atol=1e-12 * scale_a)
    scale_g = float(np.max(np.abs(want.gyroscope)))
    np.testing.assert_allclose(got.gyroscope, want.gyroscope, rtol=0, atol=1e-12 * scale_g)
    # The sensor-level terms matter here: leaving them out is far off.
    assert plain.accelerometer is not None
    linear = plain.accelerometer.cluster.compensate(raw_a)
    assert np.max(np.abs(linear - want.accelerometer)) > 1e6 * 1e-12 * scale_a
    flags = got.temperature_flags["accelerometer"]
    np.testing.assert_array_equal(flags, np.sign(temp - 40.0) * (temp > 40.0) - (temp < 0.0))


def test_the_recording_path_in_kelvin_is_the_same_pass() -> None:
    plain, thermal = _calibrations()
    rng = np.random.default_rng(2)
    k = 300
    raw_a = plain.accelerometer.composite.output(rng.normal(0.0, 9.0, (k, 3)))  # type: ignore[union-attr]
    raw_g = rng.normal(0.0, 1.0, (k, 3))
    temp_c = np.linspace(5.0, 35.0, k)
    rec = Recording(
        t=np.arange(k, dtype=np.float64) * 0.01,
        accel=raw_a,
        gyro=raw_g,
        temperature=temp_c + 273.15,
        units={"t": "s", "accel": "counts", "gyro": "rad/s", "temperature": "K"},
    )
    out = apply_calibration(thermal, rec)
    want = compensate(plain, accel=raw_a, gyro=raw_g)
    assert out.accel is not None and want.accelerometer is not None
    scale = float(np.max(np.abs(want.accelerometer)))
    np.testing.assert_allclose(out.accel, want.accelerometer, rtol=0, atol=1e-12 * scale)


def test_a_lagged_model_in_chunks_equals_the_lag_filter_then_compensation() -> None:
    rng = np.random.default_rng(3)
    bias = np.array([[0.1, -0.2, 0.3], [1e-3, 2e-3, -1e-3]])
    matrix = np.stack([np.eye(3) * 1.01, np.eye(3) * 1e-4])
    model = ThermalModel(bias, matrix, 20.0, 0.0, 40.0, kind="gyroscope", tau=30.0)
    k = 2000
    t = np.arange(k) * 0.1
    temp = 10.0 + 20.0 * np.sin(t / 40.0)
    raw = rng.normal(0.0, 1.0, (k, 3))
    die = die_temperature(t, temp, 30.0)
    from dataclasses import replace

    want = replace(model, tau=None).compensate(raw, die)
    one = model.compensate(raw, temp, t)
    np.testing.assert_allclose(one.values, want.values, rtol=0, atol=1e-12)
    cal = ImuCalibration(
        gyroscope=least_squares(
            rng.normal(size=(50, 3)), rng.normal(size=(50, 3)), kind="gyroscope"
        ),
        temperature={"gyroscope": _record(model)},
    )
    state = StreamState()
    parts = [
        compensate(cal, gyro=raw[a:b], temperature=temp[a:b], t=t[a:b], state=state).gyroscope
        for a, b in ((0, 700), (700, 701), (701, k))
    ]
    # chunks agree with one pass to the roundings of the lag's recurrence
    # (its runs start at each cut), times how far z_in moves per kelvin
    # (twice the slope of a 1 mK shift: the model is smooth on that scale)
    per_kelvin = np.max(np.abs(model.compensate(raw, temp + 1e-3, t).values - one.values)) / 1e-3
    atol = 2.0 * per_kelvin * _lag_rounding(0.1, 30.0, 2.0 * 30.0)
    np.testing.assert_allclose(np.concatenate(parts), one.values, rtol=0, atol=atol)  # type: ignore[arg-type]


def test_a_stream_in_chunks_is_the_whole_recording_and_each_chunks_units_are_held() -> None:
    # the units are checked on the first chunk and a chunk in the same units is
    # converted without a second check: chunk by chunk equals the whole (lag
    # carried, to the roundings of its recurrence; deg/s outputs converted from
    # the recording's rad/s); a chunk in other units is checked again and refused
    import pytest

    from imukit.calibration.match import CalibrationMismatchError
    from imukit.calibration.stream import apply_chunks

    rng = np.random.default_rng(4)
    bias = np.array([[0.5, -1.0, 2.0], [1e-2, 2e-2, -1e-2], [1e-4, 0.0, 2e-4]])
    matrix = np.stack([np.eye(3) * 1.01, np.eye(3) * 1e-4])
    model = ThermalModel(bias, matrix, 20.0, 0.0, 40.0, kind="gyroscope", tau=30.0)
    w = rng.normal(size=(50, 3))
    gyro = least_squares(w, w * 57.3 + 0.1, kind="gyroscope", output_unit="deg/s")
    cal = ImuCalibration(gyroscope=gyro, temperature={"gyroscope": _record(model)})
    k = 3000
    t = np.arange(k) * 0.01
    units = {"t": "s", "gyro": "rad/s", "temperature": "K"}
    rec = Recording(
        t=t,
        gyro=rng.normal(0.0, 0.5, (k, 3)),
        temperature=283.15 + 25.0 * np.sin(t / 5.0),
        units=units,
    )

    def chunk(a: int, b: int, units: dict[str, str] = units) -> Recording:
        assert rec.gyro is not None and rec.temperature is not None
        return Recording(
            t=t[a:b], gyro=rec.gyro[a:b], temperature=rec.temperature[a:b], units=units
        )

    whole = apply_calibration(cal, rec)
    cuts = [(0, 1000), (1000, 1001), (1001, k)]
    parts = [out for out, _ in apply_chunks(cal, iter([chunk(a, b) for a, b in cuts]))]
    assert whole.gyro is not None and rec.gyro is not None
    direct = compensate(
        cal, gyro=np.degrees(rec.gyro), temperature=rec.temperature, t=t, kelvin=True
    )
    np.testing.assert_allclose(whole.gyro, direct.gyroscope, rtol=1e-13, atol=1e-15)  # type: ignore[arg-type]
    # chunk by chunk agrees with the whole to the roundings of the lag's
    # recurrence (its runs start at each cut), times how far the output moves
    # per kelvin (twice the slope of a 1 mK shift)
    warmer = apply_calibration(
        cal, Recording(t=t, gyro=rec.gyro, temperature=rec.temperature + 1e-3, units=units)
    )
    assert warmer.gyro is not None
    per_kelvin = float(np.max(np.abs(warmer.gyro - whole.gyro))) / 1e-3
    atol = 2.0 * per_kelvin * _lag_rounding(0.01, 30.0, 2.0 * 35.0)
    np.testing.assert_allclose(
        np.concatenate([p.gyro for p in parts]), whole.gyro, rtol=0, atol=atol
    )  # type: ignore[misc]
    flags = np.concatenate([p.extra["gyroscope_temperature_flag"] for p in parts])
    np.testing.assert_array_equal(flags, whole.extra["gyroscope_temperature_flag"])
    counts = dict(units, gyro="counts")
    stream = apply_chunks(cal, iter([chunk(0, 1000), chunk(1000, k, counts)]))
    next(stream)
    with pytest.raises(CalibrationMismatchError, match="deg/s"):
        next(stream)
