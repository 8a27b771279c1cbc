"""``imukit calibrate pairs`` and ``imukit plan``."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import imukit
from imukit import ClusterModel, conditions
from imukit.calibrate import least_squares
from imukit.cli import app

runner = CliRunner()
G = 9.81


def _write_pairs(path: Path, z: np.ndarray, y: np.ndarray, labels: list[str] | None = None) -> None:
    n = y.shape[1]
    head = ["in_x", "in_y", "in_z", *[f"out_{i + 1}" for i in range(n)]]
    if labels is not None:
        head.append("condition")
    lines = ["# pairs for a test", ",".join(head)]
    for k in range(len(z)):
        cells = [repr(float(v)) for v in (*z[k], *y[k])]
        if labels is not None:
            cells.append(labels[k])
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")


def _session(
    rng: np.random.Generator, samples: int = 40
) -> tuple[np.ndarray, np.ndarray, list[str], ClusterModel]:
    truth = ClusterModel.from_errors(
        [2e-3, -1e-3, 3e-3],
        np.array([[0, 1e-3, -2e-3], [5e-4, 0, 1e-3], [2e-3, -1e-3, 0]]),
        [0.1, -0.05, 0.2],
        gain=1000.0,
    )
    z = np.repeat(conditions.static_positions(conditions.SIX_POSITIONS, g=G), samples, axis=0)
    y = truth.output(z) + rng.normal(0, 2.0, z.shape)
    labels = [p.replace(" ", "") for p in np.repeat(conditions.SIX_POSITIONS, samples)]
    return z, y, labels, truth


def test_pairs_with_conditions_writes_the_calibration_file(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    z, y, labels, truth = _session(rng)
    csv = tmp_path / "pairs.csv"
    _write_pairs(csv, z, y, labels)
    out = tmp_path / "cal.json"
    res = runner.invoke(
        app,
        [
            "calibrate",
            "pairs",
            str(csv),
            "--kind",
            "accelerometer",
            "--output-unit",
            "counts",
            "-o",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "m_11 = " in res.output and "+/-" in res.output
    assert "residuals per condition" in res.output and "+xup" in res.output
    cal = imukit.load_calibration(out).accelerometer
    assert cal is not None
    ref = least_squares(z, y, condition=labels)
    assert np.array_equal(cal.M, ref.M) and np.array_equal(cal.covariance, ref.covariance)
    assert cal.output_unit == "counts" and cal.input_unit == "m/s^2"
    assert cal.provenance.input_sha256 == hashlib.sha256(csv.read_bytes()).hexdigest()
    assert cal.provenance.source == "pairs.csv"
    assert np.all(np.abs(cal.M - truth.M) < 5 * cal.std_M)


def test_units_from_flags(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    z, y, _, _ = _session(rng, samples=5)
    csv = tmp_path / "g.csv"
    _write_pairs(csv, z / 9.80665, y)  # inputs written in g
    res = runner.invoke(
        app,
        ["calibrate", "pairs", str(csv), "--output-unit", "counts", "-o", str(tmp_path / "o.json")],
    )
    assert res.exit_code == 2 and "looks like g units" in res.output
    out = tmp_path / "c.json"
    res = runner.invoke(
        app,
        [
            "calibrate",
            "pairs",
            str(csv),
            "--input-unit",
            "g",
            "--output-unit",
            "counts",
            "-o",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    cal = imukit.load_calibration(out).accelerometer
    assert cal is not None
    ref = least_squares(z / 9.80665 * 9.80665, y)
    assert np.allclose(cal.M, ref.M, rtol=1e-12)
    # Gyro rates in deg/s are converted; given as rad/s they are refused.
    w = conditions.rate_table("x", [-90.0, 90.0], degrees=True)
    w = np.vstack(
        [
            w,
            conditions.rate_table("y", [-90.0, 90.0], degrees=True),
            conditions.rate_table("z", [-90.0, 90.0], degrees=True),
        ]
    )
    _write_pairs(tmp_path / "w.csv", np.degrees(w), np.degrees(w) * 1.01)
    res = runner.invoke(
        app,
        [
            "calibrate",
            "pairs",
            str(tmp_path / "w.csv"),
            "--kind",
            "gyroscope",
            "-o",
            str(tmp_path / "o.json"),
        ],
    )
    assert res.exit_code == 2 and "deg/s" in res.output
    res = runner.invoke(
        app,
        [
            "calibrate",
            "pairs",
            str(tmp_path / "w.csv"),
            "--kind",
            "gyroscope",
            "--input-unit",
            "deg/s",
            "--output-unit",
            "deg/s",
            "-o",
            str(tmp_path / "d.json"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "m_11 = 1.01" in res.output


def test_exit_1_when_the_data_cannot_determine_the_parameters(tmp_path: Path) -> None:
    z = conditions.static_positions(["+x up", "-x up", "+y up", "-y up"], g=G)
    _write_pairs(tmp_path / "p.csv", z, z * 1.01)
    res = runner.invoke(
        app, ["calibrate", "pairs", str(tmp_path / "p.csv"), "-o", str(tmp_path / "c.json")]
    )
    assert res.exit_code == 1
    assert "m_13" in res.output and "add positions with z up and z down" in res.output
    assert not (tmp_path / "c.json").exists()


def test_exit_2_for_unreadable_input(tmp_path: Path) -> None:
    res = runner.invoke(
        app, ["calibrate", "pairs", str(tmp_path / "missing.csv"), "-o", str(tmp_path / "o.json")]
    )
    assert res.exit_code == 2 and "cannot read" in res.output
    (tmp_path / "bad.csv").write_text("in_x,in_y,in_z,out_1\n1,2,x,4\n")
    res = runner.invoke(
        app, ["calibrate", "pairs", str(tmp_path / "bad.csv"), "-o", str(tmp_path / "o.json")]
    )
    assert res.exit_code == 2 and "line 2" in res.output
    (tmp_path / "nohead.csv").write_text("a,b\n1,2\n")
    res = runner.invoke(
        app, ["calibrate", "pairs", str(tmp_path / "nohead.csv"), "-o", str(tmp_path / "o.json")]
    )
    assert res.exit_code == 2 and "missing column" in res.output
    assert "Traceback" not in res.output


def test_warning_for_four_conditions_and_robust_flag(tmp_path: Path) -> None:
    z = conditions.static_positions(["+x up", "+y up", "+z up", "-x up"], g=G)
    _write_pairs(tmp_path / "p.csv", z, z * 1.01 + 0.1)
    res = runner.invoke(
        app, ["calibrate", "pairs", str(tmp_path / "p.csv"), "-o", str(tmp_path / "o.json")]
    )
    assert res.exit_code == 0
    assert "warning" in res.output and "cannot be estimated without sigma" in res.output
    assert "(unknown)" in res.output
    rng = np.random.default_rng(2)
    zz, y, labels, truth = _session(rng, samples=10)
    zz = np.vstack([zz, conditions.static_positions(["+x up"] * 10, g=G)])
    y = np.vstack([y, y[:10] + 500.0])  # a mislabelled position
    labels = [*labels, *(["bad"] * 10)]
    _write_pairs(tmp_path / "r.csv", zz, y, labels)
    out = tmp_path / "r.json"
    res = runner.invoke(
        app,
        [
            *("calibrate", "pairs", str(tmp_path / "r.csv"), "--robust"),
            *("--output-unit", "counts", "-o", str(out)),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "down-weighted by the robust fit: bad" in res.output
    # The mislabelled condition (500 counts off) does not drag the fit: truth within 5 std.
    cal = imukit.load_calibration(out).accelerometer
    assert cal is not None
    assert np.all(np.abs(cal.theta - np.column_stack([truth.M, truth.b]).ravel()) < 5 * cal.std)


def test_kalman_method(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    z, y, labels, _ = _session(rng, samples=20)
    _write_pairs(tmp_path / "p.csv", z, y, labels)
    out = tmp_path / "k.json"
    res = runner.invoke(
        app,
        [
            "calibrate",
            "pairs",
            str(tmp_path / "p.csv"),
            "--method",
            "kalman",
            "--sigma",
            "2",
            "--output-unit",
            "counts",
            "-o",
            str(out),
        ],
    )
    try:
        from imukit.calibrate import kalman  # noqa: F401
    except ImportError:
        assert res.exit_code == 2 and "not available in this build" in res.output
        return
    assert res.exit_code == 0, res.output
    cal = imukit.load_calibration(out).accelerometer
    assert cal is not None and cal.method == "kalman"
    ref = least_squares(z, y, sigma=2.0)
    # Constant parameters: the filter equals least squares with sigma = measurement std.
    assert np.allclose(cal.M, ref.M, rtol=1e-6, atol=1e-6)


def test_plan_prints_predicted_std() -> None:
    res = runner.invoke(
        app,
        [
            "plan",
            "--positions",
            ",".join(conditions.SIX_POSITIONS),
            "--sigma",
            "0.01",
            "--samples",
            "100",
            "--sensors",
            "2",
            "--g",
            "9.81",
        ],
    )
    assert res.exit_code == 0, res.output
    expected = 0.01 / (9.81 * np.sqrt(200))
    assert f"m_11   {expected:.3e}" in res.output
    assert f"b_2    {0.01 / np.sqrt(600):.3e}" in res.output
    assert "D-efficiency 1.0000" in res.output
    res = runner.invoke(app, ["plan", "--d-optimal", "8"])
    assert res.exit_code == 0 and "b_3" in res.output
    # D-optimal on the sphere |z| = g: Z Z^T = diag(K g^2 / 3, ..., K), so std(m) =
    # sigma / (g sqrt(K / 3)) and std(b) = sigma / sqrt(K).
    assert f"m_22   {0.01 / (9.80665 * np.sqrt(8 / 3)):.3e}" in res.output
    assert f"b_3    {0.01 / np.sqrt(8):.3e}" in res.output
    res = runner.invoke(app, ["plan", "--positions", "+x up,-x up,+y up,-y up"])
    assert res.exit_code == 1 and "m_13" in res.output
    res = runner.invoke(app, ["plan"])
    assert res.exit_code == 2


def test_plan_from_csv(tmp_path: Path) -> None:
    z = conditions.static_positions(conditions.SIX_POSITIONS, g=G)
    lines = ["in_x,in_y,in_z,samples", *[f"{a},{b},{c},50" for a, b, c in z]]
    (tmp_path / "plan.csv").write_text("\n".join(lines) + "\n")
    res = runner.invoke(app, ["plan", str(tmp_path / "plan.csv"), "--sigma", "0.02"])
    assert res.exit_code == 0, res.output
    assert f"{0.02 / np.sqrt(300):.3e}" in res.output
    data = json.dumps(res.output)
    assert "Traceback" not in data


@pytest.mark.parametrize("flag", ["--help"])
def test_help(flag: str) -> None:
    for cmd, options in (
        (["calibrate", "pairs"], ("--kind", "--output", "--robust", "--input-unit")),
        (["plan"], ("--d-optimal", "--positions")),
    ):
        res = runner.invoke(app, [*cmd, flag])
        assert res.exit_code == 0
        assert f"Usage: imukit {' '.join(cmd)}" in res.output
        assert all(o in res.output for o in options), res.output


def test_raw_counts_without_an_output_unit_are_labelled_counts(tmp_path: Path) -> None:
    z, y, labels, _ = _session(np.random.default_rng(11))
    pairs = tmp_path / "pairs.csv"
    _write_pairs(pairs, z, np.round(y), labels)
    out = tmp_path / "cal.json"
    result = runner.invoke(app, ["calibrate", "pairs", str(pairs), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "taken as raw counts" in result.output
    assert imukit.load_calibration(out).accelerometer.output_unit == "counts"
    # Values that are not whole numbers keep the default SI label.
    _write_pairs(pairs, z, y / 1000.0, labels)
    result = runner.invoke(app, ["calibrate", "pairs", str(pairs), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "raw counts" not in result.output
    assert imukit.load_calibration(out).accelerometer.output_unit == "m/s^2"


def test_calibrate_thermal_says_what_is_not_determined_in_its_flags(tmp_path: Path) -> None:
    """The fit's "not determined" lines and notes name the API's keywords (``base=``):
    the command line shows its flag (``--base``), as its other messages do."""
    soak = tmp_path / "soak.csv"
    r = CliRunner().invoke(app, ["simulate", "thermal", "-o", str(soak), "--duration", "300"])
    assert r.exit_code == 0, r.output
    args = ["calibrate", "thermal", str(soak), "-o", str(tmp_path / "t.json"), "--kind", "both"]
    r = CliRunner().invoke(app, [*args, "--model", "polynomial", "--order", "2"])
    assert r.exit_code == 0, r.output
    said = [ln for ln in r.output.splitlines() if "not determined" in ln]
    assert len(said) == 4 and any("(--base)" in ln for ln in said), r.output
    assert "base=" not in r.output
