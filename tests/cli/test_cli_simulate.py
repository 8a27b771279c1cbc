"""``imukit simulate``: end to end, determinism, and bad usage (exit 2, no traceback)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from imukit import sim
from imukit.cli import app

runner = CliRunner()


def _run(*args: str | Path) -> tuple[int, str]:
    result = runner.invoke(app, [str(a) for a in args])
    # a user mistake must end in a clean exit, never an unhandled exception
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result.exit_code, result.output


def test_handheld_end_to_end(tmp_path: Path) -> None:
    csv, truth = tmp_path / "session.csv", tmp_path / "truth.json"
    code, out = _run(
        "simulate",
        "handheld",
        "-o",
        csv,
        "--truth",
        truth,
        "--seed",
        "1",
        "--poses",
        "4",
        "--rest",
        "1",
        "--rotation",
        "1",
    )
    assert code == 0, out
    assert "session.csv" in out and "m/s^2" in out
    rec = sim.read_csv(csv)
    imu, doc = sim.read_truth(truth)
    assert imu == sim.ImuTruth.mems(seed=1)
    assert doc["scenario"] == "handheld" and doc["seed"] == 1
    assert rec.t.size == doc["n_samples"] == doc["known"]["rests"][-1][1]
    assert len(doc["known"]["rests"]) == 5
    # the CLI gives what the API gives
    run = sim.handheld(imu, 4, rest_s=1.0, rotation_s=1.0, seed=1)
    assert np.array_equal(rec.accel, run.accel) and np.array_equal(rec.gyro, run.gyro)


def test_same_seed_same_files_and_default_truth_path(tmp_path: Path) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for p in (a, b):
        code, out = _run(
            "simulate", "tumble", "-o", p, "--positions", "12", "--seed", "3", "--duration", "0.5"
        )
        assert code == 0, out
    assert a.read_bytes() == b.read_bytes()
    ta, tb = tmp_path / "a.truth.json", tmp_path / "b.truth.json"
    assert ta.read_bytes() == tb.read_bytes()
    assert json.loads(ta.read_text())["known"]["positions"] == 12


@pytest.mark.parametrize("positions", ["6", "24", "9"])
def test_tumble_positions(tmp_path: Path, positions: str) -> None:
    csv, truth = tmp_path / "t.csv", tmp_path / "t.json"
    code, out = _run(
        "simulate",
        "tumble",
        "-o",
        csv,
        "--truth",
        truth,
        "--positions",
        positions,
        "--duration",
        "0.2",
        "--imu",
        "ideal",
    )
    assert code == 0, out
    doc = json.loads(truth.read_text())
    assert doc["known"]["positions"] == int(positions)
    rec = sim.read_csv(csv)
    f = np.array(doc["known"]["specific_force_m_s2"])
    for (start, stop), fp in zip(doc["known"]["ranges"], f, strict=True):
        np.testing.assert_allclose(
            rec.accel[start:stop], np.tile(fp, (stop - start, 1)), atol=1e-12
        )
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), doc["environment"]["gravity_m_s2"])


def test_counts_units_and_rate_table(tmp_path: Path) -> None:
    csv, truth = tmp_path / "r.csv", tmp_path / "r.json"
    code, out = _run(
        "simulate",
        "rate-table",
        "-o",
        csv,
        "--truth",
        truth,
        "--units",
        "counts",
        "--rates=-100,100",
        "--axes",
        "-z,x",
        "--duration",
        "0.5",
    )
    assert code == 0, out
    first = csv.read_text().splitlines()[0]
    assert first == "# units: t=s, accel=counts, gyro=counts"
    doc = json.loads(truth.read_text())
    assert doc["units"] == {"t": "s", "accel": "counts", "gyro": "counts"}
    assert doc["known"]["axes_body"] == [[0, 0, -1], [0, 0, -1], [1, 0, 0], [1, 0, 0]]
    np.testing.assert_allclose(
        doc["known"]["table_rates_rad_s"], np.radians([-100, 100, -100, 100])
    )
    rec = sim.read_csv(csv)
    assert np.array_equal(rec.gyro, np.round(rec.gyro))
    # 100 deg/s about -z reads about -1640 LSB on gz (16.4 LSB per deg/s, +/- a few %)
    start, stop = doc["known"]["ranges"][1]
    assert abs(rec.gyro[start:stop, 2].mean() + 1640.0) < 80


def test_imu_from_reuses_a_truth(tmp_path: Path) -> None:
    first, second = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _run("simulate", "tumble", "-o", first, "--imu-seed", "7", "--duration", "0.2")[0] == 0
    code, out = _run(
        "simulate",
        "handheld",
        "-o",
        second,
        "--imu-from",
        tmp_path / "a.truth.json",
        "--poses",
        "2",
        "--seed",
        "5",
    )
    assert code == 0, out
    assert sim.read_truth(tmp_path / "b.truth.json")[0] == sim.ImuTruth.mems(seed=7)


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "handheld", "-o", "{d}/x.csv", "--units", "furlongs"],
        ["simulate", "handheld"],  # no -o
        ["simulate", "handheld", "-o", "{d}/x.csv", "--poses", "0"],
        ["simulate", "handheld", "-o", "{d}/x.csv", "--rest", "-1"],
        ["simulate", "handheld", "-o", "{d}/x.csv", "--rate", "0"],
        ["simulate", "handheld", "-o", "{d}/x.csv", "--latitude", "91"],
        ["simulate", "handheld", "-o", "{d}/x.csv", "--seed", "-3"],
        ["simulate", "tumble", "-o", "{d}/x.csv", "--positions", "six"],
        ["simulate", "tumble", "-o", "{d}/x.csv", "--duration", "0"],
        ["simulate", "tumble", "-o", "{d}/x.csv", "--imu", "ideal", "--units", "counts"],
        ["simulate", "tumble", "-o", "{d}/x.csv", "--truth", "{d}/x.csv"],
        ["simulate", "tumble", "-o", "{d}/missing/x.csv"],
        ["simulate", "tumble", "-o", "{d}/x.csv", "--imu-from", "{d}/nope.json"],
        ["simulate", "tumble", "-o", "{d}/x.csv", "--imu-from", "{d}/bad.json"],
        ["simulate", "rate-table", "-o", "{d}/x.csv", "--axes", "w"],
        ["simulate", "rate-table", "-o", "{d}/x.csv", "--rates", "fast"],
        ["simulate", "warp-drive", "-o", "{d}/x.csv"],
    ],
)
def test_bad_usage_exits_2_without_traceback_or_files(tmp_path: Path, args: list[str]) -> None:
    (tmp_path / "bad.json").write_text("{ not json")
    code, out = _run(*[a.format(d=tmp_path) for a in args])
    assert code == 2, out
    assert "Traceback" not in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]  # nothing half-written


def test_the_installed_entry_point_runs(tmp_path: Path) -> None:
    csv = tmp_path / "s.csv"
    cmd = [
        sys.executable,
        "-c",
        "from imukit.cli import main; main()",
        "simulate",
        "handheld",
        "-o",
        str(csv),
        "--poses",
        "2",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    # The entry point writes what the API makes (default seed and IMU, 2 poses).
    imu, doc = sim.read_truth(tmp_path / "s.truth.json")
    rec = sim.read_csv(csv)
    run = sim.handheld(imu, 2, seed=doc["seed"])
    assert np.array_equal(rec.accel, run.accel) and np.array_equal(rec.gyro, run.gyro)
    bad = subprocess.run(
        [*cmd[:4], "--rate", "nan", "-o", str(csv)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_rates_beyond_the_range_are_noted(tmp_path: Path) -> None:
    code, out = _run(
        "simulate",
        "rate-table",
        "-o",
        tmp_path / "r.csv",
        "--rates",
        "2500",
        "--axes",
        "z",
        "--duration",
        "0.2",
    )
    assert code == 0
    assert "saturation" in out and "gyroscope" in out


@pytest.mark.parametrize(
    ("scenario", "kind"), [("tumble", "accelerometer"), ("rate-table", "gyroscope")]
)
def test_pairs_feed_calibrate_pairs_and_recover_the_truth(
    tmp_path: Path, scenario: str, kind: str
) -> None:
    from imukit import load_calibration

    csv, pairs, cal = tmp_path / "s.csv", tmp_path / "p.csv", tmp_path / "cal.json"
    extra = ["--positions", "24"] if scenario == "tumble" else []
    out = runner.invoke(
        app,
        [
            "simulate",
            scenario,
            "-o",
            str(csv),
            "--pairs",
            str(pairs),
            "--units",
            "counts",
            "--seed",
            "5",
            *extra,
        ],
    )
    assert out.exit_code == 0, out.output
    head = pairs.read_text().splitlines()[1].split(",")
    assert head[:6] == ["in_x", "in_y", "in_z", "out_1", "out_2", "out_3"]
    assert ("condition" in head) == (scenario == "tumble")  # rate-table inputs vary in a segment
    out = runner.invoke(app, ["calibrate", "pairs", str(pairs), "--kind", kind, "-o", str(cal)])
    assert out.exit_code == 0, out.output
    est = getattr(load_calibration(cal), kind)
    assert est.output_unit == "counts"
    truth, _ = sim.read_truth(csv.with_suffix(".truth.json"))
    true = getattr(truth, kind).model.cluster
    # Errors within a few std (the simulated bias instability drifts within the run).
    z = (np.column_stack([est.M, est.b]) - np.column_stack([true.M, true.b])) / np.column_stack(
        [est.std_M, est.std_b]
    )
    assert np.max(np.abs(z)) < 8


def test_pairs_refused_for_a_handheld_session(tmp_path: Path) -> None:
    run = sim.handheld(sim.ImuTruth.ideal(), 3, seed=1)
    with pytest.raises(ValueError, match="no known conditions"):
        sim.write_pairs(tmp_path / "p.csv", run, "accelerometer")
    assert not (tmp_path / "p.csv").exists()


def test_gyro_g_sensitivity_flag_reaches_the_truth(tmp_path: Path) -> None:
    out = runner.invoke(
        app,
        [
            "simulate",
            "handheld",
            "-o",
            str(tmp_path / "h.csv"),
            "--poses",
            "3",
            "--gyro-g-sensitivity",
            "1e-4",
        ],
    )
    assert out.exit_code == 0, out.output
    truth, doc = sim.read_truth(tmp_path / "h.truth.json")
    assert truth.gyroscope.g_sensitivity is not None
    # The flag's 1-sigma drew exactly the API's S_g for the same seed.
    ref = sim.ImuTruth.mems(doc["seed"], gyro_g_sensitivity=1e-4).gyroscope.g_sensitivity
    np.testing.assert_array_equal(truth.gyroscope.g_sensitivity, ref)
    assert np.any(truth.gyroscope.g_sensitivity != 0)
    bad = runner.invoke(
        app,
        [
            "simulate",
            "handheld",
            "-o",
            str(tmp_path / "i.csv"),
            "--imu",
            "ideal",
            "--gyro-g-sensitivity",
            "1e-4",
        ],
    )
    assert bad.exit_code == 2 and "goes with --imu mems" in bad.output


@pytest.mark.parametrize("units", ["si", "counts"])
def test_the_default_handheld_session_calibrates_without_a_warning(
    tmp_path: Path, units: str
) -> None:
    """Issue 24 §5: `simulate handheld` by default made 13 rests, and `calibrate field`
    warned "15 or more recommended" on imukit's own example session."""
    rec = tmp_path / "s.csv"
    r = runner.invoke(app, ["simulate", "handheld", "-o", str(rec), "--units", units])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["calibrate", "field", str(rec), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 0, r.output
    assert "recommended" not in r.output, r.output
    if units == "si":
        assert "warning" not in r.output.lower(), r.output


def test_simulate_thermal_help_names_the_header_it_writes(tmp_path: Path) -> None:
    """The -o help says the columns the file has (it said ``t, temperature, ax..az``, a
    name and an order the file never had) and the rate the command uses."""
    out = tmp_path / "soak.csv"
    r = CliRunner().invoke(app, ["simulate", "thermal", "-o", str(out), "--duration", "60"])
    assert r.exit_code == 0, r.output
    lines = out.read_text().splitlines()
    assert lines[0].startswith("# units:")
    help_text = CliRunner().invoke(app, ["simulate", "thermal", "--help"]).output
    assert lines[1] in help_text.split() and len(lines) - 2 == 600  # 60 s at 10 Hz
    assert "At 10 Hz unless --rate says otherwise" in help_text
