"""Re-zeroing the bias from a new rest (issue 12): the shift is recovered within
its reported std, the temperature terms and M are kept, the accelerometer only
along the gravity directions of the poses, the provenance records it."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from imukit.calibrate import Calibration, thermal
from imukit.calibration.file import load_calibration, save_calibration
from imukit.calibration.result import ImuCalibration
from imukit.calibration.rezero import rezero
from imukit.calibration.temperature import ThermalRecord
from imukit.cli import app
from imukit.cli.calibrate_thermal import reference_covariance
from imukit.sim.thermal import chamber_cycle, mems_truth, static_soak
from imukit.thermal import ThermalModel

EARTH_RATE = np.array([0.0, 4.0e-5, 5.0e-5])
SIGMA = 2e-4
Z95 = 1.959964


def _thermal_gyro(seed: int) -> tuple[ImuCalibration, ThermalModel]:
    """A gyroscope calibration with temperature terms fitted on a simulated chamber
    cycle, and the truth it was fitted on."""
    truth = mems_truth("gyroscope", reference=25.0, seed=seed)
    profile = chamber_cycle(1500.0, 4.0, low=0.0, high=50.0, unevenness=0.3)
    run = static_soak(profile, truth, EARTH_RATE, sigma=SIGMA, seed=seed + 1000)
    fit = thermal(run.t, run.temperature, run.z_out, kind="gyroscope", reference=25.0)
    m = fit.model
    base = Calibration(
        np.asarray(m.matrix[0]),
        np.asarray(m.bias[0]),
        reference_covariance(m),
        np.zeros((0, 3)),
        fit.sigma,
        fit.n_samples,
        math.nan,
        kind="gyroscope",
        method="thermal-static",
    )
    cal = ImuCalibration(gyroscope=base, temperature={"gyroscope": ThermalRecord.from_fit(fit)})
    return cal, truth


def _rest(truth: ThermalModel, shift: np.ndarray, temp: float, n: int, seed: int) -> np.ndarray:
    """Gyro outputs at rest, same pose, at ``temp`` deg C, the bias moved by ``shift``."""
    moved = replace(truth, bias=truth.bias + np.vstack([shift, np.zeros((3, 3))]))
    z = moved.forward(np.tile(EARTH_RATE, (n, 1)), np.full(n, temp)).values
    return z + SIGMA * np.random.default_rng(seed).standard_normal((n, 3))


def test_gyro_shift_is_recovered_within_its_std_and_the_temperature_terms_kept() -> None:
    zs = []
    for seed in range(60):
        cal, truth = _thermal_gyro(seed)
        shift = np.random.default_rng(seed).normal(0.0, 2e-3, 3)
        temp = 40.0  # away from T_0 = 25: the temperature terms' uncertainty counts
        n = 2000
        res = rezero(
            cal,
            gyro=_rest(truth, shift, temp, n, seed + 5000),
            temperature=np.full(n, temp),
            earth_rate=0.0,  # same pose as the fit: the earth's rate cancels
        )
        s = res.kinds["gyroscope"]
        # the truth's b_0 as the fit sees it at this pose (c_0 = b_0 + M_0 z_in)
        old_c0 = cal.gyroscope.b if cal.gyroscope is not None else None
        assert old_c0 is not None
        true_new = truth.bias[0] + truth.matrix[0] @ EARTH_RATE + shift
        zs.append((s.new_bias - true_new) / s.std)
        old = cal.temperature["gyroscope"].model  # type: ignore[index]
        new = res.calibration.temperature["gyroscope"].model  # type: ignore[index]
        np.testing.assert_array_equal(new.bias[1:], old.bias[1:])
        np.testing.assert_array_equal(new.matrix, old.matrix)
        np.testing.assert_array_equal(new.bias[0], s.new_bias)
        assert res.calibration.gyroscope is not None
        np.testing.assert_array_equal(res.calibration.gyroscope.b, s.new_bias)
        np.testing.assert_array_equal(res.calibration.gyroscope.M, cal.gyroscope.M)
        assert s.determined.shape == (3, 3)
    z = np.abs(np.array(zs))
    cover = float(np.mean(z < Z95))
    # 180 z-scores: the 95 % intervals cover 95 % within binomial scatter
    assert 0.90 <= cover <= 0.99, cover
    assert z.max() < 4.5


def test_gyro_std_counts_the_temperature_terms_and_the_earth_rate() -> None:
    cal, truth = _thermal_gyro(3)
    n = 2000
    rest = _rest(truth, np.zeros(3), 25.0, n, 1)
    at_t0 = rezero(cal, gyro=rest, temperature=np.full(n, 25.0), earth_rate=0.0)
    # at T_0 only the rest's noise counts: sigma / sqrt(n)
    np.testing.assert_allclose(at_t0.kinds["gyroscope"].std, SIGMA / math.sqrt(n), rtol=0.1)
    far = rezero(cal, gyro=rest, temperature=np.full(n, 45.0), earth_rate=0.0)
    assert np.all(far.kinds["gyroscope"].std > at_t0.kinds["gyroscope"].std)
    earth = rezero(cal, gyro=rest, temperature=np.full(n, 25.0))
    np.testing.assert_allclose(
        earth.kinds["gyroscope"].std,
        np.sqrt((SIGMA**2 / n) + 7.292115e-5**2 / 3),
        rtol=0.05,
    )
    with pytest.raises(ValueError, match="no temperature"):
        rezero(cal, gyro=rest)


def _accel_cal(seed: int) -> tuple[ImuCalibration, np.ndarray, np.ndarray]:
    """A constant accelerometer calibration whose M is off from the truth by a
    draw from its own covariance; returns it, the true M and b."""
    rng = np.random.default_rng(seed)
    m_true = np.eye(3) + rng.normal(0.0, 5e-3, (3, 3))
    b_true = rng.normal(0.0, 0.05, 3)
    sd_m, sd_b = 2e-4, 1e-3
    cov = np.diag(np.tile([sd_m**2, sd_m**2, sd_m**2, sd_b**2], 3))
    m_est = m_true + rng.normal(0.0, sd_m, (3, 3))
    b_est = b_true + rng.normal(0.0, sd_b, 3)
    c = Calibration(m_est, b_est, cov, np.zeros((0, 3)), np.full(3, 0.01), 100, 1.0)
    return ImuCalibration(accelerometer=c), m_true, b_true


def _poses(k: int, rng: np.random.Generator) -> np.ndarray:
    u = rng.normal(size=(k, 3))
    return 9.80665 * u / np.linalg.norm(u, axis=1, keepdims=True)


def test_accel_one_pose_moves_the_bias_only_along_gravity_within_its_std() -> None:
    zs = []
    for seed in range(80):
        rng = np.random.default_rng(seed)
        cal, m_true, b_true = _accel_cal(seed)
        shift = rng.normal(0.0, 0.03, 3)
        g = _poses(1, rng)[0]
        n = 1500
        raw = (m_true @ g + b_true + shift) + 0.01 * rng.standard_normal((n, 3))
        res = rezero(cal, accel=raw, intervals=[[0, n]])
        s = res.kinds["accelerometer"]
        assert s.determined.shape == (1, 3)
        d = s.determined[0]
        # the determined direction is the one gravity was felt in (M g)
        felt = m_true @ g
        assert abs(abs(d @ felt) / np.linalg.norm(felt) - 1.0) < 1e-3
        # across it the old bias is kept exactly
        old = cal["accelerometer"].b
        across = (s.new_bias - old) - d * (d @ (s.new_bias - old))
        np.testing.assert_allclose(across, 0.0, atol=1e-12)
        # along it: the true new bias, within the std of that component
        sd = math.sqrt(d @ s.covariance @ d)
        zs.append(float(d @ (s.new_bias - (b_true + shift))) / sd)
        assert any("tilt" in note for note in s.notes)
    z = np.abs(np.array(zs))
    assert 0.88 <= float(np.mean(z < Z95)) <= 0.995
    assert z.max() < 4.5


def _spread_poses(rng: np.random.Generator) -> np.ndarray:
    """Four poses, the axes up and one down, turned by a random rotation."""
    from scipy.spatial.transform import Rotation

    rot = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    axes = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]])
    return 9.80665 * axes @ rot.T


def test_accel_three_poses_recover_the_whole_shift_within_its_std() -> None:
    zs = []
    for seed in range(80):
        rng = np.random.default_rng(seed)
        cal, m_true, b_true = _accel_cal(seed)
        shift = rng.normal(0.0, 0.03, 3)
        n = 1000
        parts = [
            (m_true @ g + b_true + shift) + 0.01 * rng.standard_normal((n, 3))
            for g in _spread_poses(rng)
        ]
        raw = np.vstack(parts)
        res = rezero(cal, accel=raw, intervals=[[k * n, (k + 1) * n] for k in range(4)])
        s = res.kinds["accelerometer"]
        assert s.determined.shape == (3, 3)
        err = s.new_bias - (b_true + shift)
        # Mahalanobis distance: chi2 with 3 dof
        zs.append(float(err @ np.linalg.solve(s.covariance, err)))
    from scipy.stats import chi2

    inside = float(np.mean(np.array(zs) < chi2.ppf(0.95, 3)))
    assert 0.88 <= inside <= 0.995, inside


def _write_rest(path: Path, t: np.ndarray, gyro: np.ndarray, temp: np.ndarray) -> None:
    table = np.column_stack([t, gyro, temp])
    np.savetxt(
        path, table, delimiter=",", header="t,gx,gy,gz,temperature", comments="", fmt="%.17g"
    )


def test_cli_rezero_writes_the_new_bias_and_records_it(tmp_path: Path) -> None:
    cal, truth = _thermal_gyro(7)
    path = tmp_path / "cal.json"
    save_calibration(cal, path)
    shift = np.array([1e-3, -2e-3, 5e-4])
    n = 1000
    rest = _rest(truth, shift, 30.0, n, 3)
    rest_csv = tmp_path / "rest.csv"
    _write_rest(rest_csv, np.arange(n) / 100.0, rest, np.full(n, 30.0))
    out = tmp_path / "new.json"
    res = CliRunner().invoke(app, ["rezero", str(path), str(rest_csv), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "gyroscope: 1 rest" in res.output and "rad/s" in res.output
    new = load_calibration(out)
    assert new.gyroscope is not None and cal.gyroscope is not None
    np.testing.assert_allclose(
        new.gyroscope.b - cal.gyroscope.b, shift, atol=4 * SIGMA / math.sqrt(n) + 1e-4
    )
    info = new.gyroscope.provenance.method_info["rezero"]
    assert len(info) == 1 and info[0]["source"] == "rest.csv" and len(info[0]["input_sha256"]) == 64
    data = json.loads(out.read_text())
    assert data["requires"] == ["temperature"]
    assert new.temperature is not None
    np.testing.assert_array_equal(
        new.temperature["gyroscope"].model.bias[1:],
        cal.temperature["gyroscope"].model.bias[1:],  # type: ignore[index]
    )
    # twice: the history keeps both
    out2 = tmp_path / "new2.json"
    res = CliRunner().invoke(app, ["rezero", str(out), str(rest_csv), "-o", str(out2)])
    assert res.exit_code == 0, res.output
    g2 = load_calibration(out2).gyroscope
    assert g2 is not None and len(g2.provenance.method_info["rezero"]) == 2


def test_accel_redundant_covariance_through_m_is_the_exact_derivative() -> None:
    """N = 4 (M is 4 x 3): the new bias's covariance from M's is J Sigma_M J^T with J the
    derivative of the new bias in M, here taken by central differences of the whole
    rezero. The shift lies off the range of M (the parity space): the term that the
    square-M derivative leaves out is then of the size |r| / |a| (2e-3 here; the old
    code was off by 4e-6 relative). What remains is the turn of the undetermined
    direction with M, second order in the shift within the range of M (zero here)."""
    rng = np.random.default_rng(4)
    n = 4
    m = np.vstack([np.eye(3), np.ones((1, 3)) / math.sqrt(3.0)]) + rng.normal(0, 5e-3, (n, 3))
    b = rng.normal(0.0, 0.05, n)
    sd_m = 1e-3
    per_sensor = [sd_m**2, sd_m**2, sd_m**2, 0.0]  # [m_i1, m_i2, m_i3, b_i] per sensor
    cov = np.diag(np.tile(per_sensor, n))
    c = Calibration(m, b, cov, np.zeros((0, n)), np.full(n, 0.01), 100, 1.0)
    poses = _spread_poses(rng)
    k = 400
    parity = np.linalg.svd(m)[0][:, 3]  # the direction of R^4 off the range of M
    shift = 0.02 * parity
    noise = 1e-9 * rng.standard_normal((len(poses) * k, n))  # negligible beside sd_m
    raw = np.vstack([np.tile(m @ g + b + shift, (k, 1)) for g in poses]) + noise
    rests = [[j * k, (j + 1) * k] for j in range(len(poses))]

    def new_bias(mat: np.ndarray) -> np.ndarray:
        cal = ImuCalibration(accelerometer=replace(c, M=mat))
        return rezero(cal, accel=raw, intervals=rests).kinds["accelerometer"].new_bias

    got = rezero(ImuCalibration(accelerometer=c), accel=raw, intervals=rests).kinds["accelerometer"]
    eps = 1e-6
    jac = np.empty((n, n * 3))
    for i in range(n):
        for j in range(3):
            e = np.zeros((n, 3))
            e[i, j] = eps
            jac[:, 3 * i + j] = (new_bias(m + e) - new_bias(m - e)) / (2 * eps)
    expected = sd_m**2 * jac @ jac.T
    # central differences with eps = 1e-6 on entries of size 1: truncation ~1e-12,
    # rounding ~1e-16 / 1e-6 = 1e-10 of the derivative; the rest noise adds ~1e-22
    err = np.max(np.abs(got.covariance - expected)) / np.max(np.abs(expected))
    assert err < 1e-8, err


def _dynamic_gyro() -> tuple[ImuCalibration, ThermalModel]:
    """A gyroscope calibration whose temperature model has a lag and a gradient term
    (what ``calibrate thermal --model lag+gradient`` fits), on a simulated chamber cycle
    with gradient hysteresis, and the truth."""
    from imukit.sim.thermal import gradient_truth
    from imukit.thermal.dynamics_fit import fit_dynamics

    truth = gradient_truth("gyroscope", reference=25.0, seed=4, tau=30.0, tau_slow=300.0)
    profile = chamber_cycle(2400.0, 1.0, low=0.0, high=50.0, cycles=2)
    run = static_soak(profile, truth, EARTH_RATE, sigma=SIGMA, seed=11)
    fit = fit_dynamics(
        run.t, run.temperature, run.z_out, kind="gyroscope", order=2, lag=True,
        terms=("gradient",), reference=25.0,
    )  # fmt: skip
    m = fit.model
    assert m.dynamics is not None and m.covariance is not None
    base = Calibration(
        np.asarray(m.matrix[0]), np.asarray(m.bias[0]), reference_covariance(m),
        np.zeros((0, 3)), fit.sigma, fit.n_samples, math.nan, kind="gyroscope",
        method="thermal-static",
    )  # fmt: skip
    cal = ImuCalibration(gyroscope=base, temperature={"gyroscope": ThermalRecord.from_fit(fit)})
    return cal, truth


def test_rezero_carries_the_dynamic_terms_and_moves_only_the_offset(tmp_path: Path) -> None:
    """A model with dynamic terms (lag + gradient) is re-zeroed, not refused: the terms
    are kept, the shift is recovered within its std from a rest that is still warming
    (the gradient term nonzero there), and the compensation of a fresh soak by the new
    model differs from the old one's by M(T)^+ (b_0' - b_0) alone."""
    from imukit.calibration.apply import compensate

    cal, truth = _dynamic_gyro()
    shift = np.array([1.5e-3, -1e-3, 2e-3])
    # the rest: a slow warm-up of 10 K, the gradient to the package state nonzero
    n = 3000
    t = np.arange(n) / 5.0
    temp = 30.0 + 10.0 * (1.0 - np.exp(-t / 200.0))
    moved = replace(truth, bias=truth.bias + np.vstack([shift, np.zeros((3, 3))]))
    rng = np.random.default_rng(12)
    rest = moved.forward(np.tile(EARTH_RATE, (n, 1)), temp, t).values
    rest = rest + SIGMA * rng.standard_normal((n, 3))
    old_model = cal.temperature["gyroscope"].model  # type: ignore[index]
    assert old_model.dynamics is not None
    gradient = old_model.dynamics.regressors(old_model.states(temp, t))
    assert np.max(np.abs(gradient)) > 1.0  # K: the term matters at this rest
    res = rezero(cal, gyro=rest, t=t, temperature=temp, earth_rate=0.0)
    s = res.kinds["gyroscope"]
    assert cal.gyroscope is not None
    # the fitted model's own b_0 absorbed the same earth rate (same pose): the shift shows
    assert np.all(np.abs(s.shift - shift) < 5 * s.std + 2e-4), (s.shift, shift, s.std)
    new_model = res.calibration.temperature["gyroscope"].model  # type: ignore[index]
    assert new_model.dynamics == old_model.dynamics and new_model.tau == old_model.tau
    np.testing.assert_array_equal(new_model.bias[1:], old_model.bias[1:])
    np.testing.assert_array_equal(new_model.matrix, old_model.matrix)
    assert new_model.covariance is not None and new_model.covariance.shape == (
        old_model.covariance.shape  # type: ignore[union-attr]
    )
    # the dynamic coefficients' uncertainty counts in the new bias's
    assert np.all(np.isfinite(s.std)) and np.all(s.std > 0)
    # a fresh soak, through the file: the two compensations differ by the offset only
    save_calibration(res.calibration, tmp_path / "new.json")
    new = load_calibration(tmp_path / "new.json")
    soak = static_soak(chamber_cycle(1200.0, 2.0, low=5.0, high=45.0), truth, EARTH_RATE,
                       sigma=SIGMA, seed=13)  # fmt: skip
    old_w = compensate(cal, gyro=soak.z_out, temperature=soak.temperature, t=soak.t).gyroscope
    new_w = compensate(new, gyro=soak.z_out, temperature=soak.temperature, t=soak.t).gyroscope
    assert old_w is not None and new_w is not None
    mats = old_model.matrix_at(soak.temperature, soak.t).values
    expected = np.einsum("kij,j->ki", np.linalg.pinv(mats), s.new_bias - s.old_bias)
    np.testing.assert_allclose(old_w - new_w, expected, rtol=0, atol=1e-12)


def test_cli_rezero_takes_a_model_with_dynamic_terms(tmp_path: Path) -> None:
    """``imukit rezero`` on a calibration with lag + gradient terms: exit 0, the terms in
    the file written (it refused them with exit 1 before)."""
    cal, truth = _dynamic_gyro()
    path = tmp_path / "cal.json"
    save_calibration(cal, path)
    n = 1000
    t, temp = np.arange(n) / 100.0, np.full(n, 30.0)
    moved = replace(truth, bias=truth.bias + np.vstack([[1e-3, 0.0, -1e-3], np.zeros((3, 3))]))
    rest = moved.forward(np.tile(EARTH_RATE, (n, 1)), temp, t).values
    rest = rest + SIGMA * np.random.default_rng(5).standard_normal((n, 3))
    rest_csv = tmp_path / "rest.csv"
    _write_rest(rest_csv, t, rest, temp)
    out = tmp_path / "new.json"
    res = CliRunner().invoke(app, ["rezero", str(path), str(rest_csv), "-o", str(out)])
    assert res.exit_code == 0, res.output
    model = load_calibration(out).temperature["gyroscope"].model  # type: ignore[index]
    assert model.dynamics is not None and model.dynamics.terms == ("gradient",)


def test_cli_rezero_without_temperature_offers_its_columns_flag(tmp_path: Path) -> None:
    """A rest without a temperature column for a calibration with temperature terms: exit
    2, the message naming both ways in, the column and ``--columns`` (rezero takes it; the
    check of the running command's flags missed every sub-command under typer's own click)."""
    cal, truth = _thermal_gyro(3)
    path = tmp_path / "cal.json"
    save_calibration(cal, path)
    n = 500
    rest = _rest(truth, np.zeros(3), 30.0, n, 4)
    bare = tmp_path / "bare.csv"
    np.savetxt(bare, np.column_stack([np.arange(n) / 100.0, rest]), delimiter=",",
               header="t,gx,gy,gz", comments="", fmt="%.17g")  # fmt: skip
    res = CliRunner().invoke(app, ["rezero", str(path), str(bare), "-o", str(tmp_path / "n.json")])
    assert res.exit_code == 2, res.output
    assert "give a temperature column in the recording (or --columns with a temp role)" in (
        res.output
    )
    assert not (tmp_path / "n.json").exists()


def _accel_dynamic(cal: ImuCalibration, b0: np.ndarray, c_g: np.ndarray) -> ImuCalibration:
    """``cal`` with an accelerometer model of a gradient term (coefficients ``c_g``,
    m/s^2 per K of die-to-package gradient, package 300 s), b_0 = ``b0``, b_1 = 1e-3 per
    K, M its constant M; the covariance in the model's layout (b_0, b_1, M_0, c_g): the
    old b_0 and M_0 as uncertain as :func:`_accel_cal` drew them, b_1 and c_g nearly exact.
    """
    from imukit.thermal.dynamics import Dynamics

    acc = cal["accelerometer"]
    var = np.r_[np.full(3, 1e-6), np.full(3, 1e-14), np.full(9, 4e-8), np.full(3, 1e-14)]
    model = ThermalModel(
        np.vstack([b0, np.full(3, 1e-3)]),
        acc.M[None],
        25.0,
        0.0,
        60.0,
        kind="accelerometer",
        covariance=np.diag(var),
        dynamics=Dynamics(("gradient",), c_g[None, :], tau_slow=300.0),
    )
    nan3 = np.full(3, np.nan)
    rec = ThermalRecord(model, nan3, nan3, nan3, nan3, nan3, None, nan3, nan3, (), (), 1)
    return replace(cal, temperature={"accelerometer": rec})


def test_accel_rezero_takes_off_the_gradient_term_at_warming_rests() -> None:
    """An accelerometer model with a gradient term, rests in four poses while the sensor
    warms (the gradient to the slow state nonzero at every rest): the whole shift is
    recovered within its std; the same calibration with the term's coefficients set
    to zero misses it by far more (the term is what the rest's bias holds besides b_0)."""
    from scipy.stats import chi2

    inside = []
    c_g = np.array([4e-3, -3e-3, 5e-3])
    for seed in range(12):
        rng = np.random.default_rng(seed)
        cal, m_true, b_true = _accel_cal(seed)
        b_old = cal["accelerometer"].b
        shift = rng.normal(0.0, 0.03, 3)
        truth_cal = _accel_dynamic(cal, b_true + shift, c_g)
        truth = replace(truth_cal.temperature["accelerometer"].model, matrix=m_true[None])  # type: ignore[index]
        n = 800
        t = np.arange(4 * n) / 10.0
        temp = 30.0 + 15.0 * (1.0 - np.exp(-t / 100.0))
        z_in = np.repeat(_spread_poses(rng), n, axis=0)
        raw = truth.forward(z_in, temp, t).values + 0.01 * rng.standard_normal((4 * n, 3))
        spans = [[k * n, (k + 1) * n] for k in range(4)]
        options = {"t": t, "temperature": temp, "intervals": spans}
        with_term = rezero(_accel_dynamic(cal, b_old, c_g), accel=raw, **options)
        without = rezero(_accel_dynamic(cal, b_old, np.zeros(3)), accel=raw, **options)
        s = with_term.kinds["accelerometer"]
        err = s.new_bias - (b_true + shift)
        inside.append(float(err @ np.linalg.solve(s.covariance, err)))
        miss = without.kinds["accelerometer"].new_bias - (b_true + shift)
        assert np.linalg.norm(miss) > 5 * np.linalg.norm(err), (miss, err)
    assert float(np.mean(np.array(inside) < chi2.ppf(0.99, 3))) >= 10 / 12, inside
