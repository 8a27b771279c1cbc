"""``imukit record`` end to end: the simulated device through a pty, MAVLink over UDP, files.

Every recording is compared with what the device sent (the simulator's values,
exactly: text as shortest round-trip numbers, frames as counts times scale,
MAVLink as float32), and the file is read back by imukit's own readers.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner, Result

from imukit import sim
from imukit.cli import app
from imukit.io import read
from imukit.live.device import ACCEL_LSB, DEVICE_FRAME, GYRO_LSB, MavlinkDevice, PtyDevice
from imukit.live.scripts import script_session
from support.paths import PYTHON

runner = CliRunner()


def _device(dev: PtyDevice | MavlinkDevice) -> threading.Thread:
    th = threading.Thread(target=dev.stream, daemon=True)
    th.start()
    return th


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_pty_session_is_recorded_exactly_until_done_and_calibrated(tmp_path: Path) -> None:
    # done comes at about 80 s of the 260 s: at 20x, 4 s in and 9 s before the end, room
    # for a loaded machine's slow start of the guidance process and its late fits
    run = script_session("good", sim.ImuTruth.mems(5), duration_s=260, seed=5)
    dev = PtyDevice(run, speed=20.0)
    th = _device(dev)
    out, cal = tmp_path / "s.csv", tmp_path / "cal.json"
    r = runner.invoke(
        app,
        [
            "record",
            f"serial:{dev.path}",
            "-o",
            str(out),
            "--until",
            "done",
            "--calibrate",
            str(cal),
            "--view",
            "none",
        ],
    )
    dev.stop()
    th.join(5)
    assert r.exit_code == 0, r.output
    assert "every target met" in r.output and cal.is_file()
    rec = read(out)
    n = rec.t.shape[0]
    assert 0 < n < run.t.size  # stopped at done, before the end of the session
    assert np.array_equal(rec.t, run.t[:n]) and np.array_equal(rec.accel, run.accel[:n])
    assert np.array_equal(rec.gyro, run.gyro[:n])
    assert rec.units["accel"] == "m/s^2" and rec.units["gyro"] == "rad/s"


def test_binary_frames_with_glitches_lose_no_frame(tmp_path: Path) -> None:
    run = script_session("good", sim.ImuTruth.mems(6, units="counts"), duration_s=20, seed=6)
    dev = PtyDevice(run, binary=True, speed=40.0, glitches=5, seed=1)
    th = _device(dev)
    out = tmp_path / "b.csv"
    r = runner.invoke(
        app,
        ["record", f"serial:{dev.path}", "-o", str(out), "--frame", DEVICE_FRAME, "--view", "none"],
    )
    th.join(5)
    assert r.exit_code in (0, 1), r.output
    assert "the port closed" in r.output
    rec = read(out)
    assert rec.accel.shape[0] == run.t.size
    assert np.array_equal(rec.accel, np.rint(run.accel) * ACCEL_LSB)
    assert np.array_equal(rec.gyro, np.rint(run.gyro) * GYRO_LSB)


def test_mavlink_highres_imu_over_udp_with_the_rate_asked_for(tmp_path: Path) -> None:
    run = script_session("good", sim.ImuTruth.mems(7), duration_s=30, rate_hz=200, seed=7)
    port = _free_udp_port()
    dev = MavlinkDevice(run, f"udpout:127.0.0.1:{port}", speed=10.0)
    out = tmp_path / "m.csv"
    result: dict[str, object] = {}

    def rec() -> None:
        result["r"] = runner.invoke(
            app,
            [
                "record",
                f"mavlink:udpin:127.0.0.1:{port}",
                "-o",
                str(out),
                "--duration",
                "5",
                "--rate",
                "250",
                "--view",
                "none",
            ],
        )

    t = threading.Thread(target=rec)
    t.start()
    time.sleep(0.5)
    th = _device(dev)
    t.join(30)
    th.join(10)
    r = result["r"]
    assert r.exit_code in (0, 1), r.output  # type: ignore[attr-defined]
    assert "asked for HIGHRES_IMU at 250 Hz" in r.output and "getting" in r.output  # type: ignore[attr-defined]
    assert 4000.0 in dev.rate_requests  # 1e6 / 250 us
    got = read(out)
    k = np.searchsorted(run.t, got.t[0] - 1e-9)
    n = got.t.shape[0]
    assert n > 1000
    assert np.array_equal(got.accel, run.accel[k : k + n].astype(np.float32).astype(np.float64))
    assert np.allclose(got.t, run.t[k : k + n], atol=1e-6)
    assert got.temperature is not None and np.all(got.temperature == 298.15)


@pytest.fixture(scope="module")
def handheld_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("hh")
    p = d / "hh.csv"
    r = runner.invoke(app, ["simulate", "handheld", "-o", str(p), "--poses", "16", "--seed", "2"])
    assert r.exit_code == 0, r.output
    return p


def test_a_replayed_file_is_recorded_as_it_is_and_calibrates_as_the_original(
    handheld_csv: Path, tmp_path: Path
) -> None:
    out, cal, ref = tmp_path / "rec.csv", tmp_path / "cal.json", tmp_path / "ref.json"
    r = runner.invoke(
        app,
        [
            "record",
            f"file:{handheld_csv}",
            "-o",
            str(out),
            "--calibrate",
            str(cal),
            "--view",
            "none",
        ],
    )
    assert r.exit_code in (0, 1), r.output
    assert ("every target met" in r.output) == (r.exit_code == 0)
    if r.exit_code == 1:
        assert "targets not met:" in r.output
    a, b = read(handheld_csv), read(out)
    assert np.array_equal(a.t, b.t) and np.array_equal(a.accel, b.accel)
    assert np.array_equal(a.gyro, b.gyro)
    assert (
        runner.invoke(app, ["calibrate", "field", str(handheld_csv), "-o", str(ref)]).exit_code == 0
    )
    from imukit import load_calibration

    got, want = load_calibration(cal), load_calibration(ref)
    assert got.accelerometer is not None and want.accelerometer is not None
    assert np.array_equal(got.accelerometer.M, want.accelerometer.M)


def test_a_replayed_thermal_soak_keeps_its_temperature_in_its_unit(tmp_path: Path) -> None:
    """``imukit simulate thermal`` writes ``temp_c`` under ``# units: ... temp_c=degC``: the
    replay must find that column (the CSV reader's names) and take its unit from the units
    line. It was refused ("the first line ... is numbers"), and with the column named
    ``temperature`` its deg C numbers were written as K."""
    soak, out = tmp_path / "soak.csv", tmp_path / "rec.csv"
    r = runner.invoke(app, ["simulate", "thermal", "-o", str(soak), "--duration", "60"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["record", f"file:{soak}", "-o", str(out), "--view", "none"])
    assert r.exit_code in (0, 1), r.output
    src, rec = read(soak), read(out)
    assert src.temperature is not None and rec.temperature is not None
    np.testing.assert_allclose(rec.temperature, src.temperature, rtol=0, atol=1e-9)
    assert np.array_equal(src.accel, rec.accel)
    assert rec.temperature.min() > 200.0  # -20 degC is 253.15 K, not -20 K


def test_a_header_with_an_unknown_column_says_which(tmp_path: Path) -> None:
    rec = tmp_path / "odd.csv"
    rec.write_text("t,ax,ay,az,gx,gy,gz,tmp_x\n0,0,0,9.8,0,0,0,20\n0.01,0,0,9.8,0,0,0,20\n")
    out = tmp_path / "rec.csv"
    r = runner.invoke(app, ["record", f"file:{rec}", "-o", str(out), "--view", "none"])
    assert r.exit_code == 2, r.output
    assert "'tmp_x' unknown" in r.output and "--columns" in r.output
    assert "Traceback" not in r.output


def test_a_followed_file_that_stops_growing_ends_the_session_and_keeps_all(
    handheld_csv: Path, tmp_path: Path
) -> None:
    lines = handheld_csv.read_bytes().splitlines(keepends=True)
    grow = tmp_path / "grow.csv"
    grow.write_bytes(b"".join(lines[:50]))

    def writer() -> None:
        for k in range(50, len(lines), 400):
            time.sleep(0.05)
            with open(grow, "ab") as f:
                f.write(b"".join(lines[k : k + 400]))

    th = threading.Thread(target=writer)
    th.start()
    out = tmp_path / "f.csv"
    r = runner.invoke(
        app,
        ["record", f"file:{grow}", "--follow", "--stall", "1", "-o", str(out), "--view", "none"],
    )
    th.join()
    assert r.exit_code in (0, 1), r.output
    assert "stopped growing" in r.output
    assert np.array_equal(read(out).accel, read(handheld_csv).accel)


def _record_process(args: list[str]) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(PYTHON)}
    return subprocess.Popen(
        [sys.executable, "-c", "from imukit.cli import main; main()", "record", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,  # a group of its own: Ctrl-C at a terminal reaches all of it
    )


@pytest.mark.parametrize(
    ("sig", "group"), [(signal.SIGKILL, False), (signal.SIGINT, False), (signal.SIGINT, True)]
)
def test_a_kill_keeps_all_but_the_last_second_and_ctrl_c_says_what_was_kept(
    handheld_csv: Path, tmp_path: Path, sig: int, group: bool
) -> None:
    """Replayed at real time from the first sample: after 3 s, a kill keeps >= 2 s.
    Ctrl-C at a terminal (SIGINT to the whole group, the guidance process too) ends
    as cleanly as a SIGINT to the recorder alone, with the last fit's verdict.
    """
    out = tmp_path / "k.csv"
    p = _record_process([f"file:{handheld_csv}", "--speed", "1", "-o", str(out), "--view", "plain"])
    assert p.stdout is not None
    first = p.stdout.readline()  # said just before the session starts reading
    assert first.startswith("recording replaying"), first
    time.sleep(3.0)
    if group:
        os.killpg(p.pid, sig)
    else:
        p.send_signal(sig)
    text, _ = p.communicate(timeout=60)
    rec = read(out)  # readable after a kill
    src = read(handheld_csv)
    n = rec.t.shape[0]
    assert np.array_equal(rec.accel, src.accel[:n])
    assert 3.0 - 1.0 <= rec.t[-1] - src.t[0] <= 3.0 + 0.5, text
    if sig == signal.SIGINT:
        assert p.returncode in (0, 1), text
        assert "interrupted (Ctrl-C): kept" in text and "Traceback" not in text
        assert "targets not met:" in text, text  # the guidance's last verdict came


def test_append_continues_the_same_file_after_a_disconnect(tmp_path: Path) -> None:
    run = script_session("good", sim.ImuTruth.mems(8), duration_s=60, seed=8)
    dev = PtyDevice(run, speed=10.0)  # 6 s: the first session's 2 s leave most to --append
    th = _device(dev)
    out = tmp_path / "a.csv"
    args = ["record", f"serial:{dev.path}", "-o", str(out), "--view", "none"]
    r1 = runner.invoke(app, [*args, "--duration", "2"])
    assert r1.exit_code in (0, 1), r1.output
    r0 = runner.invoke(app, [*args, "--duration", "1"])
    assert r0.exit_code == 2 and "--append" in r0.output  # no silent overwrite
    with open(out, "ab") as f:
        f.write(b"12.3,0.1")  # a row cut by a kill: dropped by --append
    r2 = runner.invoke(app, [*args, "--append"])
    th.join(30)
    assert not th.is_alive() and r2.exit_code in (0, 1), r2.output
    assert "(continued)" in r2.output
    rec = read(out)
    assert np.all(np.diff(rec.t) > 0)
    assert rec.t[0] == run.t[0] and rec.t[-1] == run.t[-1]  # both sessions in the file
    k = np.searchsorted(run.t, rec.t)
    assert np.array_equal(run.t[k], rec.t) and np.array_equal(run.accel[k], rec.accel)
    assert out.read_text().count("t,ax,ay,az,gx,gy,gz") == 1


def test_the_allan_plan_calibrates_into_a_noise_file(tmp_path: Path) -> None:
    static, out, noise = tmp_path / "static.csv", tmp_path / "r.csv", tmp_path / "noise.json"
    r = runner.invoke(
        app,
        ["simulate", "tumble", "-o", str(static), "--positions", "1", "--duration", "120"],
    )
    assert r.exit_code == 0, r.output
    r = runner.invoke(
        app,
        [
            "record",
            f"file:{static}",
            "-o",
            str(out),
            "--plan",
            "allan",
            "--calibrate",
            str(noise),
            "--view",
            "none",
        ],
    )
    assert r.exit_code in (0, 1), r.output
    assert "calibrating: imukit allan" in r.output and noise.is_file(), r.output
    import json

    assert "accelerometer" in json.dumps(json.loads(noise.read_text())).lower()


@pytest.mark.parametrize("message", ["SCALED_IMU", "RAW_IMU"])
def test_mavlink_scaled_and_raw_imu_in_si(tmp_path: Path, message: str) -> None:
    """SCALED_IMU in mg and mrad/s, RAW_IMU in counts times --raw-scale: SI in the file."""
    run = script_session("good", sim.ImuTruth.mems(3), duration_s=20, seed=3)
    port = _free_udp_port()
    dev = MavlinkDevice(run, f"udpout:127.0.0.1:{port}", message=message, speed=10.0)
    out = tmp_path / "m.csv"
    extra = ["--raw-scale", f"{ACCEL_LSB!r},{GYRO_LSB!r}"] if message == "RAW_IMU" else []
    result: dict[str, Result] = {}

    def rec() -> None:
        result["r"] = runner.invoke(
            app,
            [
                "record",
                f"mavlink:udpin:127.0.0.1:{port}",
                "-o",
                str(out),
                "--duration",
                "2.5",
                "--message",
                message,
                *extra,
                "--view",
                "none",
            ],
        )

    t = threading.Thread(target=rec)
    t.start()
    time.sleep(0.5)
    th = _device(dev)
    t.join(30)
    th.join(10)
    r = result["r"]
    assert r.exit_code in (0, 1), r.output
    got = read(out)
    unit = 1e3 if message == "SCALED_IMU" else 1e6  # time_boot_ms or time_usec
    k = np.searchsorted(np.round(run.t * unit), np.round(got.t * unit))  # each row's sample
    assert k.size > 200 and np.array_equal(np.round(run.t[k] * unit), np.round(got.t * unit))
    if message == "SCALED_IMU":
        want = np.rint(run.accel[k] / 9.80665e-3) * 9.80665e-3
        want_g = np.rint(run.gyro[k] * 1e3) * 1e-3
    else:
        want = np.rint(run.accel[k] / ACCEL_LSB) * ACCEL_LSB
        want_g = np.rint(run.gyro[k] / GYRO_LSB) * GYRO_LSB
    assert np.allclose(got.accel, want, rtol=0, atol=1e-12)
    assert np.allclose(got.gyro, want_g, rtol=0, atol=1e-12)


def test_a_script_without_a_main_guard_runs_once(handheld_csv: Path, tmp_path: Path) -> None:
    # the guidance process must not import the caller's main script again (spawn would)
    script = tmp_path / "noguard.py"
    out = tmp_path / "rec.csv"
    script.write_text(
        "import sys\n"
        "print('SCRIPT RUN', flush=True)\n"
        f"sys.argv = ['imukit', 'record', 'file:{handheld_csv}', '-o', '{out}', '--view', 'none']\n"
        "from imukit.cli import main\n"
        "main()\n"
    )
    root = Path(__file__).resolve().parents[2] / "python"
    env = {**os.environ, "PYTHONPATH": str(root)}
    r = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120
    )
    assert r.stdout.count("SCRIPT RUN") == 1, r.stdout + r.stderr
    assert r.returncode == 0, r.stdout + r.stderr
    assert "every target met" in r.stdout  # the guidance ran and judged the whole file
    assert read(out).t.shape == read(handheld_csv).t.shape


def test_a_signal_landing_inside_the_guidance_exchange_does_not_cut_it(
    handheld_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C becomes a stop request the loop answers between passes: a SIGINT that
    arrives while the session talks to the guidance (where an exception would cut a
    pipe message in half and the last fit would never come) lets that exchange end.
    """
    from imukit.live.guiding import GuidingThread
    from imukit.live.session import Session
    from imukit.live.sources import SourceOptions, open_source
    from imukit.live.writer import RecordingWriter

    completed: list[bool] = []
    latest = GuidingThread.latest

    def interrupted_latest(self: GuidingThread) -> Any:
        os.kill(os.getpid(), signal.SIGINT)  # delivered at the next bytecode here
        state = latest(self)
        completed.append(True)
        return state

    monkeypatch.setattr(GuidingThread, "latest", interrupted_latest)
    from imukit.live.guidance import Guide

    src = open_source(f"file:{handheld_csv}", SourceOptions(speed=1.0))
    session = Session(src, RecordingWriter(tmp_path / "s.csv"), Guide(plan="field"))
    out = session.run()
    assert out.interrupted and out.reason == "interrupted"
    assert completed, "the SIGINT cut the exchange with the guidance"
