"""``imukit calibrate thermal-sessions --kind magnetometer``: the hard iron b(T) and the
soft iron M(T) from magnetometer calibrations made at several temperatures, combined by
their covariances as the other kinds' are, written to the file's temperature block and
applied through it.

Simulated truth: hand-held sessions (:func:`imukit.sim.magnetic.handheld_magnetometer`,
what ``imukit simulate handheld --magnetometer`` writes) at five temperatures, with a
magnetometer whose hard and soft iron move linearly with temperature; each session is
calibrated through the sphere (``magnetometer``, with its covariance). The fitted slopes
must lie within their reported std of the truth, and the file applied at a session's
temperature must give the field's norm where the constant calibration does not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2
from typer.testing import CliRunner

from imukit import sim
from imukit.calibrate import magnetometer
from imukit.calibration.apply import compensate
from imukit.calibration.file import load_calibration, save_calibration
from imukit.calibration.result import ImuCalibration
from imukit.cli import app
from imukit.sim.magnetic import MagnetometerTruth, handheld_magnetometer, simulate_magnetometer

runner = CliRunner()
TEMPS = np.array([-10.0, 5.0, 20.0, 35.0, 50.0])
"""The sessions' temperatures, degC (T_0 = 20, their middle)."""
B1 = np.array([0.06, -0.04, 0.03]) * 1e-6
"""The hard iron's slope, T/degC (3.6 uT over the range: 24 of its session stds)."""
S1 = np.array([[3.0, 1.0, -0.5], [1.0, -2.0, 0.8], [-0.5, 0.8, 1.5]]) * 1e-4
"""The soft iron's slope, 1/degC (symmetric; 1.8 % over the range)."""
NORM_UT = 50.0


def _truth(base: MagnetometerTruth, temp: float) -> MagnetometerTruth:
    dt = temp - 20.0
    return MagnetometerTruth(
        base.soft_iron + S1 * dt, base.hard_iron + B1 * dt, base.misalignment, base.noise
    )


@pytest.fixture(scope="module")
def sessions(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    d = tmp_path_factory.mktemp("magsessions")
    base = MagnetometerTruth.draw(np.random.default_rng(7))
    paths, raw = [], []
    for s, temp in enumerate(TEMPS):
        run = sim.handheld(sim.ImuTruth.mems(seed=s), 20, seed=s)
        ms = handheld_magnetometer(run, seed=s, rate_hz=50.0, truth=_truth(base, temp))
        cal = magnetometer(ms.mag, unit="uT", t=ms.t, field_norm=NORM_UT)
        assert cal.mode == "full"
        p = d / f"session{s}.json"
        save_calibration(ImuCalibration(magnetometer=cal), p)
        paths.append(p)
        raw.append(ms)
    out = d / "thermal.json"
    res = runner.invoke(
        app,
        [
            "calibrate", "thermal-sessions", *map(str, paths), "--kind", "magnetometer",
            "--temperatures", ",".join(f"{x:g}" for x in TEMPS), "-o", str(out),
        ],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    return {"dir": d, "paths": paths, "out": out, "output": res.output, "raw": raw, "base": base}


def test_the_slopes_of_hard_and_soft_iron_lie_within_their_std(sessions: dict) -> None:
    cal = load_calibration(sessions["out"])
    assert cal.temperature is not None and cal.magnetometer is not None
    m = cal.temperature["magnetometer"].model
    assert m.kind == "magnetometer" and m.reference == pytest.approx(20.0)
    std = m.std
    assert std is not None
    n = 3
    z_b = (m.bias[1] - B1) / std[n : 2 * n]
    nb = n * (m.bias_order + 1)
    got = m.matrix[1]
    s_m = std[nb + 3 * n : nb + 6 * n].reshape(3, 3)
    upper = np.triu_indices(3)
    z_m = (got[upper] - S1[upper]) / s_m[upper]
    # 9 independent parameters: each within 3.5 std (all 9 inside with p = 0.996), and
    # M_1 symmetric as the model is (m_ij and m_ji are one entry)
    assert np.all(np.abs(z_b) < 3.5), z_b
    assert np.all(np.abs(z_m) < 3.5), z_m
    np.testing.assert_allclose(got, got.T, atol=1e-3 * float(np.abs(S1).max()))
    # the sessions scatter about the model as their covariances say: 5 sessions x 9
    # parameters - 2 x 9 polynomial coefficients = 27 dof
    assert "for 27 dof" in sessions["output"]
    value = float(sessions["output"].split("chi2 ")[1].split(" for")[0])
    assert value < chi2.ppf(0.999, 27)
    # the constant part is the truth at T_0 (the symmetric soft iron of the sphere frame)
    t0 = _truth(sessions["base"], 20.0)
    np.testing.assert_allclose(m.matrix[0], t0.soft_iron, atol=5e-3)
    np.testing.assert_allclose(m.bias[0], t0.hard_iron, atol=0.1e-6)
    # the file's magnetometer block is the model at T_0
    np.testing.assert_allclose(cal.magnetometer.M, m.matrix[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(cal.magnetometer.b, m.bias[0], rtol=0, atol=1e-15)


def test_the_file_applied_at_each_temperature_gives_the_field_norm(sessions: dict) -> None:
    cal = load_calibration(sessions["out"])
    constant = load_calibration(sessions["paths"][2])  # the session at T_0
    for temp, ms in zip(TEMPS, sessions["raw"], strict=True):
        ok = ~ms.disturbed
        raw = ms.mag[ok] * 1e-6
        h = compensate(cal, mag=raw, temperature=np.full(len(raw), temp)).magnetometer
        norm = np.linalg.norm(h, axis=1) / (NORM_UT * 1e-6)
        # the noise (0.15 uT on 50 uT per axis: 0.3 % per sample) averages out in the median
        assert abs(np.median(norm) - 1) < 2e-3
        flat = np.linalg.norm(constant.magnetometer.compensate(raw), axis=1) / (NORM_UT * 1e-6)
        if abs(temp - 20.0) >= 30.0:  # 30 degC off T_0: the hard iron alone moved 2 uT
            assert np.std(flat) > 1.5 * np.std(norm)


def test_store_keeps_the_magnetometer_temperature_model(sessions: dict, tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'cal.sqlite'}"
    res = runner.invoke(
        app, ["store", "add", str(sessions["out"]), "--serial", "SN-T", "--store", url]
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["store", "show", "SN-T", "--store", url, "--max-age", "none"])
    assert res.exit_code == 0, res.output
    # the fitted range of the sessions, -10 to 50 degC, in K
    assert "magnetometer" in res.output and "263.1-323.1 K" in res.output
    back = tmp_path / "back.json"
    res = runner.invoke(app, ["store", "export", "SN-T", "-o", str(back), "--store", url])
    assert res.exit_code == 0, res.output
    assert back.read_bytes() == sessions["out"].read_bytes()


def test_a_session_without_a_magnetometer_or_without_the_sphere_is_refused(
    sessions: dict, tmp_path: Path
) -> None:
    from imukit.calibrate import calibrate_field

    run = sim.handheld(sim.ImuTruth.mems(seed=9), 12, seed=9)
    imu = tmp_path / "imu.json"
    save_calibration(calibrate_field(run.t, run.accel, run.gyro).to_file(), imu)
    out = tmp_path / "refused.json"
    paths = [str(p) for p in sessions["paths"]]
    args = ["calibrate", "thermal-sessions", "--kind", "magnetometer", "-o", str(out)]
    res = runner.invoke(app, [*args, *paths[:2], str(imu), "--temperatures", "0,10,20"])
    assert res.exit_code == 2 and "no magnetometer block in" in res.output, res.output
    assert not out.exists() and "Traceback" not in res.output
    # a level turn (a car, a boat) does not determine M: no M(T) from it, said (exit 1)
    rng = np.random.default_rng(3)
    t = np.arange(2000) * 0.02
    turn = Rotation.from_euler("z", 0.4 * t[:, None])
    ms = simulate_magnetometer(turn, t, MagnetometerTruth.draw(rng), rng)
    planar = magnetometer(ms.mag, unit="uT", t=t, field_norm=NORM_UT)
    assert planar.mode == "level-turns"
    flat = tmp_path / "flat.json"
    save_calibration(ImuCalibration(magnetometer=planar), flat)
    res = runner.invoke(app, [*args, *paths[:2], str(flat), "--temperatures", "0,10,20"])
    assert res.exit_code == 1 and "does not determine the soft iron M" in res.output, res.output
    assert not out.exists() and "Traceback" not in res.output
