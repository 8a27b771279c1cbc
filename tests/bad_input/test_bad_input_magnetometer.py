"""The magnetometer under bad input (issue 23): a clear message or a flagged result.

Rows: a planar-only session (the reduced fit, saying what it does not determine; no
M(T) from it), a strong disturbance over most of the session, a unit mismatch, NaN
samples, backwards stamps, a sensor at rest, a recording without magnetometer columns;
the same through ``apply``, ``validate`` and ``thermal-sessions``. (A ULog's
``sensor_mag`` without the topic or with stamps that run backwards: in
``tests/realdata/test_cli_apply_ulog_magnetometer.py``, on the real log.) Each CLI case ends
with its exit code, a message and no traceback, no output left behind, the input
unchanged.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from imukit.cli import app
from imukit.sim.magnetic import MagnetometerTruth, simulate_magnetometer

runner = CliRunner()


def _write(path: Path, t: np.ndarray, mag: np.ndarray, unit: str = "uT") -> Path:
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"# units: t=s, mx={unit}, my={unit}, mz={unit}\nt,mx,my,mz\n")
        for ti, row in zip(t, mag, strict=True):
            f.write(",".join(repr(float(v)) for v in (ti, *row)) + "\n")
    return path


def _tumble(seed: int, n: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    # a smooth tumble through every direction (incommensurate rates about z, x, z)
    r = Rotation.from_euler("zxz", np.column_stack([0.7 * t, 0.45 * t, 1.1 * t]))
    ms = simulate_magnetometer(r, t, MagnetometerTruth.draw(rng), rng)
    return t, ms.mag


def _level(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(0, 40, 0.01)
    r = Rotation.from_euler("z", (t * 2 * np.pi / 20)[:, None])
    return t, simulate_magnetometer(r, t, MagnetometerTruth.draw(rng), rng).mag


def planar(p: Path) -> Path:
    return _write(p, *_level(1))


def disturbed(p: Path) -> Path:
    t, m = _tumble(2)
    # a motor beside the sensor for most of the session, its field changing
    m[300:] += np.outer(np.sin(t[300:] * 3.0), [30.0, -20.0, 25.0])
    return _write(p, t, m)


def gauss_as_ut(p: Path) -> Path:
    t, m = _tumble(3)
    return _write(p, t, m * 0.01, "uT")  # the values are gauss, the line says uT


def nans(p: Path) -> Path:
    t, m = _tumble(4)
    m[::50, 1] = np.nan
    return _write(p, t, m)


def mostly_nan(p: Path) -> Path:
    t, m = _tumble(4)
    m[10:, 0] = np.nan
    m[::2, 2] = -np.inf
    return _write(p, t, m)


def backwards(p: Path) -> Path:
    t, m = _tumble(5)
    t[1000:1010] = t[1000:1010][::-1]
    return _write(p, t, m)


def at_rest(p: Path) -> Path:
    t = np.arange(2000) * 0.01
    m = np.tile([20.0, -5.0, -40.0], (2000, 1)) + np.random.default_rng(6).normal(0, 0.1, (2000, 3))
    return _write(p, t, m)


def no_mag(p: Path) -> Path:
    p.write_text("t,ax,ay,az\n0,0,0,9.8\n0.01,0,0,9.8\n0.02,0,0,9.8\n", encoding="utf-8")
    return p


CASES: list[tuple[str, Callable[[Path], Path], tuple[str, ...], int, str]] = [
    # name, input, extra args, exit code, what the message says
    ("planar only", planar, ("--field-norm", "50"), 0, "not determined"),
    ("strong disturbance", disturbed, ("--field-norm", "50"), 1, "disturbed"),
    ("unit mismatch", gauss_as_ut, ("--field-norm", "50"), 2, "--mag-unit"),
    ("NaN samples", nans, ("--field-norm", "50"), 0, "60 of 3000 magnetometer samples left out"),
    ("mostly NaN and -inf", mostly_nan, ("--field-norm", "50"), 1, "5 left, the fit needs"),
    ("backwards stamps", backwards, ("--field-norm", "50"), 2, "time runs backwards"),
    ("sensor at rest", at_rest, ("--field-norm", "50"), 1, "not turned"),
    ("no magnetometer columns", no_mag, (), 2, "no magnetometer columns"),
    ("bad field norm", planar, ("--field-norm", "-3"), 2, "--field-norm"),
    (
        "bad date",
        planar,
        ("--latitude", "48", "--longitude", "11", "--date", "24.12.2026"),
        2,
        "YYYY-MM-DD",
    ),
]


@pytest.mark.parametrize(("name", "make", "args", "code", "says"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_gives_a_message_or_a_flagged_result(
    tmp_path: Path,
    name: str,
    make: Callable[[Path], Path],
    args: tuple[str, ...],
    code: int,
    says: str,
) -> None:
    src = make(tmp_path / "rec.csv")
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    out = tmp_path / "cal.json"
    res = runner.invoke(app, ["calibrate", "magnetometer", str(src), "-o", str(out), *args])
    text = res.output + (res.stderr if res.stderr_bytes is not None else "")
    assert res.exit_code == code, text
    assert ("Traceback" not in text and res.exception is None) or isinstance(
        res.exception, SystemExit
    )
    assert says in text, text
    assert out.exists() == (code == 0)
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["rec.csv"] + (["cal.json"] if code == 0 else [])
    )


def test_nan_samples_are_flagged_not_fitted() -> None:
    from imukit.calibrate import magnetometer

    t, m = _tumble(7)
    m[::40, 2] = np.nan
    m[1::40, 0] = -np.inf
    cal = magnetometer(m, unit="uT", t=t, field_norm=50.0)
    assert cal.flagged[::40].all() and cal.flagged[1::40].all() and np.isfinite(cal.params).all()
    assert "150 of 3000 magnetometer samples left out: not finite (NaN or inf)" in cal.notes


@pytest.fixture(scope="module")
def mag_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("magbad")
    rec = _write(d / "tumble.csv", *_tumble(8))
    cal = d / "mag.json"
    res = runner.invoke(
        app, ["calibrate", "magnetometer", str(rec), "-o", str(cal), "--field-norm", "50"]
    )
    assert res.exit_code == 0, res.output
    imu = d / "imu.json"
    from imukit.calibrate import least_squares
    from imukit.calibration.file import save_calibration

    z = np.random.default_rng(9).normal(size=(30, 3))
    save_calibration(least_squares(z, z + 0.1).to_file(), imu)
    files = {"rec": rec, "mag": cal, "imu": imu, "no_mag": no_mag(d / "no_mag.csv")}
    files["gauss_as_ut"] = gauss_as_ut(d / "gauss_as_ut.csv")
    files["backwards"] = backwards(d / "backwards.csv")
    # a second session, and a level turn's calibration (the reduced fit: M not determined)
    for key, make in (("mag2", lambda p: _write(p, *_tumble(10))), ("planar_cal", planar)):
        src = make(d / f"{key}.csv")
        files[key] = d / f"{key}.json"
        res = runner.invoke(
            app,
            ["calibrate", "magnetometer", str(src), "-o", str(files[key]), "--field-norm", "50"],
        )
        assert res.exit_code == 0, res.output
    # the IMU and a magnetometer in gauss stated as uT in one recording (calibrate field)
    from imukit import sim
    from imukit.sim.magnetic import handheld_magnetometer

    run = sim.handheld(sim.ImuTruth.mems(seed=11), 14, seed=11)
    ms = handheld_magnetometer(run, seed=11, rate_hz=50.0)
    k = np.clip(np.searchsorted(ms.t, run.t), 0, len(ms.t) - 1)
    files["field_gauss"] = d / "field_gauss.csv"
    with open(files["field_gauss"], "w", encoding="utf-8") as fh:
        fh.write("# units: t=s, accel=m/s^2, gyro=rad/s, mx=uT, my=uT, mz=uT\n")
        fh.write("t,ax,ay,az,gx,gy,gz,mx,my,mz\n")
        for row in zip(run.t, run.accel, run.gyro, ms.mag[k] * 0.01, strict=True):
            fh.write(",".join(repr(float(v)) for v in np.hstack(row)) + "\n")
    return files


OTHER_CASES: list[tuple[str, tuple[str, ...], int, str]] = [
    # name, command (files by key), exit code, what the message says; none writes anything
    (
        "apply: magnetometer-only recording, no block",
        ("apply", "imu", "rec", "-o"),
        2,
        "holds only a magnetometer",
    ),
    (
        "apply: block, no magnetometer columns",
        ("apply", "mag", "no_mag", "-o"),
        2,
        "no magnetometer columns",
    ),
    (
        "apply: counts against a calibration in T",
        ("apply", "mag", "rec", "--mag-unit", "counts", "-o"),
        2,
        "raw unit is T",
    ),
    (
        "apply: unit mismatch (gauss stated as uT)",
        ("apply", "mag", "gauss_as_ut", "-o"),
        2,
        "the samples look like Gauss; give --mag-unit",
    ),
    (
        "calibrate field: magnetometer columns in gauss stated as uT",
        ("calibrate", "field", "field_gauss", "--field-norm", "50", "-o"),
        2,
        "the samples look like Gauss; give --mag-unit",
    ),
    (
        "apply: backwards stamps",
        ("apply", "mag", "backwards", "-o"),
        2,
        "time runs backwards at sample 1002",
    ),
    (
        "validate: counts against a calibration in T",
        ("validate", "mag", "rec", "--mag-unit", "counts"),
        2,
        "raw unit is T",
    ),
    (
        "validate: unit mismatch (gauss stated as uT)",
        ("validate", "mag", "gauss_as_ut"),
        2,
        "the samples look like Gauss; give --mag-unit",
    ),
    (
        "validate: backwards stamps",
        ("validate", "mag", "backwards"),
        2,
        "time runs backwards at sample 1002",
    ),
    (
        "report: --magnetometer without a block",
        ("report", "imu", "--magnetometer", "rec", "-o"),
        2,
        "has no magnetometer block",
    ),
    (
        "thermal: magnetometer without --base",
        ("calibrate", "thermal", "rec", "--kind", "magnetometer", "-o"),
        2,
        "needs --base",
    ),
    (
        "thermal-sessions: a planar-only session has no M(T)",
        (
            "calibrate",
            "thermal-sessions",
            "mag",
            "mag2",
            "planar_cal",
            "--kind",
            "magnetometer",
            "--temperatures",
            "0,20,40",
            "-o",
        ),
        1,
        "does not determine the soft iron M",
    ),
    (
        "thermal-sessions: a session without a magnetometer block",
        (
            "calibrate",
            "thermal-sessions",
            "mag",
            "mag2",
            "imu",
            "--kind",
            "magnetometer",
            "--temperatures",
            "0,20,40",
            "-o",
        ),
        2,
        "no magnetometer block in",
    ),
]


@pytest.mark.parametrize(
    ("name", "command", "code", "says"), OTHER_CASES, ids=[c[0] for c in OTHER_CASES]
)
def test_other_commands_refuse_a_magnetometer_mismatch(
    tmp_path: Path,
    mag_files: dict[str, Path],
    name: str,
    command: tuple[str, ...],
    code: int,
    says: str,
) -> None:
    out = tmp_path / "out"
    args = [str(mag_files[a]) if a in mag_files else a for a in command]
    if args[-1] == "-o":
        args.append(str(out))
    before = {k: hashlib.sha256(p.read_bytes()).hexdigest() for k, p in mag_files.items()}
    res = runner.invoke(app, args)
    text = res.output + (res.stderr if res.stderr_bytes is not None else "")
    assert res.exit_code == code, text
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert "Traceback" not in text and says in text, text
    assert not out.exists() and list(tmp_path.iterdir()) == []
    assert {k: hashlib.sha256(p.read_bytes()).hexdigest() for k, p in mag_files.items()} == before
