"""``imukit apply`` of a calibration with a magnetometer block to a PX4 ULog: the log's
magnetometer topic (``sensor_mag``, its own rate and stamps) is compensated into a CSV
of its own, as a magnetometer-only CSV is, beside the IMU's.

Logs: PX4's real sample log as it is, and that log written again by pyulog's own
writer with a simulated magnetometer (known hard and soft iron and misalignment) in
its ``sensor_mag``, or without its magnetometer topics.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from imukit import sim
from imukit.calibrate import calibrate_field, magnetometer
from imukit.calibrate.magnetometer import ImuRests
from imukit.calibration.apply import compensate
from imukit.calibration.file import save_calibration
from imukit.calibration.result import ImuCalibration
from imukit.cli import app
from imukit.io import read
from imukit.io.magnetometer import read_magnetometer
from imukit.sim.magnetic import field_frame, handheld_magnetometer
from imukit.units import MAG_UNITS
from support.bad_input import check_row
from support.realdata import PX4_ULOG
from support.ulog import rewrite_ulog

pytest.importorskip("pyulog", reason="pyulog (extra 'px4') not installed")
pytestmark = pytest.mark.skipif(
    not PX4_ULOG.exists(), reason="the shared real recordings are not here"
)

runner = CliRunner()
GAUSS = MAG_UNITS["Gauss"]
T0_US = 30_000_000
"""Where the simulated magnetometer's stamps start on the log's clock (us)."""


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    d = tmp_path_factory.mktemp("ulogmag")
    run = sim.handheld(sim.ImuTruth.mems(seed=5), 20, seed=5)
    ms = handheld_magnetometer(run, seed=5, rate_hz=80.0)
    fc = calibrate_field(run.t, run.accel, run.gyro, latitude=run.environment.latitude)
    comp = compensate(fc.to_file(), run.accel, run.gyro)
    imu = ImuRests(run.t, comp.accelerometer, comp.gyroscope, fc.statics.intervals)
    cal = magnetometer(ms.mag, unit="uT", t=ms.t, field_norm=50.0, imu=imu)
    aligned = dataclasses.replace(fc.to_file(), magnetometer=cal)
    paths = {"all": d / "all.json", "mag_only": d / "mag_only.json"}
    save_calibration(aligned, paths["all"])
    save_calibration(ImuCalibration(magnetometer=cal), paths["mag_only"])
    stamp = (T0_US + np.round(ms.t * 1e6)).astype(np.uint64)
    gauss = (ms.mag * 1e-6 / GAUSS).astype(np.float32)  # as PX4 logs it: float gauss
    sim_log = d / "sim.ulg"
    rewrite_ulog(
        PX4_ULOG,
        sim_log,
        replace={
            ("sensor_mag", 0): {
                "timestamp": stamp + 40,
                "timestamp_sample": stamp,
                "x": gauss[:, 0],
                "y": gauss[:, 1],
                "z": gauss[:, 2],
            }
        },
    )
    paths["sim"] = sim_log
    paths["no_sensor_mag"] = d / "no_sensor_mag.ulg"
    rewrite_ulog(PX4_ULOG, paths["no_sensor_mag"], drop=("sensor_mag",))
    # sensor_mag's timestamp_sample running backwards over five samples (its timestamp,
    # which pyulog's writer orders the messages by, in order)
    back = stamp.copy()
    back[300:305] = back[300:305][::-1]
    paths["backwards"] = d / "backwards.ulg"
    rewrite_ulog(
        PX4_ULOG,
        paths["backwards"],
        replace={
            ("sensor_mag", 0): {
                "timestamp": stamp + 40,
                "timestamp_sample": back,
                "x": gauss[:, 0],
                "y": gauss[:, 1],
                "z": gauss[:, 2],
            }
        },
    )
    paths["no_mag"] = d / "no_mag.ulg"
    rewrite_ulog(PX4_ULOG, paths["no_mag"], drop=("sensor_mag", "vehicle_magnetometer"))
    return {"run": run, "ms": ms, "aligned": aligned, "gauss": gauss, "paths": paths, "dir": d}


def _angles_deg(h: np.ndarray, truth: np.ndarray) -> np.ndarray:
    c = np.sum(h * truth, axis=1) / (np.linalg.norm(h, axis=1) * np.linalg.norm(truth, axis=1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def test_real_log_sensor_mag_is_compensated_beside_the_imu(session: dict) -> None:
    from pyulog import ULog  # type: ignore[import-untyped]

    out = session["dir"] / "real.csv"
    res = runner.invoke(app, ["apply", str(session["paths"]["all"]), str(PX4_ULOG), "-o", str(out)])
    assert res.exit_code == 0, res.output
    mag_out = out.with_name("real.magnetometer.csv")
    assert f"-> {mag_out}" in res.output
    imu = read(out)
    assert len(imu) == 1298 and imu.accel is not None  # sensor_combined, as before
    assert f"# magnetometer_stream: {mag_out.resolve()}" in out.read_text()
    text = mag_out.read_text()
    assert (
        "# magnetometer_frame: imu" in text and "t [ns],mx [T],my [T],mz [T]" in text
    )  # the IMU file's clock
    assert "# input_format: ulog" in text
    back = read_magnetometer(mag_out)
    log = ULog(str(PX4_ULOG), ["sensor_mag"])
    d = next(x for x in log.data_list if x.name == "sensor_mag" and x.multi_id == 0).data
    raw = np.column_stack([d[a].astype(np.float64) for a in "xyz"]) * GAUSS
    # the same stream, compensated in memory: to the bit (the CSV writes every digit)
    want = compensate(session["aligned"], mag=raw).magnetometer
    np.testing.assert_array_equal(back.mag, want)
    assert back.t is not None
    stamps = read(mag_out, require_imu=False).t
    np.testing.assert_allclose(stamps, d["timestamp_sample"] * 1e-6, rtol=0, atol=1e-9)


def test_simulated_field_in_a_real_writers_log_is_the_true_one(session: dict) -> None:
    run, ms = session["run"], session["ms"]
    out = session["dir"] / "sim.csv"
    mag_out = session["dir"] / "field.csv"
    args = ["apply", str(session["paths"]["all"]), str(session["paths"]["sim"]), "-o", str(out)]
    res = runner.invoke(app, [*args, "--magnetometer-output", str(mag_out)])
    assert res.exit_code == 0, res.output
    back = read_magnetometer(mag_out)
    assert back.unit == "T" and back.mag.shape == ms.mag.shape
    q = field_frame(run.truth.accelerometer.model.cluster.M)
    truth = ms.true_field @ q.T  # the true field in the field calibration's IMU frame
    ok = ~ms.disturbed
    # as test_apply_magnetometer: noise ~0.24 deg RMS and the alignment's < 0.2 deg; the
    # float32 gauss of the log add 1e-7 relative, nothing at this scale
    assert np.sqrt(np.mean(_angles_deg(back.mag[ok], truth[ok]) ** 2)) < 0.5
    assert abs(np.median(np.linalg.norm(back.mag[ok], axis=1)) / 50e-6 - 1) < 5e-3
    stamps = read(mag_out, require_imu=False).t
    assert stamps is not None
    np.testing.assert_allclose(stamps, T0_US * 1e-6 + np.round(ms.t * 1e6) * 1e-6, atol=1e-9)
    # --kind magnetometer: the magnetometer is all that is compensated, and goes to -o
    only = session["dir"] / "only.csv"
    res = runner.invoke(app, [*args[:3], "-o", str(only), "--kind", "magnetometer"])
    assert res.exit_code == 0, res.output
    np.testing.assert_array_equal(read_magnetometer(only).mag, back.mag)
    assert not only.with_name("only.magnetometer.csv").exists()


def test_vehicle_magnetometer_where_the_log_has_no_sensor_mag(session: dict) -> None:
    out = session["dir"] / "vm.csv"
    args = ["apply", str(session["paths"]["all"]), str(session["paths"]["no_sensor_mag"])]
    res = runner.invoke(app, [*args, "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "read vehicle_magnetometer" in res.output
    back = read_magnetometer(out.with_name("vm.magnetometer.csv"))
    assert back.mag.shape == (319, 3)


def test_a_log_without_a_magnetometer_is_said(session: dict) -> None:
    p = session["paths"]
    out = session["dir"] / "nomag.csv"
    res = runner.invoke(app, ["apply", str(p["all"]), str(p["no_mag"]), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "the ULog has no magnetometer (sensor_mag or vehicle_magnetometer topic)" in res.output
    assert "only the IMU is compensated" in res.output
    assert len(read(out)) == 1298 and not out.with_name("nomag.magnetometer.csv").exists()
    refused = session["dir"] / "refused.csv"
    res = runner.invoke(app, ["apply", str(p["mag_only"]), str(p["no_mag"]), "-o", str(refused)])
    assert res.exit_code == 2, res.output
    assert "the ULog has no magnetometer" in res.output and "Traceback" not in res.output
    assert not refused.exists()


@pytest.mark.parametrize("command", ["apply", "calibrate magnetometer"])
def test_sensor_mag_stamps_that_run_backwards_are_refused(
    session: dict, tmp_path: Path, command: str
) -> None:
    """A bad-input row: exit 2, the topic, the sample and what to do; nothing written."""
    p = session["paths"]
    made = {"cal": p["all"], "log": p["backwards"]}

    def build(f: dict[str, Path], w: Path) -> list[str]:
        if command == "apply":
            return ["apply", str(f["cal"]), str(f["log"]), "-o", str(w / "out.csv")]
        return ["calibrate", "magnetometer", str(f["log"]), "-o", str(w / "c.json")]

    check_row(
        build,
        2,
        "sensor_mag instance 0: timestamp_sample goes backwards at sample 302",
        made,
        tmp_path,
    )
