"""Properties of the simulator (imukit.sim): exact known inputs, noise statistics,
determinism, orientation sets, files."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs
from scipy.spatial.transform import Rotation

from imukit import ClusterModel, CompositeModel, SensorModel, sim
from imukit.earth import EARTH_RATE, earth_rate_enu, normal_gravity
from imukit.sim import noise, orientations
from imukit.sim.truth import ImuTruth, NoiseModel, SensorTruth

LAT, H = 48.1, 520.0


def _ideal_with(noise_a: NoiseModel, noise_g: NoiseModel, gain: float = 1.0) -> ImuTruth:
    model = CompositeModel(ClusterModel(gain * np.eye(3)), [SensorModel()] * 3)
    return ImuTruth(
        SensorTruth("accelerometer", model, noise_a), SensorTruth("gyroscope", model, noise_g)
    )


# Determinism -----------------------------------------------------------------


def test_same_seed_same_run_other_seed_other_run() -> None:
    truth = ImuTruth.mems(seed=3)
    a = sim.handheld(truth, 4, seed=7)
    b = sim.handheld(ImuTruth.mems(seed=3), 4, seed=7)
    c = sim.handheld(truth, 4, seed=8)
    assert ImuTruth.mems(seed=3) == truth
    assert np.array_equal(a.accel, b.accel) and np.array_equal(a.gyro, b.gyro)
    assert np.array_equal(a.orientations.as_quat(), b.orientations.as_quat())
    assert not np.array_equal(a.accel, c.accel)
    assert ImuTruth.mems(seed=4) != truth
    t1 = sim.tumble(truth, 30, seed=5)
    t2 = sim.tumble(truth, 30, seed=5)
    assert np.array_equal(t1.orientations.as_quat(), t2.orientations.as_quat())
    assert np.array_equal(t1.gyro, t2.gyro)


# Exact known inputs from an error-free, noiseless truth ----------------------


@pytest.mark.parametrize("positions", [6, 12, 24, 17])
def test_ideal_tumble_gives_the_known_inputs_exactly(positions: int) -> None:
    run = sim.tumble(ImuTruth.ideal(), positions, latitude=LAT, height=H, seed=2)
    g = normal_gravity(LAT, H)
    mats = run.orientations.as_matrix()
    assert len(mats) == positions
    # independent reference: R^T applied with matrices, not with Rotation.apply
    want_f = np.einsum("pji,j->pi", mats, np.array([0.0, 0.0, g]))
    want_w = np.einsum("pji,j->pi", mats, earth_rate_enu(LAT))
    assert np.array_equal(run.accel, run.true_accel)
    assert np.array_equal(run.gyro, run.true_gyro)
    np.testing.assert_allclose(np.linalg.norm(run.accel, axis=1), g, rtol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(run.gyro, axis=1), EARTH_RATE, rtol=1e-12)
    np.testing.assert_allclose(run.accel_mean, want_f, atol=1e-13)
    np.testing.assert_allclose(run.gyro_mean, want_w, atol=1e-18)
    np.testing.assert_allclose(run.accel, want_f[run.position], atol=1e-13)


def test_ideal_handheld_rests_see_gravity_and_earth_rate() -> None:
    run = sim.handheld(ImuTruth.ideal(), 6, latitude=LAT, height=H, seed=1)
    g = normal_gravity(LAT, H)
    assert run.rests.shape == (7, 2) and run.rotations.shape == (6, 2)
    assert run.static.sum() == sum(b - a for a, b in run.rests)
    rest = run.static
    np.testing.assert_allclose(np.linalg.norm(run.accel, axis=1), g, rtol=1e-14)
    mats = run.orientations.as_matrix()
    idx = np.searchsorted(run.rests[:, 0], np.flatnonzero(rest), side="right") - 1
    want_w = np.einsum("kji,j->ki", mats[idx], earth_rate_enu(LAT))
    np.testing.assert_allclose(run.gyro[rest], want_w, atol=1e-18)
    # the initial rest is level (z up) and rests tile the series with the rotations
    np.testing.assert_allclose(run.accel[: run.rests[0, 1]] - [0.0, 0.0, g], 0.0, atol=1e-13)
    bounds = np.sort(np.concatenate([run.rests, run.rotations]), axis=0)
    assert bounds[0, 0] == 0 and bounds[-1, 1] == run.t.size
    assert np.array_equal(bounds[1:, 0], bounds[:-1, 1])


def test_minimum_jerk_profile_and_rates_vanish_at_both_ends() -> None:
    u = np.linspace(0.0, 1.0, 2001)
    s, ds = sim.minimum_jerk(u)
    assert s[0] == 0.0 and s[-1] == 1.0 and ds[0] == 0.0 and ds[-1] == 0.0
    # ds is the derivative of s: compare with central differences (error O(h^2))
    np.testing.assert_allclose(np.gradient(s, u)[1:-1], ds[1:-1], atol=1e-5)
    run = sim.handheld(ImuTruth.ideal(), 3, seed=4)
    body = run.true_gyro - run.orientations[0].inv().apply(earth_rate_enu(45.0))
    first = run.rotations[0, 0]
    assert np.linalg.norm(body[first]) < 1e-15  # rotation starts at rest


def _integrate(run: sim.HandheldResult, j: int, earth_turn: bool = True) -> Rotation:
    """Body orientation at the start of rest j + 1 from the gyro, starting at rest j.

    ENU turns with the Earth at the constant rate omega_ie, so the attitude
    obeys R' = R [w_ib]x - [omega_ie]x R, whose solution is
    R(t) = Exp(-omega_ie t) R(0) B(t) with B' = B [w_ib]x: integrate B from the
    gyro alone (trapezoid increments), then apply the Earth's turn exactly.
    """
    a, b = run.rotations[j]
    dt = 1.0 / run.rate_hz
    body = Rotation.identity()
    for k in range(a - 1, b):  # from the last sample of rest j to the first of rest j + 1
        body = body * Rotation.from_rotvec(0.5 * (run.gyro[k] + run.gyro[k + 1]) * dt)
    earth = Rotation.from_rotvec(-run.environment.earth_rate_enu * (b - a + 1) * dt)
    return (earth if earth_turn else Rotation.identity()) * run.orientations[j] * body


def test_integrating_the_gyro_turns_one_rest_gravity_into_the_next() -> None:
    run = sim.handheld(ImuTruth.ideal(), 5, rate_hz=400.0, rotation_s=1.5, seed=11)
    g = run.environment.g
    assert np.all(np.linalg.norm(run.rotvecs, axis=1) > 0.3)  # real rotations
    for j in range(len(run.rotations)):
        r = _integrate(run, j)
        start, stop = run.rests[j + 1]
        seen = run.accel[start:stop].mean(axis=0) / g  # measured gravity direction
        predicted = r.inv().apply([0.0, 0.0, 1.0])
        # Error budget: the trapezoid error on the minimum-jerk rate is O(dt^4)
        # (s'' = 0 at both ends); the body-rate axis turns slowly through the Earth
        # term, whose coning error per step is <= dt^3 |w x w'| / 12 with
        # |w'| <= |w| Omega for that part: T dt^2 |w|^2 Omega / 12 in all. Allow 3x.
        a, b = run.rotations[j]
        w_max = np.linalg.norm(run.gyro[a:b], axis=1).max()
        t_rot = (b - a) / run.rate_hz
        tol = 3 * t_rot * (1 / run.rate_hz) ** 2 * w_max**2 * EARTH_RATE / 12 + 1e-12
        angle = math.atan2(np.linalg.norm(np.cross(seen, predicted)), seen @ predicted)
        assert angle < tol
        # and the whole attitude matches, not only gravity
        assert (r.inv() * run.orientations[j + 1]).magnitude() < tol
    # ignoring the Earth's turn leaves an error of Omega T ~ 1.1e-4 rad: the test can fail
    naive = _integrate(run, 0, earth_turn=False)
    assert (naive.inv() * run.orientations[1]).magnitude() > 5e-5


def test_ideal_rate_table_known_rates() -> None:
    rates = np.radians([-150.0, 30.0])
    axes = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    run = sim.rate_table(ImuTruth.ideal(), rates, axes, latitude=LAT, duration_s=2.0)
    assert np.array_equal(run.table_rates, np.tile(rates, 2))
    g = normal_gravity(LAT, 0.0)
    w_ie = earth_rate_enu(LAT)
    for s, (a, b) in enumerate(run.ranges):
        axis, rate = run.axes[s], run.table_rates[s]
        np.testing.assert_allclose(run.accel[a:b], np.tile(g * axis, (b - a, 1)), atol=1e-12)
        earth = run.gyro[a:b] - rate * axis
        # what is left is the Earth rate: full magnitude, constant vertical part
        np.testing.assert_allclose(np.linalg.norm(earth, axis=1), EARTH_RATE, rtol=1e-9)
        np.testing.assert_allclose(earth @ axis, w_ie[2], atol=1e-15)
        np.testing.assert_allclose(run.gyro_mean[s], run.angular_rate[s], atol=1e-15)


# Noise -----------------------------------------------------------------------


def test_white_noise_std_matches_density() -> None:
    rng = np.random.default_rng(0)
    n, rate, d = 200_000, 250.0, 3e-3
    x = noise.white(d, rate, n, 2, rng)
    # the relative std of a sample std is 1/sqrt(2n); allow 5 of them
    np.testing.assert_allclose(x.std(axis=0), d * math.sqrt(rate), rtol=5 / math.sqrt(2 * n))
    assert np.all(np.abs(x.mean(axis=0)) < 5 * d * math.sqrt(rate) / math.sqrt(n))


def test_random_walk_steps_and_growth() -> None:
    rng = np.random.default_rng(1)
    k, rate = 2e-4, 100.0
    x = noise.random_walk(k, rate, 400, 4000, rng)
    steps = np.diff(x, axis=0).ravel()
    np.testing.assert_allclose(steps.std(), k / math.sqrt(rate), rtol=5 / math.sqrt(2 * steps.size))
    # variance after n steps is n K^2 / rate; across 4000 independent channels the
    # relative std of a variance estimate is sqrt(2/4000)
    np.testing.assert_allclose(x[-1].var(), 400 * k**2 / rate, rtol=5 * math.sqrt(2 / 4000))


def test_gauss_markov_is_stationary_with_its_correlation_time() -> None:
    rng = np.random.default_rng(2)
    sigma, tau, rate, ch = 0.3, 0.5, 100.0, 4000
    x = noise.gauss_markov(sigma, tau, rate, 300, ch, rng)
    tol = 5 * math.sqrt(2 / ch)
    np.testing.assert_allclose(x[0].var(), sigma**2, rtol=tol)
    np.testing.assert_allclose(x[-1].var(), sigma**2, rtol=tol)
    lag = round(tau * rate)  # correlation exp(-1) at one correlation time
    rho = np.corrcoef(x[100], x[100 + lag])[0, 1]
    # std of a correlation estimate ~ (1 - rho^2)/sqrt(ch)
    assert abs(rho - math.exp(-1.0)) < 5 * (1 - math.exp(-2.0)) / math.sqrt(ch)


def test_noise_enters_along_each_sensor_axis_scaled_by_its_gain() -> None:
    rate, n = 200.0, 100_000
    d_a, d_g = 2e-3, 1e-4
    truth = _ideal_with(NoiseModel(d_a), NoiseModel(d_g), gain=1.7)
    run = sim.tumble(truth, 6, duration_s=n / (6 * rate), rate_hz=rate, seed=9)
    res_a = run.accel - 1.7 * run.true_accel
    res_g = run.gyro - 1.7 * run.true_gyro
    k = res_a.shape[0]
    np.testing.assert_allclose(
        res_a.std(axis=0), 1.7 * d_a * math.sqrt(rate), rtol=5 / math.sqrt(2 * k)
    )
    np.testing.assert_allclose(
        res_g.std(axis=0), 1.7 * d_g * math.sqrt(rate), rtol=5 / math.sqrt(2 * k)
    )
    # independent channels
    assert np.all(np.abs(np.corrcoef(res_a.T) - np.eye(3)) < 5 / math.sqrt(k))


def test_noise_model_validation() -> None:
    with pytest.raises(ValueError, match="white_noise_density"):
        NoiseModel(-1.0)
    with pytest.raises(ValueError, match="bias_instability_time_s"):
        NoiseModel(bias_instability_time_s=0.0)
    with pytest.raises(ValueError, match="rng"):
        ImuTruth.mems().accelerometer.output(np.zeros((3, 3)), rate_hz=100.0)


# Tumble means against the composite model ------------------------------------


def _white_only(truth: ImuTruth) -> ImuTruth:
    acc, gyr = truth.accelerometer, truth.gyroscope
    return replace(
        truth,
        accelerometer=replace(acc, noise=NoiseModel(acc.noise.white_noise_density)),
        gyroscope=replace(gyr, noise=NoiseModel(gyr.noise.white_noise_density)),
    )


def _unquantized(model: CompositeModel) -> CompositeModel:
    return CompositeModel(model.cluster, [replace(s, quantum=0.0) for s in model.sensors])


@pytest.mark.parametrize("units", ["si", "counts"])
def test_tumble_means_follow_the_composite_model(units: str) -> None:
    truth = _white_only(ImuTruth.mems(seed=5, units=units))  # type: ignore[arg-type]
    rate, dur = 100.0, 4.0
    run = sim.tumble(truth, 24, duration_s=dur, rate_hz=rate, seed=3)
    n = round(rate * dur)
    for st, mean, known in (
        (truth.accelerometer, run.accel_mean, run.specific_force),
        (truth.gyroscope, run.gyro_mean, run.angular_rate),
    ):
        gains = np.linalg.norm(st.model.cluster.M, axis=1)
        sigma = st.noise.white_noise_density * math.sqrt(rate) * gains  # per-sample std
        # noise >= 0.8 LSB dithers the quantizer: its residual bias ~ q exp(-2 pi^2 0.8^2)
        # is < 1e-5 q, far below the 5 sigma/sqrt(n) allowed here
        want = _unquantized(st.model).output(known)
        assert np.all(np.abs(mean - want) < 5 * sigma / math.sqrt(n))
        # and the model with its quantizer is within q/2 of the unquantized one
        q = st.model.sensors[0].quantum
        assert np.all(np.abs(st.model.output(known) - want) <= q / 2 + 1e-9 * np.abs(want))


def test_counts_and_si_presets_are_the_same_sensor() -> None:
    si, counts = ImuTruth.mems(seed=8), ImuTruth.mems(seed=8, units="counts")
    a = sim.handheld(si, 3, seed=2)
    b = sim.handheld(counts, 3, seed=2)
    for x_si, x_c, st in (
        (a.accel, b.accel, counts.accelerometer),
        (a.gyro, b.gyro, counts.gyroscope),
    ):
        assert np.array_equal(x_c, np.round(x_c))  # whole counts
        same = np.isclose(x_c / st.nominal_gain, x_si, rtol=1e-9, atol=1e-12)
        assert same.mean() > 0.999  # rare rounding ties may fall the other way
        np.testing.assert_allclose(x_c / st.nominal_gain, x_si, atol=1.0001 / st.nominal_gain)


def test_mems_preset_saturates_at_the_int16_range() -> None:
    counts = ImuTruth.mems(seed=0, units="counts")
    big = np.array([[20 * 9.80665, -20 * 9.80665, 0.0]])
    y = counts.accelerometer.output(big, rate_hz=100.0, rng=np.random.default_rng(0))
    assert y[0, 0] == 32767.0 and y[0, 1] == -32767.0
    y = counts.gyroscope.output(
        np.radians([[2500.0, 0.0, 0.0]]), rate_hz=100.0, rng=np.random.default_rng(0)
    )
    assert y[0, 0] == 32767.0
    y = counts.gyroscope.output(
        np.radians([[0.0, 0.0, 100.0]]), rate_hz=100.0, rng=np.random.default_rng(0)
    )
    # 100 deg/s is 1640 LSB; 1 % scale factor (3 sigma: 49 LSB), 0.5 deg/s bias (3 sigma:
    # 25 LSB), noise < 1 LSB
    assert abs(y[0, 2] - 1640.0) < 80
    si = ImuTruth.mems(seed=0)
    assert si.accelerometer.model.sensors[0].quantum == pytest.approx(9.80665 / 2048)


# Orientation sets ------------------------------------------------------------


def test_cube_group_is_24_distinct_exact_rotations_closed_under_products() -> None:
    m = orientations.cube_matrices()
    assert m.shape == (24, 3, 3)
    assert np.all(np.isin(m, (-1.0, 0.0, 1.0)))
    for r in m:
        assert np.array_equal(r @ r.T, np.eye(3)) and round(np.linalg.det(r)) == 1
    keys = {r.tobytes() for r in m}
    assert len(keys) == 24
    assert all((a @ b).tobytes() in keys for a in m for b in m)
    # every body axis points up and down four times
    ups = m[:, 2, :]
    for u in np.vstack([np.eye(3), -np.eye(3)]):
        assert np.sum(np.all(ups == u, axis=1)) == 4


def test_six_and_twelve_cover_the_axes() -> None:
    six = orientations.six().as_matrix()
    np.testing.assert_allclose(
        six[:, 2, :],
        np.vstack([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]),
        atol=1e-15,
    )
    twelve = orientations.twelve().as_matrix()
    assert twelve.shape == (12, 3, 3)
    for r in twelve:
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)
    up = twelve[:, 2, :]
    np.testing.assert_allclose(up.mean(axis=0), 0.0, atol=1e-15)  # balanced
    assert min(np.linalg.norm(a - b) for i, a in enumerate(up) for b in up[i + 1 :]) > 0.5
    z = np.column_stack([up, np.ones(12)])
    assert np.linalg.matrix_rank(z.T @ z) == 4  # all affine parameters observable


def test_spread_poses_are_well_spread() -> None:
    r = orientations.spread(20, np.random.default_rng(0))
    up = r.as_matrix()[:, 2, :]
    d = np.linalg.norm(up[:, None] - up[None], axis=2) + 10 * np.eye(20)
    assert d.min() > 0.5  # a Fibonacci lattice of 20 points: nearest neighbours ~0.8 apart


# Files -----------------------------------------------------------------------


@pytest.mark.parametrize("units", ["si", "counts"])
def test_csv_and_truth_round_trip(tmp_path, units: str) -> None:
    truth = ImuTruth.mems(seed=2, units=units)  # type: ignore[arg-type]
    run = sim.tumble(truth, 12, duration_s=0.5, seed=4)
    c, j = tmp_path / "run.csv", tmp_path / "run.json"
    sim.write_outputs(c, j, run)
    lines = c.read_text().splitlines()
    a_u = "counts" if units == "counts" else "m/s^2"
    g_u = "counts" if units == "counts" else "rad/s"
    assert lines[0] == f"# units: t=s, accel={a_u}, gyro={g_u}"
    assert lines[1] == "t,ax,ay,az,gx,gy,gz"
    back = sim.read_csv(c)
    assert np.array_equal(back.t, run.t) and np.array_equal(back.accel, run.accel)
    assert np.array_equal(back.gyro, run.gyro)
    assert (back.accel_unit, back.gyro_unit) == (a_u, g_u)
    plain = np.loadtxt(c, delimiter=",", skiprows=2)  # a plain reader
    assert np.array_equal(plain[:, 1:4], run.accel)
    t2, doc = sim.read_truth(j)
    assert t2 == truth
    assert doc["format"] == "imukit-sim-truth" and doc["version"] == 1
    assert doc["scenario"] == "tumble" and doc["seed"] == 4
    assert doc["units"] == {"t": "s", "accel": a_u, "gyro": g_u}
    known = doc["known"]
    np.testing.assert_allclose(
        known["orientations_body_to_enu_matrix"], run.orientations.as_matrix()
    )
    assert known["ranges"][-1][1] == doc["n_samples"] == len(lines) - 2
    assert doc["imu"]["accelerometer"]["noise"]["white_noise_density_unit"] == "m/s^2/sqrt(Hz)"
    assert doc["imu"]["gyroscope"]["sensors"][0]["saturation"] > 0
    assert (
        list(tmp_path.iterdir()) == sorted(tmp_path.iterdir())
        and len(list(tmp_path.iterdir())) == 2
    )


def test_every_scenario_writes_valid_json(tmp_path) -> None:
    truth = ImuTruth.ideal()  # inf saturation must become JSON null, not Infinity
    for run in (sim.handheld(truth, 2), sim.rate_table(truth, duration_s=0.2)):
        p = tmp_path / f"{run.scenario}.json"
        sim.write_truth(p, run)
        doc = json.loads(p.read_text(), parse_constant=lambda c: pytest.fail(c))
        assert doc["imu"]["accelerometer"]["sensors"][0]["saturation"] is None
        assert sim.read_truth(p)[0] == truth


def test_the_drift_is_kept_and_the_truth_gives_the_bias_of_every_sample(tmp_path) -> None:
    """The realised drift is what the outputs hold besides M z + b and the white noise:
    the outputs with the drift taken out are those of the same IMU without drift in that
    sensor, within one output step (the same white draws: each sensor draws its white
    noise before its drift, the accelerometer first)."""
    mems = ImuTruth.mems(0)
    run = sim.handheld(mems, 6, seed=3)
    assert run.gyro_drift is not None and run.accel_drift is not None
    assert np.abs(run.gyro_drift).max() > 1e-6  # the MEMS preset's drift moves the bias

    def white(s: SensorTruth) -> SensorTruth:
        return replace(s, noise=NoiseModel(s.noise.white_noise_density))

    a_plain = sim.handheld(replace(mems, accelerometer=white(mems.accelerometer)), 6, seed=3)
    g_plain = sim.handheld(replace(mems, gyroscope=white(mems.gyroscope)), 6, seed=3)
    assert a_plain.accel_drift is None and g_plain.gyro_drift is None
    qa, qg = (s.model.sensors[0].quantum for s in (mems.accelerometer, mems.gyroscope))
    assert qa > 0 and qg > 0
    assert np.abs(run.accel - run.accel_drift - a_plain.accel).max() <= qa * 1.0001
    assert np.abs(run.gyro - run.gyro_drift - g_plain.gyro).max() <= qg * 1.0001
    p = tmp_path / "truth.json"
    sim.write_truth(p, run, bias_by_sample=True)
    doc = json.loads(p.read_text())["bias_by_sample"]
    b = mems.gyroscope.model.cluster.b
    assert np.array_equal(np.asarray(doc["gyro"]), b + run.gyro_drift)
    assert doc["units"] == {"accel": "m/s^2", "gyro": "rad/s"}
    sim.write_truth(p, run)
    assert "bias_by_sample" not in json.loads(p.read_text())


def test_readers_refuse_bad_files(tmp_path) -> None:
    p = tmp_path / "x.csv"
    p.write_text("t,ax,ay,az,gx,gy,gz\n0,1,2,3,4,5,6\n")
    with pytest.raises(ValueError, match="units"):
        sim.read_csv(p)
    p.write_text("# units: t=ms, accel=g, gyro=deg/s\nt,ax,ay,az,gx,gy,gz\n0,1,2,3,4,5,6\n")
    with pytest.raises(ValueError, match="t in s"):
        sim.read_csv(p)
    j = tmp_path / "x.json"
    j.write_text(json.dumps({"format": "imukit-sim-truth", "version": 99}))
    with pytest.raises(ValueError, match="version 99"):
        sim.read_truth(j)
    j.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        sim.read_truth(j)


def test_failed_write_leaves_no_file(tmp_path) -> None:
    bad = sim.tumble(
        ImuTruth(
            SensorTruth(
                "accelerometer",
                CompositeModel(
                    ClusterModel(np.vstack([np.eye(3), [[1, 1, 1]]]) / 1.0), [SensorModel()] * 4
                ),
            ),
            ImuTruth.ideal().gyroscope,
        ),
        6,
    )
    # A redundant cluster writes its columns as a1..aN (issue 13); a truth that
    # JSON cannot hold (a NaN rate) fails before either file is replaced.
    sim.write_outputs(tmp_path / "ok.csv", tmp_path / "ok.json", bad)
    assert (tmp_path / "ok.csv").read_text().splitlines()[1] == "t,a1,a2,a3,a4,g1,g2,g3"
    for p in list(tmp_path.iterdir()):
        p.unlink()
    with pytest.raises(ValueError, match="JSON"):
        sim.write_outputs(tmp_path / "a.csv", tmp_path / "a.json", replace(bad, rate_hz=math.nan))
    assert list(tmp_path.iterdir()) == []


# Bad input -------------------------------------------------------------------


def test_bad_arguments_name_themselves() -> None:
    t = ImuTruth.ideal()
    with pytest.raises(ValueError, match="positions"):
        sim.tumble(t, 0)
    with pytest.raises(ValueError, match="positions"):
        sim.tumble(t, "six")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seed"):
        sim.tumble(t, seed=-1)
    with pytest.raises(ValueError, match="rate_hz"):
        sim.handheld(t, rate_hz=0.0)
    with pytest.raises(ValueError, match="rest_s"):
        sim.handheld(t, rest_s=float("nan"))
    with pytest.raises(ValueError, match="truth"):
        sim.handheld("mems")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="axes"):
        sim.rate_table(t, axes=[[1.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match=r"latitude must be in \[-90, 90\] degrees"):
        sim.tumble(t, latitude=100.0)


def test_the_project_reader_understands_the_simulation_csv(tmp_path) -> None:
    from imukit import io

    for units in ("si", "counts"):
        run = sim.tumble(ImuTruth.mems(seed=1, units=units), 6, duration_s=0.5)  # type: ignore[arg-type]
        p = tmp_path / f"{units}.csv"
        sim.write_csv(p, run)
        rec = io.read(p)
        assert rec.warnings == ()  # units stated, nothing guessed
        assert rec.units["accel"] == run.truth.accelerometer.unit
        assert rec.units["gyro"] == run.truth.gyroscope.unit
        assert np.array_equal(rec.accel, run.accel) and np.array_equal(rec.gyro, run.gyro)
        assert rec.t is not None and np.array_equal(rec.t, run.t)


def test_rates_that_look_like_deg_s_are_flagged() -> None:
    with pytest.warns(UserWarning, match="deg/s"):
        sim.rate_table(ImuTruth.ideal(), [200.0], duration_s=0.05)


@settings(max_examples=25, deadline=None)
@given(
    lat=hs.floats(-90.0, 90.0),
    height=hs.floats(-400.0, 9000.0),
    seed=hs.integers(0, 2**32),
)
def test_ideal_session_is_exact_anywhere(lat: float, height: float, seed: int) -> None:
    run = sim.handheld(
        ImuTruth.ideal(),
        3,
        initial_rest_s=0.1,
        rest_s=0.1,
        rotation_s=0.2,
        latitude=lat,
        height=height,
        seed=seed,
    )
    g = normal_gravity(lat, height)
    np.testing.assert_allclose(np.linalg.norm(run.accel, axis=1), g, rtol=1e-14)
    # Earth rate is there in every sample at rest, with its full magnitude
    np.testing.assert_allclose(np.linalg.norm(run.gyro[run.static], axis=1), EARTH_RATE, rtol=1e-12)
    # each rotation, R_a Exp(phi), lands exactly on the next rest's orientation
    for j, phi in enumerate(run.rotvecs):
        end = run.orientations[j] * Rotation.from_rotvec(phi)
        assert (end.inv() * run.orientations[j + 1]).magnitude() < 1e-12


def _gm_avar(sigma: float, t_corr: float, tau: float) -> float:
    """Allan variance of a first-order Gauss-Markov rate (IEEE Std 952, annex C)."""
    q = t_corr / tau
    return sigma**2 * q * (2.0 - q * (3.0 - 4.0 * math.exp(-1.0 / q) + math.exp(-2.0 / q)))


@pytest.mark.parametrize(
    ("noise_model", "taus", "rtol"),
    [
        # white: edf ~ 1.5 K / m is > 500 at these taus, so ADEV is within ~3 % (1 sigma)
        (NoiseModel(white_noise_density=1e-3), (0.1, 1.0, 10.0), 0.1),
        # Gauss-Markov, T = 1 s, near its Allan peak: hundreds of clusters, ~5 %
        (NoiseModel(bias_instability_std=2e-3, bias_instability_time_s=1.0), (0.5, 2.0), 0.15),
        # random walk at tau = 1..10 s: ~360 clusters of 10 s, ADEV within ~5 %
        (NoiseModel(bias_random_walk=1e-4), (1.0, 10.0), 0.2),
    ],
)
def test_allan_deviation_of_each_noise_term_matches_its_parameter(
    noise_model: NoiseModel, taus: tuple[float, ...], rtol: float
) -> None:
    allantools = pytest.importorskip("allantools")  # an independent reference
    rate = 100.0
    truth = _ideal_with(NoiseModel(), noise_model)
    run = sim.tumble(truth, orientations.six()[4], duration_s=3600.0, rate_hz=rate, seed=6)
    y = run.gyro[:, 0] - run.true_gyro[:, 0]
    got_taus, adev, _, _ = allantools.oadev(y, rate=rate, data_type="freq", taus=np.array(taus))
    for tau, a in zip(got_taus, adev, strict=True):
        avar = (
            noise_model.white_noise_density**2 / tau
            + noise_model.bias_random_walk**2 * tau / 3.0
            + _gm_avar(noise_model.bias_instability_std, noise_model.bias_instability_time_s, tau)
        )
        assert a == pytest.approx(math.sqrt(avar), rel=rtol), tau


def test_gyro_g_sensitivity_adds_s_g_times_the_specific_force() -> None:
    plain = ImuTruth.mems(seed=4, units="counts")
    with_sg = ImuTruth.mems(seed=4, units="counts", gyro_g_sensitivity=1e-4)
    sg = with_sg.gyroscope.g_sensitivity
    assert sg is not None and plain.gyroscope.g_sensitivity is None
    # Drawn last: every other parameter of the unit is the same.
    assert with_sg.accelerometer == plain.accelerometer
    assert with_sg.gyroscope.model == plain.gyroscope.model
    a = sim.tumble(with_sg, 24, duration_s=4.0, seed=6)
    b = sim.tumble(plain, 24, duration_s=4.0, seed=6)
    # Same seed, same noise: the per-position gyro means differ by S_g a, up to
    # the rounding to 1 LSB, which the 0.8 LSB of noise dithers: over 400
    # samples it averages far below the 0.5 LSB allowed.
    diff = a.gyro_mean - b.gyro_mean
    np.testing.assert_allclose(diff, a.specific_force @ sg.T, rtol=0, atol=0.5)
    # And S_g survives the truth JSON.
    back = ImuTruth.from_dict(with_sg.to_dict())
    assert back == with_sg and back != plain
    np.testing.assert_array_equal(back.gyroscope.g_sensitivity, sg)


def test_g_sensitivity_needs_the_specific_force() -> None:
    truth = ImuTruth.mems(seed=1, gyro_g_sensitivity=1e-4)
    with pytest.raises(ValueError, match="pass specific_force"):
        truth.gyroscope.output(np.zeros((5, 3)), rate_hz=100.0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="gyro_g_sensitivity must be"):
        ImuTruth.mems(gyro_g_sensitivity=-1.0)
