"""`calibrate thermal`, `thermal-sessions` and the thermal exports under bad input.

Each rule of issue 24 for temperatures, one test each: units carried through
(counts stated, milli-degrees below absolute zero, a base in another unit,
sessions in different units, an M the fit did not determine) and no silent
wrong answer (a sensor column as the thermometer, a reference outside the fitted
range, a span the thermometer cannot resolve, sessions at one temperature).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from imukit.calibrate.least_squares import least_squares
from imukit.cli import app
from imukit.errors import BadInputError, DataError, MismatchError, NotDeterminedError
from imukit.thermal.fit import SPAN_STEPS, _span_resolved, thermal, thermometer_step
from imukit.thermal.sessions import combine_sessions
from imukit.units.registry import ZERO_CELSIUS

runner = CliRunner()


@pytest.fixture(scope="module")
def soak(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A simulated chamber cycle, -20..60 degC, 3000 samples (header temp_c)."""
    d = tmp_path_factory.mktemp("soak")
    r = runner.invoke(app, ["simulate", "thermal", "-o", str(d / "th.csv"), "--duration", "300"])
    assert r.exit_code == 0, r.output
    return d / "th.csv"


def _with_temperature(src: Path, dst: Path, name: str, values: np.ndarray) -> Path:
    """``src`` with its temperature column replaced by ``values`` under header ``name``."""
    with src.open() as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]  # no units line
    rows[0][-1] = name
    for row, v in zip(rows[1:], values, strict=True):
        row[-1] = repr(float(v))
    with dst.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return dst


def _temperature(src: Path) -> np.ndarray:
    with src.open() as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]  # no units line
    return np.array([float(r[-1]) for r in rows[1:]])


def _run(*args: str | Path) -> tuple[int, str]:
    r = runner.invoke(app, [str(a) for a in args])
    crashed = r.exception is not None and not isinstance(r.exception, SystemExit)
    assert not crashed, f"{r.exception!r}\n{r.output}"
    assert "Traceback" not in r.output
    return r.exit_code, r.output


# 1. Units carry through.


def test_a_temperature_stated_in_counts_is_not_judged_as_kelvin(soak: Path, tmp_path: Path) -> None:
    # a thermometer in counts: 64000 + 20 counts per degC (a median near 6.4e4)
    counts = 64000.0 + 20.0 * _temperature(soak)
    src = _with_temperature(soak, tmp_path / "counts.csv", "temp", counts)
    out = tmp_path / "c.json"
    code, text = _run("calibrate", "thermal", src, "-o", out, "--temperature-unit", "counts")
    assert code == 0, text
    assert "read as K" not in text, text
    assert "[rad/s/counts]" in text and "[rad/s/counts^2]" in text, text
    assert "residual RMS per axis [rad/s]" in text, text
    block = json.loads(out.read_text())["temperature"]["gyroscope"]
    assert block["temperature_unit"] == "counts"


def test_milli_degrees_below_absolute_zero_are_refused(soak: Path, tmp_path: Path) -> None:
    # milli-degrees C written as degC: -20000..60000 (cooler half below -273.15)
    milli = 1000.0 * _temperature(soak)
    assert float(np.min(milli)) < -ZERO_CELSIUS  # the case: impossible in deg C
    src = _with_temperature(soak, tmp_path / "milli.csv", "temp_c", milli)
    out = tmp_path / "m.json"
    code, text = _run("calibrate", "thermal", src, "-o", out)
    assert code == 2, text
    assert "below absolute zero" in text and "--temperature-unit counts" in text, text
    assert not out.exists()


def _gyro_unit(path: Path, unit: str, dst: Path) -> Path:
    cal = json.loads(path.read_text())
    cal["gyroscope"]["output_unit"] = unit
    dst.write_text(json.dumps(cal))
    return dst


def test_a_base_in_another_unit_than_the_data_is_refused(soak: Path, tmp_path: Path) -> None:
    made = tmp_path / "made.json"
    code, text = _run("calibrate", "thermal", soak, "-o", made)
    assert code == 0, text
    base = _gyro_unit(made, "counts", tmp_path / "base_counts.json")
    out = tmp_path / "b.json"
    code, text = _run("calibrate", "thermal", soak, "-o", out, "--base", base, "--reference", "20")
    assert code == 2, text
    assert "maps to counts" in text and "in rad/s" in text, text
    assert not out.exists()
    # the same base in the data's unit is taken
    code, text = _run("calibrate", "thermal", soak, "-o", out, "--base", made, "--reference", "20")
    assert code == 0, text


def test_a_gyro_only_thermal_export_to_kalibr_says_m_is_not_determined(
    soak: Path, tmp_path: Path
) -> None:
    made = tmp_path / "made.json"
    assert _run("calibrate", "thermal", soak, "-o", made)[0] == 0
    code, text = _run("export", made, "--to", "kalibr", "-o", tmp_path / "k.yaml")
    assert code == 0, text
    assert "M was not determined" in text and "written as the identity" in text, text


def _sessions(temps: list[float], seed: int = 0) -> list[object]:
    rng = np.random.default_rng(seed)
    cals = []
    for temp in temps:
        q = rng.normal(size=(60, 3))
        z_in = 9.81 * q / np.linalg.norm(q, axis=1)[:, None]
        z_out = z_in * (1.0 + 1e-4 * temp) + 0.01 + rng.normal(0.0, 5e-3, (60, 3))
        cals.append(least_squares(z_in, z_out))
    return cals


def test_sessions_in_different_units_are_refused() -> None:
    from dataclasses import replace

    cals = _sessions([0.0, 20.0, 40.0])
    cals[1] = replace(cals[1], output_unit="counts")  # type: ignore[type-var]
    with pytest.raises(MismatchError, match="different units"):
        combine_sessions(cals, [0.0, 20.0, 40.0])  # type: ignore[arg-type]


def test_sessions_at_one_temperature_determine_no_slope() -> None:
    one = _sessions([25.0])[0]
    with pytest.raises(NotDeterminedError, match="1 distinct temperature"):
        combine_sessions([one, one, one], [25.0, 25.0, 25.0])  # type: ignore[list-item]


def test_thermal_sessions_of_one_session_three_times_is_not_determined(tmp_path: Path) -> None:
    from imukit.calibration.file import save_calibration

    path = tmp_path / "s.json"
    save_calibration(_sessions([25.0])[0], path)  # type: ignore[arg-type]
    out = tmp_path / "ts.json"
    code, text = _run(
        "calibrate", "thermal-sessions", path, path, path, "--temperatures", "25,25,25", "-o", out
    )
    assert code == 1, text
    assert "determine no change with temperature" in text, text
    assert not out.exists()


# 2. No silent wrong answer.


def test_a_sensor_column_as_the_thermometer_is_refused(soak: Path, tmp_path: Path) -> None:
    out = tmp_path / "g.json"
    code, text = _run("calibrate", "thermal", soak, "-o", out, "--temperature-column", "gx")
    assert code == 2, text
    assert "is a gyroscope column" in text, text
    assert not out.exists()


def test_a_reference_outside_the_fitted_range_is_refused(soak: Path, tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    code, text = _run("calibrate", "thermal", soak, "-o", out, "--reference", "1000")
    assert code == 2, text
    assert "outside the fitted range [-20, 59.9" in text, text
    assert not out.exists()
    assert _run("calibrate", "thermal", soak, "-o", out, "--reference", "59")[0] == 0


def _ramp(n: int, span: float, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n samples at 10 Hz over ``span`` degC about 25 degC; gyro with slope 1e-3 rad/s/degC."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.1
    temp = 25.0 + span * np.linspace(0.0, 1.0, n)
    z = 1e-3 * (temp - 25.0)[:, None] + rng.normal(0.0, 1e-4, (n, 3))
    return t, temp, z


def test_the_span_rule_is_against_the_thermometer_step_not_the_sample_count() -> None:
    # 5 samples over 1e-6 degC: 4 steps of the readings, no slope to be had
    t, temp, z = _ramp(5, 1e-6)
    assert thermometer_step(temp) == pytest.approx(0.25e-6, rel=1e-6)
    with pytest.raises(DataError, match="times the thermometer's resolution or noise"):
        thermal(t, temp, z, kind="gyroscope", order=1)
    # 12000 samples over 2e-4 degC, read to 1.7e-8 degC: resolved; the slope is
    # determined with a std that says how well (the truth within 4 std)
    t, temp, z = _ramp(12000, 2e-4)
    assert float(np.ptp(temp)) > SPAN_STEPS * thermometer_step(temp)
    fit = thermal(t, temp, z, kind="gyroscope", order=1)
    err = (fit.change_coefficients[0] - 1e-3) / fit.change_std[0]
    assert np.all(np.abs(err) < 4.0), err
    # a quantized thermometer (1/16 degC) over 0.5 degC: 8 steps, refused
    t, temp, z = _ramp(12000, 0.5)
    q = np.round(temp * 16.0) / 16.0
    assert thermometer_step(q) == pytest.approx(1 / 16)
    with pytest.raises(DataError, match="a span of at least 10"):
        thermal(t, q, z, kind="gyroscope", order=1)


def test_the_thermometer_step_is_its_noise_when_readings_are_not_quantized() -> None:
    rng = np.random.default_rng(3)
    temp = np.linspace(20.0, 21.0, 20000) + rng.normal(0.0, 0.01, 20000)
    # robust std of the second differences / sqrt(6): the noise, within 3 %
    assert thermometer_step(temp) == pytest.approx(0.01, rel=0.03)


@given(
    n=st.integers(3, 3000),
    scale=st.sampled_from([1e-6, 1e-3, 0.1]),
    times=st.floats(0.5, 200.0),
    noisy=st.booleans(),
    quantized=st.booleans(),
    seed=st.integers(0, 2**16),
)
@settings(max_examples=300, deadline=None)
def test_the_span_rules_shortcut_only_passes_what_the_thermometer_step_passes(
    n: int, scale: float, times: float, noisy: bool, quantized: bool, seed: int
) -> None:
    # _span_resolved spares sorting and two medians; it may say "not certain"
    # but never passes a span the step itself would refuse (spans of 0.5 to 200
    # noise levels or quanta: about the rule's limit of SPAN_STEPS)
    rng = np.random.default_rng(seed)
    temp = 25.0 + times * scale * np.linspace(0.0, 1.0, n)
    if noisy:
        temp = temp + rng.normal(0.0, scale, n)
    if quantized:
        temp = np.round(temp / scale) * scale
    ptp = float(temp.max() - temp.min())
    if _span_resolved(temp, ptp):
        assert ptp >= SPAN_STEPS * thermometer_step(temp)


def test_the_span_rules_shortcut_takes_a_chamber_ramp() -> None:
    rng = np.random.default_rng(2)
    temp = np.linspace(-20.0, 60.0, 100_000) + rng.normal(0.0, 0.01, 100_000)
    assert _span_resolved(temp, float(np.ptp(temp)))


def test_a_moving_session_is_not_fitted_as_a_static_soak(tmp_path: Path) -> None:
    hh = tmp_path / "hh.csv"
    r = runner.invoke(app, ["simulate", "handheld", "-o", str(hh), "--poses", "6"])
    assert r.exit_code == 0, r.output
    with hh.open() as fh:
        rows = [row for row in csv.reader(fh) if row and not row[0].startswith("#")]
    rows[0].append("temp_c")
    for k, row in enumerate(rows[1:]):
        row.append(repr(20.0 + 30.0 * k / len(rows)))  # a ramp through the session
    moving = tmp_path / "moving.csv"
    with moving.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    out = tmp_path / "mv.json"
    code, text = _run("calibrate", "thermal", moving, "-o", out, "--kind", "both")
    assert code == 1, text
    assert "shows motion" in text and "at rest in one" in text, text
    assert not out.exists()


def test_apply_states_a_temperature_in_counts_and_reads_it_back(soak: Path, tmp_path: Path) -> None:
    from imukit import io

    counts = 64000.0 + 20.0 * _temperature(soak)
    src = _with_temperature(soak, tmp_path / "counts.csv", "temp", counts)
    model = tmp_path / "cc.json"
    code, text = _run("calibrate", "thermal", src, "-o", model, "--temperature-unit", "counts")
    assert code == 0, text
    out = tmp_path / "app.csv"
    code, text = _run("apply", model, src, "-o", out, "--no-progress")
    assert code == 0, text
    assert "read as K" not in text, text  # the models read the column in counts
    header = next(ln for ln in out.read_text().splitlines() if not ln.startswith("#"))
    assert header.endswith("temperature [counts]") and "[K]" not in header, header
    back = io.read(out)  # the reader takes what the writer wrote: counts, unchanged
    assert back.units["temperature"] == "counts"
    assert back.temperature is not None
    np.testing.assert_array_equal(back.temperature, counts)
    # a deg C model cannot take that temperature
    degc = tmp_path / "degc.json"
    assert _run("calibrate", "thermal", soak, "-o", degc)[0] == 0
    code, text = _run("apply", degc, out, "-o", tmp_path / "x.csv", "--no-progress")
    assert code == 2 and "temperature is in counts" in text, text
    assert not (tmp_path / "x.csv").exists()


def _params(path: Path) -> dict[str, float]:
    rows = [ln.split("\t") for ln in path.read_text().splitlines() if ln.startswith("1\t")]
    return {r[2]: float(r[3]) for r in rows if r[2].startswith("TC_G0_X") or "TREF" in r[2]}


def test_a_counts_model_with_its_scale_exports_as_the_degc_fit(soak: Path, tmp_path: Path) -> None:
    # counts = 64000 + 20 T, so T = 0.05 counts - 3200: the same data, the same model
    counts = 64000.0 + 20.0 * _temperature(soak)
    src = _with_temperature(soak, tmp_path / "counts.csv", "temp", counts)
    plain, scaled = tmp_path / "plain.json", tmp_path / "scaled.json"
    unit = ("--temperature-unit", "counts")
    assert _run("calibrate", "thermal", src, "-o", plain, *unit)[0] == 0
    code, text = _run(
        "calibrate", "thermal", src, "-o", scaled, *unit, "--temperature-scale", "0.05,-3200"
    )
    assert code == 0, text
    assert "fitted range [-20, 59.9" in text, text
    # without a scale the autopilot export is refused with the way out
    code, text = _run("export", plain, "--to", "px4", "-o", tmp_path / "p.params")
    assert code == 2 and "--temperature-scale A,B" in text, text
    # with it, the export equals the deg C fit's: an affine change of the variable
    # (the bands, the weights and the fit are the same; rounding only)
    degc = tmp_path / "degc.json"
    assert _run("calibrate", "thermal", soak, "-o", degc)[0] == 0
    for cal, out in ((scaled, "s.params"), (degc, "d.params")):
        code, text = _run("export", cal, "--to", "px4", "-o", tmp_path / out)
        assert code == 0, text
    got, want = _params(tmp_path / "s.params"), _params(tmp_path / "d.params")
    assert got.keys() == want.keys() and len(got) == 13
    for name, value in want.items():
        assert got[name] == pytest.approx(value, rel=1e-8, abs=1e-18), name
    # the file keeps the scale (the reader reads what the writer wrote)
    from imukit import load_calibration

    cal = load_calibration(scaled)
    assert cal.temperature is not None
    assert cal.temperature["gyroscope"].model.celsius == (0.05, -3200.0)


def test_a_temperature_scale_is_for_counts_and_must_be_possible(soak: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.json"
    code, text = _run("calibrate", "thermal", soak, "-o", out, "--temperature-scale", "1,0")
    assert code == 2 and "give --temperature-unit counts" in text, text
    counts = 64000.0 + 20.0 * _temperature(soak)
    src = _with_temperature(soak, tmp_path / "counts.csv", "temp", counts)
    unit = ("--temperature-unit", "counts")
    for bad, words in (("0,1", "A != 0"), ("1", "takes A,B"), ("1,-70000", "below absolute")):
        code, text = _run("calibrate", "thermal", src, "-o", out, *unit, "--temperature-scale", bad)
        assert code == 2 and words in text, (bad, text)
        assert not out.exists()


def test_in_celsius_is_the_same_model_in_another_variable() -> None:
    from imukit.thermal.model import ThermalModel

    rng = np.random.default_rng(5)
    bias, matrix = rng.normal(size=(4, 3)), np.eye(3) + 1e-3 * rng.normal(size=(2, 3, 3))
    a, b = -0.0625, 4100.0  # a thermometer counting down
    m = ThermalModel(
        bias, matrix, 64000.0, 63000.0, 65000.0, temperature_unit="counts", tau=30.0,
        covariance=np.diag(rng.uniform(0.5, 2.0, 12 + 18)), celsius=(a, b),
    )  # fmt: skip
    c = m.in_celsius()
    assert (c.temperature_unit, c.low, c.high) == ("degC", a * 65000.0 + b, a * 63000.0 + b)
    t = np.arange(500) * 0.5
    counts = 63500.0 + 900.0 * np.sin(t / 40.0)
    z_in = rng.normal(size=(500, 3))
    np.testing.assert_allclose(
        c.forward(z_in, a * counts + b, t).values, m.forward(z_in, counts, t).values, rtol=1e-9
    )
    # a coefficient of order k divides by A^k, its std by |A|^k
    assert m.std is not None and c.std is not None
    np.testing.assert_allclose(
        c.std[:12].reshape(4, 3), m.std[:12].reshape(4, 3) / np.abs(a) ** np.arange(4)[:, None]
    )
    with pytest.raises(BadInputError, match="--temperature-scale"):
        ThermalModel(
            bias, matrix, 64000.0, 63000.0, 65000.0, temperature_unit="counts"
        ).in_celsius()


# 3. The model family (issue 22 §2).


@pytest.mark.parametrize(
    ("model", "words"),
    [
        ("lag+wind", "--model takes auto, polynomial"),
        ("gradient+gradient", "--model takes auto, polynomial"),
        ("", "--model takes auto, polynomial"),
    ],
)
def test_an_unknown_model_is_refused_naming_the_choices(
    soak: Path, tmp_path: Path, model: str, words: str
) -> None:
    out = tmp_path / "x.json"
    code, text = _run("calibrate", "thermal", soak, "-o", out, "--model", model)
    assert code == 2 and words in text and "lag+gradient" in text, text
    assert not out.exists()


def test_a_dynamic_model_without_time_stamps_is_refused_on_apply(soak: Path) -> None:
    from imukit.sim.thermal import gradient_truth
    from imukit.thermal.apply import TemperatureRequiredError, thermal_pass

    m = gradient_truth("gyroscope")
    with pytest.raises(TemperatureRequiredError, match="time stamps"):
        thermal_pass(m, np.zeros((4, 3)), np.full(4, 20.0), None, None, None)


def test_a_file_with_malformed_dynamics_is_refused(soak: Path, tmp_path: Path) -> None:
    from imukit.calibration.file import load_calibration

    src = tmp_path / "cyc.csv"
    r = runner.invoke(
        app, ["simulate", "thermal", "-o", str(src), "--duration", "600", "--cycles", "2"]
    )
    assert r.exit_code == 0, r.output
    made = tmp_path / "d.json"
    code, text = _run("calibrate", "thermal", src, "-o", made, "--model", "rate")
    assert code == 0, text
    doc = json.loads(made.read_text())
    assert doc["temperature"]["gyroscope"]["dynamics"]["terms"] == ["rate"]
    doc["temperature"]["gyroscope"]["dynamics"]["tau_rate"] = -1.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="dynamics"):
        load_calibration(bad)
    code, text = _run("apply", bad, src, "-o", tmp_path / "out.csv")
    assert code == 2 and "tau_rate" in text, text
    # re-zeroing carries the dynamic terms (a new b_0 does not touch them)
    code, text = _run("rezero", made, src, "-o", tmp_path / "rz.json")
    assert code == 0, text
    kept = json.loads((tmp_path / "rz.json").read_text())["temperature"]["gyroscope"]
    assert kept["dynamics"] == json.loads(made.read_text())["temperature"]["gyroscope"]["dynamics"]
