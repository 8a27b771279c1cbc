"""``imukit apply``: streaming compensation with units checked and atomic output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import imukit
import imukit.io as io
from imukit.calibrate import Calibration, GSensitivity
from imukit.calibration import stream
from imukit.calibration.file import save_calibration
from imukit.calibration.match import CalibrationMismatchError
from imukit.calibration.result import ImuCalibration
from imukit.calibration.stream import apply_calibration
from imukit.cli import app
from imukit.io.recording import Recording

runner = CliRunner()


def _cal(kind: str, m: np.ndarray, b: np.ndarray, out_unit: str) -> Calibration:
    n = m.shape[0]
    return Calibration(
        m,
        b,
        np.zeros((4 * n, 4 * n)),
        np.zeros((5, n)),
        np.full(n, 0.01),
        10,
        1.0,
        kind=kind,
        output_unit=out_unit,
    )  # type: ignore[arg-type]


def _truth(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.normal(0, 5, (n, 3))
    w = rng.normal(0, 1, (n, 3))
    return a, w


@pytest.fixture
def counts_setup(tmp_path: Path) -> tuple[Path, Path, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(42)
    m_a = 2048 / 9.80665 * (np.eye(3) + 0.01 * rng.standard_normal((3, 3)))
    b_a = rng.normal(0, 20, 3)
    m_g = 16.4 * 180 / np.pi * (np.eye(3) + 0.01 * rng.standard_normal((3, 3)))
    b_g = rng.normal(0, 5, 3)
    s_g = 0.5 * rng.standard_normal((3, 3))  # counts per m/s^2
    cal = ImuCalibration(
        accelerometer=_cal("accelerometer", m_a, b_a, "counts"),
        gyroscope=_cal("gyroscope", m_g, b_g, "counts"),
        g_sensitivity=GSensitivity(s_g, output_unit="counts"),
    )
    cal_path = tmp_path / "cal.json"
    save_calibration(cal, cal_path)
    a, w = _truth(5_000)
    raw_a = a @ m_a.T + b_a
    raw_g = w @ m_g.T + a @ s_g.T + b_g
    t = np.arange(len(a)) / 200.0
    rec = Recording(t=t, accel=raw_a, gyro=raw_g, units={"accel": "counts", "gyro": "counts"})
    data = tmp_path / "raw.csv"
    io.write_csv(data, rec)
    return cal_path, data, a, w


def test_apply_compensates_with_g_sensitivity(
    counts_setup: tuple[Path, Path, np.ndarray, np.ndarray], tmp_path: Path
) -> None:
    cal_path, data, a, w = counts_setup
    out = tmp_path / "out.csv"
    res = runner.invoke(
        app, ["apply", str(cal_path), str(data), "-o", str(out), "--chunk-rows", "700"]
    )
    assert res.exit_code == 0, res.output
    back = io.read(out)
    assert back.units["accel"] == "m/s^2" and back.units["gyro"] == "rad/s"
    # the inverse of the forward model is the identity up to rounding: condition ~1, values
    # of order 1e4 counts, so 1e-10 relative is a loose bound on float64 round-off
    np.testing.assert_allclose(back.accel, a, rtol=0, atol=1e-10 * 50)
    np.testing.assert_allclose(back.gyro, w, rtol=0, atol=1e-10 * 10)
    meta = back.source["metadata"]
    assert meta["calibration_sha256"] == stream.file_sha256(cal_path)
    assert meta["compensated"] == "accelerometer, gyroscope"
    assert meta["g_sensitivity"].startswith("applied")


def test_python_apply_uses_calibration_compensate(
    counts_setup: tuple[Path, Path, np.ndarray, np.ndarray],
) -> None:
    cal_path, data, _, _ = counts_setup
    cal = imukit.load_calibration(cal_path)
    rec = io.read(data)
    out = apply_calibration(cal, rec, kinds=["accelerometer"])
    np.testing.assert_array_equal(out.accel, cal["accelerometer"].compensate(rec.accel))
    np.testing.assert_array_equal(out.gyro, rec.gyro)  # not asked: untouched


def test_wrong_kind_and_wrong_units_exit_2_without_output(
    counts_setup: tuple[Path, Path, np.ndarray, np.ndarray], tmp_path: Path
) -> None:
    cal_path, _, a, w = counts_setup
    acc_only = tmp_path / "acc.json"
    save_calibration(imukit.load_calibration(cal_path)["accelerometer"], acc_only)
    gyro_data = tmp_path / "gyro.csv"
    io.write_csv(gyro_data, Recording(t=np.arange(10.0), gyro=w[:10], units={"gyro": "counts"}))
    out = tmp_path / "o.csv"
    res = runner.invoke(app, ["apply", str(acc_only), str(gyro_data), "-o", str(out)])
    assert res.exit_code == 2
    assert "wrong kind" in res.output
    assert not out.exists()
    si_data = tmp_path / "si.csv"
    io.write_csv(
        si_data,
        Recording(
            t=np.arange(10.0), accel=a[:10], gyro=w[:10], units={"accel": "m/s^2", "gyro": "rad/s"}
        ),
    )
    res = runner.invoke(app, ["apply", str(cal_path), str(si_data), "-o", str(out)])
    assert res.exit_code == 2
    assert "counts" in res.output
    assert not out.exists()
    assert list(tmp_path.glob(".o.csv.*")) == []


def test_corrupt_input_leaves_no_partial_output(
    counts_setup: tuple[Path, Path, np.ndarray, np.ndarray], tmp_path: Path
) -> None:
    cal_path, data, _, _ = counts_setup
    lines = data.read_text().splitlines()
    lines[4000] = "garbage"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.csv"
    out.write_text("previous content\n")
    res = runner.invoke(
        app, ["apply", str(cal_path), str(bad), "-o", str(out), "--chunk-rows", "500"]
    )
    assert res.exit_code == 2
    assert "line 4001" in res.output
    assert out.read_text() == "previous content\n"  # untouched, not half overwritten
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.csv")] == []


def test_pairs_table_is_compensated(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    m = np.eye(3) * 1.01 + 0.002 * rng.standard_normal((3, 3))
    b = np.array([0.1, -0.05, 0.2])
    cal_path = tmp_path / "acc.json"
    save_calibration(_cal("accelerometer", m, b, "m/s^2"), cal_path)
    z_in = rng.normal(0, 9.8, (24, 3))
    z_out = z_in @ m.T + b
    pairs = tmp_path / "pairs.csv"
    with open(pairs, "w") as f:
        f.write("in_x,in_y,in_z,out_1,out_2,out_3,condition\n")
        for k in range(24):
            f.write(",".join(repr(float(v)) for v in [*z_in[k], *z_out[k]]) + f",c{k % 6}\n")
    out = tmp_path / "out.csv"
    res = runner.invoke(app, ["apply", str(cal_path), str(pairs), "-o", str(out)])
    assert res.exit_code == 0, res.output
    back = io.read(out)
    np.testing.assert_allclose(back.accel, z_in, rtol=0, atol=1e-12 * 50)
    np.testing.assert_array_equal(back.extra["in_x"], z_in[:, 0])
    assert list(back.extra["condition"][:2]) == ["c0", "c1"]


def test_gyro_deg_per_s_calibration_is_converted(tmp_path: Path) -> None:
    # a calibration made from deg/s data (input and output in deg/s) applied to a
    # recording read in SI: the apply converts both ways, the result is rad/s
    rng = np.random.default_rng(9)
    m = np.eye(3) + 0.01 * rng.standard_normal((3, 3))
    b = np.array([0.5, -0.3, 0.1])  # deg/s
    n = 3
    cal = Calibration(
        m,
        b,
        np.zeros((4 * n, 4 * n)),
        np.zeros((5, n)),
        np.ones(n),
        5,
        1.0,
        kind="gyroscope",
        input_unit="deg/s",
        output_unit="deg/s",
    )
    w = rng.normal(0, 0.5, (50, 3))  # rad/s
    raw_deg = np.degrees(w) @ m.T + b
    rec = Recording(t=np.arange(50.0), gyro=np.radians(raw_deg), units={"gyro": "rad/s"})
    out = apply_calibration(ImuCalibration(gyroscope=cal), rec)
    np.testing.assert_allclose(out.gyro, w, rtol=0, atol=1e-13)
    with pytest.raises(CalibrationMismatchError, match="wrong kind"):
        apply_calibration(
            ImuCalibration(gyroscope=cal),
            Recording(accel=np.zeros((3, 3)), units={"accel": "m/s^2"}),
        )


def test_outputs_in_calibration_unit() -> None:
    # SI outputs are taken as they are (no copy: apply, rezero and monitor pass
    # whole recordings), deg/s are converted from the recording's rad/s, and a
    # raw-counts calibration refuses physical samples (and the reverse)
    from imukit.calibration.match import outputs_in_calibration_unit

    rng = np.random.default_rng(4)
    data = rng.normal(0, 1, (20, 3))
    si = _cal("gyroscope", np.eye(3), np.zeros(3), "rad/s")
    assert outputs_in_calibration_unit(si, data, "rad/s") is data
    deg = _cal("gyroscope", np.eye(3), np.zeros(3), "deg/s")
    np.testing.assert_allclose(
        outputs_in_calibration_unit(deg, data, "rad/s"), np.degrees(data), rtol=1e-15
    )
    counts = _cal("gyroscope", np.eye(3), np.zeros(3), "counts")
    assert outputs_in_calibration_unit(counts, data, "counts") is data
    with pytest.raises(CalibrationMismatchError, match="in 'counts' but the recording"):
        outputs_in_calibration_unit(counts, data, "rad/s")
    with pytest.raises(CalibrationMismatchError, match="samples are in 'counts'"):
        outputs_in_calibration_unit(si, data, "counts")


def test_raw_units_come_from_the_calibration(
    counts_setup: tuple[Path, Path, np.ndarray, np.ndarray], tmp_path: Path
) -> None:
    cal_path, data, a, _ = counts_setup
    bare = tmp_path / "bare.csv"  # the same counts without the '# units:' line
    bare.write_text("".join(ln for ln in data.open() if not ln.startswith("# units")))
    out = tmp_path / "out.csv"
    args = ["apply", str(cal_path), str(bare), "-o", str(out), "--no-progress"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "accel unit" not in r.output and "gyro unit" not in r.output
    np.testing.assert_allclose(io.read(out).accel, a, atol=1e-9 * np.abs(a).max())
    # SI data and a calibration in counts: the data contradict the file, and it says so
    si = tmp_path / "si.csv"
    t = np.arange(len(a)) / 200.0
    np.savetxt(si, np.column_stack([t, a]), delimiter=",", header="t,ax,ay,az", comments="")
    r = runner.invoke(app, ["apply", str(cal_path), str(si), "-o", str(out), "--no-progress"])
    assert "the calibration's raw outputs are in counts" in r.output and "look like" in r.output


def test_times_are_written_in_shortest_round_trip_text(tmp_path: Path) -> None:
    from hypothesis import given, settings
    from hypothesis import strategies as st

    t = np.array([0.0, 1e-300, 0.01, 0.02984, 1 / 3, 123456.789])
    path = tmp_path / "t.csv"
    io.write_csv(path, Recording(t=t, accel=np.ones((len(t), 3)), units={"accel": "m/s^2"}))
    text = path.read_text()
    assert "0.02984," in text and "0.029839999999999998" not in text
    np.testing.assert_array_equal(io.read(path).t, t)

    @settings(max_examples=50)
    @given(st.lists(st.floats(-1e150, 1e150), min_size=1, max_size=20))
    def exact(values: list[float]) -> None:
        a = np.array(values)[:, None] * np.ones(3)
        io.write_csv(path, Recording(accel=a, units={"accel": "m/s^2"}))
        back = io.read(path, rate=1.0, accel_unit="m/s^2")
        np.testing.assert_array_equal(back.accel, a)

    exact()


def test_a_field_calibration_applied_to_its_own_recording_takes_its_units(
    tmp_path: Path,
) -> None:
    """The recording states no units; the calibration made from it does: no guessing notes."""
    sim_csv = tmp_path / "hh.csv"
    r = runner.invoke(app, ["simulate", "handheld", "-o", str(sim_csv), "--seed", "5"])
    assert r.exit_code == 0, r.output
    bare = tmp_path / "bare.csv"
    bare.write_text("".join(ln for ln in sim_csv.open() if not ln.startswith("#")))
    cal_path = tmp_path / "cal.json"
    r = runner.invoke(app, ["calibrate", "field", str(bare), "-o", str(cal_path)])
    assert r.exit_code == 0, r.output
    cal = imukit.load_calibration(cal_path)
    assert (cal["accelerometer"].output_unit, cal["gyroscope"].output_unit) == ("m/s^2", "rad/s")
    out = tmp_path / "out.csv"
    r = runner.invoke(app, ["apply", str(cal_path), str(bare), "-o", str(out), "--no-progress"])
    assert r.exit_code == 0, r.output
    assert "accel unit not given" not in r.output and "gyro unit not given" not in r.output
    back = io.read(out)
    assert back.accel is not None and back.gyro is not None
    # compensated rests: the specific force's norm is gravity to the calibration's accuracy
    norms = np.linalg.norm(back.accel, axis=1)
    assert abs(float(np.median(norms)) - 9.81) < 0.05


def test_apply_refuses_a_deg_c_column_for_models_in_counts(tmp_path: Path) -> None:
    """Models fitted on the thermometer's counts (``--temperature-column
    thermometer_counts --temperature-unit counts``) applied to the simulator's file: its
    temperature column is temp_c, stated in deg C. It was read as counts (-20 "counts"
    inside the fitted [-2000, 6000]): silently wrong; now refused, exit 2, nothing
    written, and ``--columns`` naming the thermometer applies it."""
    soak = tmp_path / "soak.csv"
    r = runner.invoke(
        app,
        ["simulate", "thermal", "-o", str(soak), "--duration", "300",
         "--thermometer-scale", "0.01,0"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    cal = tmp_path / "cal.json"
    r = runner.invoke(
        app,
        ["calibrate", "thermal", str(soak), "-o", str(cal), "--model", "polynomial",
         "--order", "2", "--temperature-unit", "counts",
         "--temperature-column", "thermometer_counts"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    out = tmp_path / "out.csv"
    r = runner.invoke(app, ["apply", str(cal), str(soak), "-o", str(out), "--no-progress"])
    assert r.exit_code == 2 and "states its temperature column in degC" in r.output, r.output
    assert "--columns" in r.output and not out.exists()
    v = runner.invoke(app, ["validate", str(cal), str(soak)])
    assert v.exit_code == 2 and "--columns" not in v.output, v.output  # validate has none
    cols = "t,ax,ay,az,gx,gy,gz,_,temp"
    r = runner.invoke(
        app, ["apply", str(cal), str(soak), "-o", str(out), "--no-progress", "--columns", cols]
    )
    assert r.exit_code == 0, r.output
    written = io.read(out)
    counts = np.loadtxt(soak, delimiter=",", skiprows=2)[:, 8]
    assert written.temperature is not None
    np.testing.assert_array_equal(written.temperature, counts)
