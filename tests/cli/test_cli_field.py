"""CLI: imukit calibrate field / turns and imukit validate, including bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import imukit
from imukit import sim
from imukit.calibrate import calibrate_field
from imukit.cli import app
from support.field import convention_frame
from support.field import write_field_csv as _write

runner = CliRunner()


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, sim.HandheldResult]:
    run = sim.handheld(sim.ImuTruth.mems(seed=11, units="counts"), 30, seed=11)
    path = tmp_path_factory.mktemp("field") / "session.csv"
    return _write(path, run.t, run.accel, run.gyro), run


def test_calibrate_field_writes_a_loadable_file_with_s_g(session, tmp_path: Path) -> None:
    csv, run = session
    out = tmp_path / "cal.json"
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(out), "--latitude", "45"])
    assert r.exit_code == 0, r.output
    assert "found 31 rests" in r.output and "counts" in r.output and "g-sensitivity" in r.output
    cal = imukit.load_calibration(out)
    assert cal.accelerometer is not None and cal.gyroscope is not None
    assert cal.g_sensitivity is not None
    assert "unobservable" in cal.body_frame["note"]
    assert cal.accelerometer.M[0, 1] == 0.0 and cal.accelerometer.output_unit == "counts"
    # The file holds the library's fit of the same samples (the CSV round-trips exactly).
    ref = calibrate_field(run.t, run.accel, run.gyro, latitude=45.0)
    assert ref.gyroscope is not None
    np.testing.assert_allclose(cal.accelerometer.M, ref.accelerometer.M, rtol=1e-9)
    np.testing.assert_allclose(cal.gyroscope.M, ref.gyroscope.M, rtol=1e-9)
    np.testing.assert_allclose(cal.gyroscope.covariance, ref.gyroscope.covariance)


def test_no_g_sensitivity_flag(session, tmp_path: Path) -> None:
    csv, _ = session
    out = tmp_path / "cal.json"
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(out), "--no-g-sensitivity"])
    assert r.exit_code == 0, r.output
    assert imukit.load_calibration(out).g_sensitivity is None


def test_held_out_validation(session, tmp_path: Path) -> None:
    csv, _ = session
    out = tmp_path / "cal.json"
    r = runner.invoke(
        app, ["calibrate", "field", str(csv), "-o", str(out), "--use-fraction", "0.6"]
    )
    assert r.exit_code == 0, r.output
    v = runner.invoke(app, ["validate", str(out), str(csv), "--from-fraction", "0.6"])
    assert v.exit_code == 0, v.output
    rms_norm = float(v.output.split("RMS(|a| - g) = ")[1].split()[0])
    rms_angle = float(v.output.split("RMS gravity-direction angle = ")[1].split()[0])
    # MEMS-grade noise: held-out norms within a few mm/s^2, directions within 0.1 deg.
    assert rms_norm < 5e-3 and rms_angle < 0.1


def test_field_and_validate_print_the_readers_unit_notes(session, tmp_path: Path) -> None:
    """A CSV without a ``# units:`` line: calibrate field and validate say how they
    judged the units, in the words imukit.io.read (allan, apply) says it, as flags.
    """
    from imukit.cli.root import plain
    from imukit.io import read

    csv, _ = session
    said = [w for w in read(csv).warnings if " unit not given: " in w]
    assert [w.split()[0] for w in said] == ["accel", "gyro", "time"]
    out = tmp_path / "cal.json"
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(out)])
    assert r.exit_code == 0, r.output
    for w in said:
        assert f"imukit: warning: {plain(w)}\n" in r.output
        assert any(f in plain(w) for f in ("--accel-unit", "--gyro-unit", "--time-unit"))
    v = runner.invoke(app, ["validate", str(out), str(csv)])
    assert v.exit_code == 0, v.output
    for w in said[:2]:  # validate has no unit flags: the calibration's raw unit decides
        assert f"imukit: warning: {w.split(' (give ')[0]}\n" in v.output
    assert f"imukit: warning: {plain(said[2])}\n" in v.output
    assert "_unit=" not in r.output + v.output and "--accel-unit" not in v.output


def test_plots_are_written(session, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    csv, _ = session
    st, res = tmp_path / "st.png", tmp_path / "res.png"
    r = runner.invoke(
        app,
        [
            "calibrate",
            "field",
            str(csv),
            "-o",
            str(tmp_path / "c.json"),
            "--plot-statics",
            str(st),
            "--plot-residuals",
            str(res),
        ],
    )
    assert r.exit_code == 0, r.output
    assert st.read_bytes()[:4] == b"\x89PNG" and res.read_bytes()[:4] == b"\x89PNG"


def test_too_few_rests_exit_1_and_no_file(tmp_path: Path) -> None:
    run = sim.handheld(sim.ImuTruth.mems(seed=1), 6, seed=1)
    csv = _write(tmp_path / "few.csv", run.t, run.accel, run.gyro)
    out = tmp_path / "cal.json"
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(out)])
    assert r.exit_code == 1
    assert "found 7 rests; the 9 accelerometer parameters need at least 9, 15 or more" in r.output
    assert not out.exists()


def test_never_moves_and_no_initial_rest_exit_1(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    t = np.arange(3000) * 0.01
    still = _write(tmp_path / "still.csv", t, [0.1, 0.2, 9.8] + rng.normal(size=(3000, 3)) * 0.01)
    r = runner.invoke(app, ["calibrate", "field", str(still), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 1 and "never moves" in r.output
    run = sim.handheld(sim.ImuTruth.mems(seed=2), 16, seed=2)
    s = run.rotations[0, 0]
    moving = _write(tmp_path / "moving.csv", run.t[s:] - run.t[s], run.accel[s:], run.gyro[s:])
    r = runner.invoke(app, ["calibrate", "field", str(moving), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 1 and "no initial rest" in r.output
    r = runner.invoke(
        app,
        ["calibrate", "field", str(moving), "-o", str(tmp_path / "c.json"), "--no-initial-rest"],
    )
    assert r.exit_code == 0, r.output
    ref = calibrate_field(
        run.t[s:] - run.t[s], run.accel[s:], run.gyro[s:], require_initial_rest=False
    )
    got = imukit.load_calibration(tmp_path / "c.json").accelerometer
    assert got is not None
    np.testing.assert_allclose(got.M, ref.accelerometer.M, rtol=1e-9)


def test_bad_timestamps_exit_2(session, tmp_path: Path) -> None:
    _, run = session
    t = run.t.copy()
    t[100] = t[99]
    dup = _write(tmp_path / "dup.csv", t, run.accel, run.gyro)
    r = runner.invoke(app, ["calibrate", "field", str(dup), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 2 and "duplicated at samples 99 and 100" in r.output
    t = run.t.copy()
    t[200], t[201] = t[201], t[200]
    back = _write(tmp_path / "back.csv", t, run.accel, run.gyro)
    r = runner.invoke(app, ["calibrate", "field", str(back), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 2 and "not increasing" in r.output
    r = runner.invoke(
        app, ["calibrate", "field", str(tmp_path / "nope.csv"), "-o", str(tmp_path / "c.json")]
    )
    assert r.exit_code == 2 and "cannot read" in r.output
    assert "Traceback" not in r.output


def test_gap_and_saturation_are_reported(session, tmp_path: Path) -> None:
    _, run = session
    t = run.t.copy()
    s, e = run.rests[10]
    t[(s + e) // 2 :] += 3.0  # a logger pause inside a rest
    # A rail just below the fastest turn about x: that turn clips (a real saturation).
    rail = 0.9 * np.max(np.abs(run.gyro[:, 0]))
    gyro = run.gyro.copy()
    gyro[:, 0] = np.clip(gyro[:, 0], -rail, rail)
    csv = _write(tmp_path / "gap.csv", t, run.accel, gyro)
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 0, r.output
    assert "1 gaps in time" in r.output and "saturated samples excluded" in r.output
    assert "motions not used" in r.output
    # Without the clipped turn and across the pause the gyro fit still finds the truth.
    gy = imukit.load_calibration(tmp_path / "c.json").gyroscope
    assert gy is not None
    _, q = convention_frame(run.truth.accelerometer.model.cluster.M)
    z = (gy.M - run.truth.gyroscope.model.cluster.M @ q.T) / gy.std_M
    assert np.max(np.abs(z)) < 5, z


def test_accelerometer_only_and_integer_nanosecond_stamps(session, tmp_path: Path) -> None:
    _, run = session
    t_ns = 1_700_000_000_000_000_000 + np.round(run.t * 1e9).astype(np.int64)
    csv = tmp_path / "ns.csv"
    with csv.open("w") as f:
        f.write("t,ax,ay,az\n")
        for ti, a in zip(t_ns, run.accel, strict=True):
            f.write(f"{ti},{a[0]},{a[1]},{a[2]}\n")
    out = tmp_path / "a.json"
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(out), "--time-unit", "ns"])
    assert r.exit_code == 0, r.output
    cal = imukit.load_calibration(out)
    assert cal.gyroscope is None and cal.accelerometer is not None
    # int64 ns stamps give the same fit as float seconds.
    ref = calibrate_field(run.t, run.accel).accelerometer
    np.testing.assert_allclose(cal.accelerometer.M, ref.M, rtol=1e-9)


def test_plot_statics_is_drawn_when_the_fit_is_refused(tmp_path: Path) -> None:
    """Issue 24 §5: --plot-statics wrote nothing when the fit was refused, which is when the
    picture of the rests helps most."""
    from typer.testing import CliRunner

    from imukit.cli import app

    rec = tmp_path / "few.csv"
    runner = CliRunner()
    r = runner.invoke(
        app,
        ["simulate", "handheld", "-o", str(rec), "--poses", "3", "--initial-rest", "4"],
    )
    assert r.exit_code == 0, r.output
    png, out = tmp_path / "st.png", tmp_path / "c.json"
    r = runner.invoke(
        app, ["calibrate", "field", str(rec), "-o", str(out), "--plot-statics", str(png)]
    )
    assert r.exit_code == 1, r.output
    assert not out.exists() and png.stat().st_size > 5_000
    assert "rests found: the fit was refused" in r.stderr


def _in_kelvin(src: Path, dst: Path, *, header: bool) -> Path:
    """``imukit simulate thermal``'s CSV with its temp_c column converted to K, the unit
    stated through the ``# units:`` line (``temp_c=K``) or, with ``header``, the column's
    header (``temp_c [K]``, the units line then silent on it)."""
    lines = src.read_text().splitlines()
    assert lines[0].startswith("# units:") and lines[0].endswith("temp_c=degC"), lines[0]
    names = lines[1].split(",")
    k = names.index("temp_c")
    rows = []
    for ln in lines[2:]:
        cells = ln.split(",")
        cells[k] = repr(float(cells[k]) + 273.15)
        rows.append(",".join(cells))
    if header:
        units = lines[0].removesuffix(", temp_c=degC")
        names[k] = "temp_c [K]"
    else:
        units = lines[0].replace("temp_c=degC", "temp_c=K")
    dst.write_text("\n".join([units, ",".join(names), *rows]) + "\n")
    return dst


@pytest.mark.parametrize("header", [False, True])
def test_validate_reads_a_temperature_in_kelvin_by_the_stated_unit(
    tmp_path: Path, header: bool
) -> None:
    """A recording whose temperature is in K (stated by the units line or the header)
    validates a deg C temperature model exactly as the same recording in deg C does:
    converted, as imukit apply and calibrate thermal read it, not clamped as deg C."""
    soak = tmp_path / "soak.csv"
    r = runner.invoke(app, ["simulate", "thermal", "-o", str(soak), "--duration", "600"])
    assert r.exit_code == 0, r.output
    cal = tmp_path / "cal.json"
    r = runner.invoke(
        app,
        ["calibrate", "thermal", str(soak), "-o", str(cal), "--kind", "both",
         "--model", "polynomial", "--order", "2"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    kelvin = _in_kelvin(soak, tmp_path / "soak_k.csv", header=header)
    c = runner.invoke(app, ["validate", str(cal), str(soak)])
    k = runner.invoke(app, ["validate", str(cal), str(kelvin)])
    assert c.exit_code == 0 and k.exit_code == 0, c.output + k.output

    def figures(out: str) -> list[str]:
        return [ln for ln in out.splitlines() if "|a| - g" in ln]

    assert figures(c.output) and figures(k.output) == figures(c.output), k.output
    assert "temperature unit not given" not in k.output  # the stated unit was taken


def test_calibrate_field_keeps_the_session_temperature_in_deg_c_from_a_kelvin_column(
    tmp_path: Path,
) -> None:
    """``imukit record`` writes the temperature in K (``# units: ... temperature=K``);
    calibrate field on that file keeps the session temperature in deg C, as its block
    says (it kept the K numbers labelled deg C: 298 "degC" for thermal-sessions)."""
    from imukit.live.samples import Block
    from imukit.live.writer import RecordingWriter

    run = sim.handheld(sim.ImuTruth.mems(seed=5), 16, seed=5)
    celsius = 20.0 + 5.0 * run.t / run.t[-1]
    path = tmp_path / "rec.csv"
    writer = RecordingWriter(path)
    writer.add(Block(run.t, run.accel, run.gyro, celsius + 273.15, 0.0))
    writer.close()
    assert "temperature=K" in path.read_text().splitlines()[0]
    out = tmp_path / "cal.json"
    r = runner.invoke(app, ["calibrate", "field", str(path), "-o", str(out)])
    assert r.exit_code == 0, r.output
    block = imukit.load_calibration(out).extra["session_temperature"]
    assert block["unit"] == "degC"
    # K -> deg C moves the numbers by the rounding of a 300 K value: 1e-13 deg C
    assert abs(block["mean"] - celsius.mean()) < 1e-9, block
    assert abs(block["min"] - celsius.min()) < 1e-9 and abs(block["max"] - celsius.max()) < 1e-9


def test_calibrate_field_does_not_judge_the_units_it_is_given(
    session, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With --accel-unit and --gyro-unit the reader neither judges those units nor says
    "unit not given ... (give --accel-unit to override)" (it did both, flags given or
    not); without them each note is said once, from one judgement each."""
    import imukit.io.field as field_reader

    csv, _ = session
    calls: list[str] = []
    for name in ("guess_accel_unit", "guess_gyro_unit"):
        real = getattr(field_reader, name)

        def counted(*args: object, _real: object = real, _name: str = name) -> object:
            calls.append(_name)
            return _real(*args)  # type: ignore[operator]

        monkeypatch.setattr(field_reader, name, counted)
    out = tmp_path / "cal.json"
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert sorted(calls) == ["guess_accel_unit", "guess_gyro_unit"]
    for q in ("accel", "gyro"):
        assert r.output.count(f"{q} unit not given") == 1, r.output
    calls.clear()
    flags = ["--accel-unit", "counts", "--gyro-unit", "counts"]
    r = runner.invoke(app, ["calibrate", "field", str(csv), "-o", str(out), *flags])
    assert r.exit_code == 0, r.output
    assert calls == [] and "accel unit not given" not in r.output
    assert "gyro unit not given" not in r.output and "time unit not given" in r.output
