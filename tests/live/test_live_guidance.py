"""Live guidance (imukit.live.guidance.Guide): the states, chunking, the fit shown, the plans."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imukit import sim
from imukit.calibrate.field import calibrate_field
from imukit.live.guidance import DEFAULT_TARGETS, Guide, parse_target_std
from imukit.live.guidance.fitting import _field_vectors
from imukit.sim.degenerate import DEGENERATE_KINDS, degenerate
from imukit.statics import StaticIntervals
from support.field import convention_frame, white_only

LAT = 45.0  # the simulator's default site


@pytest.fixture(scope="module")
def session() -> sim.HandheldResult:
    return sim.handheld(white_only(sim.ImuTruth.mems(seed=3)), 30, seed=11)


def _feed(guide: Guide, run: sim.Simulation, chunk: int, stop: int | None = None) -> None:
    n = run.t.size if stop is None else stop
    for i in range(0, n, chunk):
        j = min(i + chunk, n)
        guide.feed(run.t[i:j], run.accel[i:j], run.gyro[i:j])


def _until_done(run: sim.Simulation, chunk: int = 10) -> tuple[Guide, int]:
    guide = Guide("field", background=False, latitude=LAT)
    for i in range(0, run.t.size, chunk):
        guide.feed(run.t[i : i + chunk], run.accel[i : i + chunk], run.gyro[i : i + chunk])
        if guide.state().done:
            return guide, i + chunk
    raise AssertionError("never done")


def test_chunking_does_not_change_the_states(session: sim.HandheldResult) -> None:
    stop = 6000  # 60 s: rests, the first fits, still going
    states = []
    for chunk in (1, 7, 250, stop):
        guide = Guide("field", background=False, latitude=LAT)
        _feed(guide, session, chunk, stop)
        states.append(json.dumps(guide.state().to_dict(), sort_keys=True))
    assert all(s == states[0] for s in states), "chunking changed the state"
    # the worker thread gives the same state once it has caught up
    bg = Guide("field", latitude=LAT)
    try:
        _feed(bg, session, 100, stop)
        assert bg.wait(timeout=60.0)
        sync = Guide("field", background=False, latitude=LAT)
        _feed(sync, session, 100, stop)
        assert json.dumps(bg.finish().to_dict(), sort_keys=True) == json.dumps(
            sync.finish().to_dict(), sort_keys=True
        )
    finally:
        bg.close()


def test_the_std_shown_is_the_field_fit_of_what_was_recorded(
    session: sim.HandheldResult,
) -> None:
    guide, n = _until_done(session)
    state, fit = guide.state(), guide.fit
    assert fit is not None and fit.source == "fit" and state.fit_source == "fit"
    k = int(np.searchsorted(session.t, fit.at, side="right"))
    assert 0 < n - k <= 150 + 10  # fitted at most one refit period (1.5 s) before now
    res = calibrate_field(
        session.t[:k], session.accel[:k], session.gyro[:k], gyro_unit="rad/s", latitude=LAT
    )
    values, stds = _field_vectors(res.accelerometer_fit, res.gyroscope_fit)
    np.testing.assert_array_equal([p.std for p in state.parameters], stds)
    np.testing.assert_array_equal([p.value for p in state.parameters], values)
    assert all(p.std <= p.target for p in state.parameters)
    assert state.instruction.startswith("done")
    # and the estimates are within their std of the truth (field frame: M = L Q)
    truth = session.truth
    lower, q = convention_frame(truth.accelerometer.model.cluster.M)
    true = np.concatenate(
        [
            lower[np.tril_indices(3)],
            truth.accelerometer.model.cluster.b,
            (truth.gyroscope.model.cluster.M @ q.T).ravel(),
            truth.gyroscope.model.cluster.b,
            np.zeros(9),  # no S_g in this IMU
        ]
    )
    z = (values - true) / stds
    # 30 parameters: |z| < 4.5 fails by chance with probability 30 * 7e-6
    assert np.max(np.abs(z)) < 4.5, z
    assert 0.5 < float(np.sqrt(np.mean(z**2))) < 1.6


def test_before_the_fit_the_std_are_unknown_and_the_first_instruction_is_to_rest(
    session: sim.HandheldResult,
) -> None:
    guide = Guide("field", background=False, latitude=LAT)
    _feed(guide, session, 50, 300)  # 3 s of the initial rest
    s = guide.state()
    assert s.still and s.rests == 1 and not s.done
    # 5 s asked for the initial rest, 2.5 s of it seen at the last look (every 0.5 s)
    assert s.instruction == "hold still 3 s more"
    assert all(math.isinf(p.std) and p.source == "none" for p in s.parameters)
    _feed(guide, session, 50, 1000)  # the initial rest is over (10 s)
    s = guide.state()
    assert s.instruction.startswith("put it on a new face: ")
    assert s.faces["+z"] == 1 and sum(s.faces.values()) == 1
    d = s.to_dict()
    json.dumps(d, allow_nan=False)  # no inf or NaN in the JSON
    assert d["parameters"][0]["std"] is None and d["timing"]["rate_hz"] == pytest.approx(100.0)


def test_coverage_counts_faces_bins_and_turns(session: sim.HandheldResult) -> None:
    guide = Guide("field", background=False, latitude=LAT)
    _feed(guide, session, 500)
    s = guide.finish()
    assert s.rests == len(session.rests)
    assert sum(s.sphere) == s.rests
    # each rest's direction is its true gravity direction (to the accel errors, ~1 %)
    true_up = session.specific_force / np.linalg.norm(session.specific_force, axis=1)[:, None]
    # a rest counts for a face within 50 deg of it (none near the 54.7 deg corners)
    up = np.array(s.directions)
    best = np.argmax(np.abs(up), axis=1)
    near = np.abs(up).max(axis=1) >= math.cos(math.radians(50.0))
    for k, face in enumerate(("x", "y", "z")):
        for sign, name in ((1.0, "+"), (-1.0, "-")):
            on = near & (best == k) & (np.sign(up[np.arange(len(best)), best]) == sign)
            assert s.faces[name + face] == int(on.sum())
    assert np.max(np.linalg.norm(np.array(s.directions) - true_up, axis=1)) < 0.05
    # the angle turned about each axis is the sum of |phi_k| of the minimum-jerk turns
    np.testing.assert_allclose(
        s.turned_deg, np.degrees(np.abs(session.rotvecs).sum(axis=0)), rtol=0.05
    )
    assert sum(s.excitation) == pytest.approx(1.0)


@pytest.mark.parametrize("kind", DEGENERATE_KINDS)
def test_each_degenerate_session_is_named_before_it_ends(kind: str) -> None:
    run = degenerate(kind, sim.ImuTruth.mems(seed=1), seed=5)
    guide = Guide("field", background=False, latitude=LAT)
    seen: set[str] = set()
    for i in range(0, run.t.size - 1, 25):
        j = min(i + 25, run.t.size - 1)
        guide.feed(run.t[i:j], run.accel[i:j], run.gyro[i:j])
        seen |= set(guide.state().warning_codes)
    assert kind in seen, seen


def test_a_good_session_gets_no_warning(session: sim.HandheldResult) -> None:
    guide = Guide("field", background=False, latitude=LAT)
    seen: set[str] = set()
    for i in range(0, session.t.size, 50):
        guide.feed(session.t[i : i + 50], session.accel[i : i + 50], session.gyro[i : i + 50])
        seen |= set(guide.state().warning_codes)
    assert not seen


def test_saturation_says_slower() -> None:
    run = degenerate("gyro-saturated", sim.ImuTruth.mems(seed=1), seed=2)
    guide = Guide("field", background=False)
    said = set()
    for i in range(0, run.t.size, 10):
        guide.feed(run.t[i : i + 10], run.accel[i : i + 10], run.gyro[i : i + 10])
        said.add(guide.state().instruction)
    assert "slower: the gyroscope saturates" in said


def test_time_stamp_trouble_is_counted() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(3000) * 0.01
    t = np.delete(t, np.arange(1000, 1010))  # 10 samples lost: one gap
    a = np.tile([0.0, 0.0, 9.81], (t.size, 1)) + 1e-3 * rng.normal(size=(t.size, 3))
    w = 1e-4 * rng.normal(size=(t.size, 3))
    guide = Guide("field", background=False)
    guide.feed(t[:2000], a[:2000], w[:2000])
    guide.feed(t[[1500, 1999]], a[:2], w[:2])  # one late, one repeated
    guide.feed(t[2000:], a[2000:], w[2000:])
    s = guide.finish()
    tm = s.timing
    assert (tm.gaps, tm.dropped, tm.out_of_order, tm.duplicates) == (1, 10, 1, 1)
    assert tm.longest_gap_s == pytest.approx(0.11)
    assert tm.rate_hz == pytest.approx(100.0) and tm.jitter_s < 1e-9
    assert s.samples == t.size and "timing" in s.warning_codes


def test_targets_are_overridable_and_checked(session: sim.HandheldResult) -> None:
    guide = Guide("field", {"gyro.bias": 1e-9, "accel.M_xx": 5e-4}, background=False)
    p = {q.name: q for q in guide.parameters}
    assert p["gyro.b_z"].target == 1e-9 and p["accel.M_xx"].target == 5e-4
    assert p["accel.M_yy"].target == DEFAULT_TARGETS["accel.scale"]
    _feed(guide, session, 1000)
    assert not guide.finish().done  # 1e-9 rad/s is out of reach
    with pytest.raises(ValueError, match="no parameter or group"):
        Guide("field", {"gyro.bogus": 1.0})
    with pytest.raises(ValueError, match="std > 0"):
        Guide("field", {"gyro.bias": -1.0})
    assert parse_target_std("gyro.bias=2e-5, accel.scale=1e-4") == {
        "gyro.bias": 2e-5,
        "accel.scale": 1e-4,
    }
    with pytest.raises(ValueError, match="name=std"):
        parse_target_std("gyro.bias")


def test_the_buffer_is_bounded() -> None:
    t = np.arange(5000) * 0.01
    a = np.tile([0.0, 0.0, 9.81], (t.size, 1))
    guide = Guide("allan", background=False, max_samples=3000)
    guide.feed(t, a + 1e-3 * np.random.default_rng(1).normal(size=a.shape), np.zeros_like(a))
    s = guide.state()
    assert s.samples == 3000 and "buffer-full" in s.warning_codes


def test_six_position_plan_fits_the_six_faces() -> None:
    truth = white_only(sim.ImuTruth.mems(seed=4))
    six = sim.orientations.six()
    up_first = int(np.argmax(six.apply([0.0, 0.0, 1.0], inverse=True)[:, 2]))
    order = [up_first, *[k for k in range(6) if k != up_first]]
    run = sim.handheld(truth, six[order], rest_s=8.0, seed=2)
    guide = Guide("six-position", background=False)
    _feed(guide, run, 100, 1000 + 3 * 1000)  # three faces: no fit yet
    s = guide.state()
    assert s.instruction.startswith(("put it on a new face", "hold still"))
    assert all(math.isinf(p.std) for p in s.parameters)
    _feed(guide, run, 100)
    s = guide.finish()
    assert s.fit_source == "fit" and sum(1 for v in s.faces.values() if v) == 6
    m = np.array([p.value for p in s.parameters[:9]]).reshape(3, 3)
    sm = np.array([p.std for p in s.parameters[:9]]).reshape(3, 3)
    assert np.all(np.abs(m - truth.accelerometer.model.cluster.M) < 5 * sm)


def test_allan_plan_determines_the_allan_deviation_at_tau() -> None:
    truth = white_only(sim.ImuTruth.mems(seed=2))
    run = sim.handheld(truth, Rotation.identity(1), initial_rest_s=120.0, seed=3)
    guide = Guide("allan", background=False, tau_s=1.0)
    assert [p.name for p in guide.parameters][:2] == ["accel.adev_x", "accel.adev_y"]
    _feed(guide, run, 1000)
    s = guide.finish()
    got = np.array([p.value for p in s.parameters])
    std = np.array([p.std for p in s.parameters])
    # an independent estimate: the non-overlapping Allan deviation of the same rest by
    # hand (blocks of 1 s: 0.5 mean of squared differences of block means); its own
    # relative std 1 / sqrt(2 (K - 1)) with K blocks, the two added in quadrature
    from imukit.statics import static_intervals

    iv = static_intervals(run.t, run.accel, run.gyro).intervals
    i0, i1 = iv[np.argmax(iv[:, 1] - iv[:, 0])]
    blocks = (i1 - i0) // 100
    ref = []
    for x in (run.accel, run.gyro):
        means = x[i0 : i0 + 100 * blocks].reshape(blocks, 100, 3).mean(axis=1)
        ref += list(np.sqrt(0.5 * np.mean(np.diff(means, axis=0) ** 2, axis=0)))
    ref_std = np.array(ref) / math.sqrt(2 * (blocks - 1))
    assert np.all(np.abs(got - np.array(ref)) < 4 * np.hypot(std, ref_std)), (got, ref)
    # the target is relative: 10 % of the estimate; 120 s of rest give about 5 % at 1 s
    assert all(p.met and math.isclose(p.target, 0.1 * p.value) for p in s.parameters)
    assert s.done and s.instruction.startswith("done")
    # a tau the rest cannot support yet: not determined, and said why
    short = Guide("allan", background=False, tau_s=100.0)
    _feed(short, run, 1000)
    f = short.finish()
    assert not f.done and all(p.source == "none" for p in f.parameters)
    assert "too short" in f.fit_message


def test_the_allan_deviation_std_holds_over_many_rests() -> None:
    # the std of the Allan deviation from its edf against the spread of 40 white-noise
    # rests (6 axes each): RMS z within 0.8-1.2 (its sampling error ~ 1/sqrt(2 * 240))
    from imukit.live.guidance.fitting import fit_allan
    from imukit.statics import static_intervals

    rng = np.random.default_rng(11)
    t = np.arange(6000) * 0.01
    st = static_intervals(t, np.tile([0, 0, 9.8], (t.size, 1)) + 1e-3 * rng.normal(size=(6000, 3)))
    assert st.count == 1
    sigma = np.array([1e-3, 2e-3, 3e-3])
    z = []
    for _ in range(40):
        a = np.array([0, 0, 9.8]) + sigma * rng.normal(size=(t.size, 3))
        w = sigma * 0.1 * rng.normal(size=(t.size, 3))
        out = fit_allan(t, a, w, st, tau_s=0.5)
        true = np.concatenate([sigma, 0.1 * sigma]) * math.sqrt(0.01 / 0.5)
        z.append((out.values - true) / out.stds)
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.8 < rms < 1.2, rms


def _soak(seed: int, slope: np.ndarray) -> tuple[np.ndarray, ...]:
    """A 600 s soak warming by 20 K, still 50 s of each 60 s, shaken in between."""
    rng = np.random.default_rng(seed)
    t = np.arange(60_000) * 0.01
    temp = 293.15 + 20.0 * t / t[-1]  # K
    still = (t % 60.0) < 50.0
    a = np.tile([0.0, 0.0, 9.81], (t.size, 1)) + np.outer(temp - 293.15, slope)
    a += 1e-3 * rng.normal(size=a.shape)
    w = 1e-4 * rng.normal(size=a.shape)
    a[~still] += rng.normal(size=(int((~still).sum()), 3))  # shaken between rests
    return t, a, w, temp


def test_thermal_plan_fits_the_bias_change_across_the_span_covered() -> None:
    from imukit.statics import static_intervals

    slope = np.array([1e-3, -2e-3, 5e-4])  # m/s^2/K
    t, a, w, temp = _soak(7, slope)
    # a look every 10 s of the 600 s soak (each boundary is looked at when fed at once)
    guide = Guide("thermal", background=False, analyse_every_s=10.0, refit_every_s=10.0)
    assert [p.name for p in guide.parameters][:1] == ["accel.db_x"]
    guide.feed(t, a, w, temp)
    s = guide.finish()
    # the span the rests covered (their samples' temperatures), and the change across it
    st = static_intervals(t, a, w)
    covered = temp[np.concatenate(st.group_samples())]
    true = np.concatenate([slope, np.zeros(3)]) * (covered.max() - covered.min())
    got = np.array([p.value for p in s.parameters])
    std = np.array([p.std for p in s.parameters])
    assert np.all(np.abs(got - true) < 4 * std), (got, true, std)
    assert all(p.met for p in s.parameters) and s.done


def test_the_thermal_change_std_holds_over_many_soaks() -> None:
    # 12 soaks x 6 axes: RMS z of the change across the span known to ~1/sqrt(2 * 72)
    from imukit.live.guidance.fitting import fit_thermal
    from imukit.statics import static_intervals

    slope = np.array([1e-3, -2e-3, 5e-4])
    z = []
    for seed in range(12):
        t, a, w, temp = _soak(100 + seed, slope)
        st = static_intervals(t, a, w)
        out = fit_thermal(t, a, w, temp, st)
        covered = temp[np.concatenate(st.group_samples())]
        true = np.concatenate([slope, np.zeros(3)]) * (covered.max() - covered.min())
        z.append((out.values - true) / out.stds)
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.7 < rms < 1.3, rms


def test_a_knock_that_clips_the_accelerometer_says_gentler() -> None:
    run = sim.handheld(sim.ImuTruth.mems(seed=1), 3, seed=4)
    accel = run.accel.copy()
    rail = run.truth.accelerometer.model.sensors[0].saturation  # +/-16 g
    start = int(run.rotations[0, 0]) + 50
    knock = 25.0 * 9.80665 * np.sin(np.linspace(0.0, math.pi, 12))  # a 25 g knock on x
    accel[start : start + 12, 0] = np.clip(accel[start : start + 12, 0] + knock, -rail, rail)
    guide = Guide("field", background=False)
    said, codes = set(), set()
    for i in range(0, run.t.size, 20):
        guide.feed(run.t[i : i + 20], accel[i : i + 20], run.gyro[i : i + 20])
        s = guide.state()
        said.add(s.instruction)
        codes |= set(s.warning_codes)
    assert "gentler: the accelerometer saturates" in said
    assert "accel-saturated" in codes and "gyro-saturated" not in codes


@pytest.mark.parametrize("script", ["good", "moved-in-rest"])
def test_the_rests_found_again_over_the_recent_part_are_those_of_the_whole(script: str) -> None:
    from imukit.live.guidance.rests import GrowingRests
    from imukit.live.scripts import script_session
    from imukit.statics import static_intervals

    run = script_session(script, sim.ImuTruth.mems(4), duration_s=80, seed=4)
    rests = GrowingRests()
    for n in range(200, run.t.size, 100):  # a look every second
        t, a, g = run.t[:n], run.accel[:n], run.gyro[:n]
        got, want = rests.update(t, a, g), static_intervals(t, a, g)
        assert np.array_equal(got.intervals, want.intervals), n
        assert got.group_members() == want.group_members(), n
        assert np.array_equal(got.excluded, want.excluded) and np.array_equal(got.gaps, want.gaps)
        assert (got.initial_rest, got.threshold) == (want.initial_rest, want.threshold)
        fin = np.isfinite(want.statistic)
        assert np.array_equal(np.isfinite(got.statistic), fin)
        # the window sums run over other samples first: rounding apart (1e-8 seen), no more
        assert np.allclose(got.statistic[fin], want.statistic[fin], rtol=1e-6, atol=0)
    assert rests.tail_looks > 2 * rests.full_looks  # most looks were of the recent part


def test_the_bias_std_holds_under_drift() -> None:
    # the guide's field fit (fit_field) on drifting sessions cut where a user may stop:
    # its biases against the mean bias over what it fitted (docs/model.md section 4).
    # 24 sessions x 6 biases: RMS z known to ~1/sqrt(2 * 144) = 6 %; bound 0.8-1.2
    from imukit.live.guidance.fitting import fit_field
    from imukit.sim.parts import PARTS, drift_session

    names = [p.name for p in Guide("field").parameters]
    idx = [names.index(f"{s}.b_{a}") for s in ("accel", "gyro") for a in "xyz"]
    z = []
    for seed in range(24):
        s = drift_session(PARTS["BMI160"], 500 + seed, poses=20, latitude=45.0)
        n = int(s.run.t.size * (0.6 + 0.4 * (seed % 4) / 3))  # stopped at 60-100 %
        fit = fit_field(s.run.t[:n], s.run.accel[:n], s.run.gyro[:n], latitude=45.0)
        assert fit.source == "fit", fit.message
        b_a = s.b_a - s.accel_drift.mean(axis=0) + s.accel_drift[:n].mean(axis=0)
        b_g = s.b_g - s.gyro_drift.mean(axis=0) + s.gyro_drift[:n].mean(axis=0)
        z.append((fit.values[idx] - np.concatenate([b_a, b_g])) / fit.stds[idx])
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.8 < rms < 1.2, rms


def _coverage_direct(
    t: np.ndarray,
    a: np.ndarray,
    g: np.ndarray,
    st: StaticIntervals,
    gyro_limit: float | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The coverage's rest means, turns, excitation and saturation straight from their
    definitions, and per axis the width of the rate bin holding the bias times the
    moving time in that bin (:mod:`imukit.live.guidance.turns`)."""
    from imukit.calibrate.field import rest_summary
    from imukit.live.guidance.turns import rate_bin_edges
    from imukit.statics import saturated_samples

    counts = rest_summary(a, st).counts.astype(np.float64)
    bias = np.average(rest_summary(g, st).means, axis=0, weights=counts)
    moving = ~(st.statistic < st.threshold) & ~st.excluded
    dt = np.diff(t, prepend=t[0])
    w = (g - bias)[moving]
    wdt = w * dt[moving, None]
    gsat = saturated_samples(g, gyro_limit)
    in_bin = np.empty(3)
    for c in range(3):
        lo, hi = rate_bin_edges(float(bias[c]))
        wc = g[moving, c]
        in_bin[c] = (hi - lo) * dt[moving][(wc >= lo) & (wc < hi)].sum()
    turned = np.abs(wdt).sum(axis=0)
    return rest_summary(a, st).means, turned, in_bin, w.T @ wdt, int(gsat.sum())


@pytest.mark.parametrize(
    ("script", "gyro_limit"), [("good", None), ("gyro-saturated", None), ("good", 2.0)]
)
def test_coverage_looked_at_in_chunks_is_the_coverage_of_the_whole(
    script: str, gyro_limit: float | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    from imukit.live.guidance import turns
    from imukit.live.guidance.coverage import CoverageTracker, measure
    from imukit.live.guidance.rests import GrowingRests
    from imukit.live.scripts import script_session

    run = script_session(script, sim.ImuTruth.mems(4), duration_s=90, seed=4)
    tracker, rests = (
        CoverageTracker(face_tolerance_deg=10.0, gyro_limit=gyro_limit),
        GrowingRests(gyro_limit=gyro_limit),
    )
    looks = [*range(300, run.t.size, 137), run.t.size]  # looks across block edges
    monkeypatch.setattr(turns, "BLOCK", 1000)  # 9 blocks at 100 Hz
    monkeypatch.setattr(turns, "SETTLED_S", 25.0)  # the older ones in the fixed bins
    for n in looks:
        t, a, g = run.t[:n], run.accel[:n], run.gyro[:n]
        st = rests.update(t, a, g)
        got, whole = (
            tracker.measure(t, a, g, st),
            measure(t, a, g, st, face_tolerance_deg=10.0, gyro_limit=gyro_limit),
        )
        for field in whole.__dataclass_fields__:  # the same, bit for bit
            assert np.array_equal(getattr(got, field), getattr(whole, field)), (n, field)
    # and the one pass is the definition, to rounding (sums in another order), but for
    # the turns of the rate bin holding the bias, counted as all on one side of it: off
    # by at most that bin's width times the moving time in it, per axis
    means, turned, in_bin, excitation, gsat = _coverage_direct(t, a, g, st, gyro_limit)
    assert np.array_equal(whole.rest_means, means)
    assert np.all(np.abs(whole.turned - turned) <= in_bin + 1e-11 * turned)
    assert np.all(in_bin < 1e-3 * turned)  # the bins: 0.5 % of the bias wide
    assert np.allclose(whole.excitation, excitation, rtol=1e-11, atol=1e-14)
    assert whole.gyro_saturated == gsat and whole.rests >= 3 and turned.min() > 1.0
    assert (gsat > 0) == (script == "gyro-saturated" or gyro_limit is not None)


def test_turn_sums_settle_into_fixed_bins_and_notice_a_changed_decision(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from imukit.live.guidance import turns
    from imukit.live.guidance.turns import BINS, TurnSums

    monkeypatch.setattr(turns, "BLOCK", 800)
    rng = np.random.default_rng(7)
    n = 40_000  # 400 s at 100 Hz: 50 blocks
    t = np.arange(n) / 100.0
    g = rng.normal(0.0, 0.5, (n, 3))
    moving = rng.random(n) < 0.6
    bias = np.array([0.01, -0.02, 0.003])
    sums, sizes = TurnSums(), []
    for k in range(8_000, n + 1, 8_000):
        got = sums.update(t[:k], g[:k], moving[:k], bias)
        sizes.append(sums.nbytes)
        whole = TurnSums().update(t[:k], g[:k], moving[:k], bias)
        assert all(np.array_equal(x, y) for x, y in zip(got, whole, strict=True))
    # bounded: the fixed bins and the newer blocks, plus one bit per settled sample
    fixed = 3 * BINS * 2 * 8
    assert fixed < sizes[-1] < fixed + n / 8 + 5 * 800 * 3 * 24
    assert sizes[-1] - sizes[1] < 1.01 * (n - 16_000) / 8 + 5 * 800 * 3 * 24
    # a look of the whole recording that changes an old decision: summed again
    changed = moving.copy()
    changed[100:300] = ~changed[100:300]
    got = sums.update(t, g, changed, bias)
    whole = TurnSums().update(t, g, changed, bias)
    assert all(np.array_equal(x, y) for x, y in zip(got, whole, strict=True))
