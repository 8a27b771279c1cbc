"""Exit 1 or exit 2, one row each: the data cannot support the result, or the usage or
the input is wrong. Then the machinery behind it: an error names its source where the
data entered (:func:`imukit.errors.error_source`), the core's too-few-samples refusal
is a :class:`imukit.errors.DataError`, the command line shows the API's keywords as
its flags, and each shared option is declared in one place.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from imukit import _core
from imukit.cli import app
from imukit.cli.keywords import FLAGS, as_flags
from imukit.errors import BadInputError, DataError, error_source
from imukit.io import ReadError
from imukit.io.ulog_file import HEADER_BYTES, MAGIC
from support.bad_input import Row, check_row
from support.paths import ROOT

runner = CliRunner()


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A hand-held session, its calibration, a board of two IMUs and its calibration."""
    d = tmp_path_factory.mktemp("codes")
    f = {k: d / n for k, n in (("hh", "hh.csv"), ("cal", "cal.json"), ("board", "board.csv"))}
    f["board_cal"] = d / "board.json"
    for args in (
        ["simulate", "handheld", "-o", str(f["hh"]), "--poses", "14", "--initial-rest", "4"],
        ["calibrate", "field", str(f["hh"]), "-o", str(f["cal"])],
        ["simulate", "handheld", "-o", str(f["board"]), "--layout", "triads:2", "--poses", "14"],
        ["calibrate", "board", str(f["board"]), "-o", str(f["board_cal"])],
    ):
        r = runner.invoke(app, args)
        assert r.exit_code == 0, r.output
    lines = f["hh"].read_text().splitlines(keepends=True)
    (d / "short.csv").write_text("".join(lines[:8]))  # the units line, the header, 6 rows
    f["short"] = d / "short.csv"
    return f


def _damaged_ulog(work: Path) -> Path:
    """A ULog header (magic, version 1, start time), then bytes no ULog writer writes."""
    bad = work / "damaged.ulg"
    header = MAGIC + b"\x01" + (1_000_000).to_bytes(8, "little")
    assert len(header) == HEADER_BYTES
    bad.write_bytes(header + b"\xff" * 4000)
    return bad


ROWS: dict[str, tuple[Row, int, str]] = {
    # 1: the data cannot support the result
    "calibrate-field-on-6-samples": (
        lambda f, w: ["calibrate", "field", str(f["short"]), "-o", str(w / "c.json")],
        1,
        "the recording has 6 samples; static detection needs at least 10",
    ),
    "validate-on-6-samples": (
        lambda f, w: ["validate", str(f["cal"]), str(f["short"])],
        1,
        "static detection needs at least 10",
    ),
    "rezero-on-6-samples-names-the-rest": (
        lambda f, w: ["rezero", str(f["cal"]), str(f["short"]), "-o", str(w / "z.json")],
        1,
        "short.csv: the recording has 6 samples",
    ),
    "allan-on-6-samples": (
        lambda f, w: ["allan", str(f["short"]), "-o", str(w / "n.json")],
        1,
        "the fit needs at least 5",
    ),
    "plan-fdi-without-parity-space": (
        lambda f, w: ["plan", "--layout", "orthogonal", "--fdi"],
        1,
        "--fdi: a cluster of 3 sensors has no parity space",
    ),
    "monitor-a-single-imu": (
        lambda f, w: ["monitor", str(f["cal"]), str(f["hh"]), "-o", str(w / "m.json")],
        1,
        "nothing to watch",
    ),
    # 2: bad usage or unreadable input
    "imus-on-a-csv": (
        lambda f, w: [
            "monitor",
            str(f["board_cal"]),
            str(f["board"]),
            "--imus",
            "-o",
            str(w / "m.json"),
        ],
        2,
        "is not a PX4 ULog: --imus reads the IMU instances of a ULog. Give a CSV cluster "
        "without --imus",
    ),
    "calibrate-board-imus-on-a-csv": (
        lambda f, w: ["calibrate", "board", str(f["board"]), "--imus", "-o", str(w / "b.json")],
        2,
        "Give a CSV cluster without --imus",
    ),
    "ulog-header-then-garbage": (
        lambda f, w: ["allan", str(_damaged_ulog(w)), "-o", str(w / "n.json")],
        2,
        f"damaged.ulg (byte offset {HEADER_BYTES}): a damaged ULog",
    ),
    "simulate-unknown-layout": (
        lambda f, w: ["simulate", "handheld", "-o", str(w / "s.csv"), "--layout", "cube"],
        2,
        "--layout: unknown layout 'cube'",
    ),
    "simulate-bad-fault": (
        lambda f, w: ["simulate", "handheld", "-o", str(w / "s.csv"), "--fault", "x"],
        2,
        "--fault: a fault is SENSOR:TYPE:TIME:SIZE",
    ),
    "validate-from-fraction-out-of-range-names-the-flag": (
        lambda f, w: ["validate", str(f["cal"]), str(f["hh"]), "--from-fraction", "1.5"],
        2,
        "--from-fraction must be in [0, 1); got 1.5",
    ),
    "validate-a-missing-recording-says-why-not-errno": (
        lambda f, w: ["validate", str(f["cal"]), str(w / "missing.csv")],
        2,
        "missing.csv: No such file or directory",
    ),
    "simulate-thermal-of-less-than-two-samples": (
        lambda f, w: [
            "simulate",
            "thermal",
            "-o",
            str(w / "s.csv"),
            "--duration",
            "1",
            "--rate",
            "0.5",
        ],
        2,
        "gives 0 sample(s): a temperature profile needs two or more",
    ),
    "simulate-a-rest-of-no-sample-names-its-flag": (
        lambda f, w: ["simulate", "handheld", "-o", str(w / "s.csv"), "--rate", "0.1"],
        2,
        "--rest 3 s gives no sample at 0.1 Hz",
    ),
    "simulate-tremor-below-zero-in-its-unit": (
        lambda f, w: ["simulate", "handheld", "-o", str(w / "s.csv"), "--tremor", "-1"],
        2,
        "--tremor must be >= 0 mrad/s; got -1",
    ),
    "rates-not-numbers": (
        lambda f, w: ["simulate", "rate-table", "-o", str(w / "s.csv"), "--rates", "fast"],
        2,
        "--rates must be comma-separated numbers in deg/s",
    ),
}


@pytest.mark.parametrize("name", list(ROWS))
def test_the_exit_code_says_whose_fault_it_is(
    name: str, made: dict[str, Path], tmp_path: Path
) -> None:
    check_row(*ROWS[name], made, tmp_path, never=("Traceback", "Errno"))


def test_the_cores_too_few_samples_is_a_data_error() -> None:
    t = np.arange(6) * 0.01
    a = np.tile([0.0, 0.0, 9.81], (6, 1))
    with pytest.raises(DataError, match="6 samples; static detection needs at least 10"):
        _core.static_intervals(t, a, None, np.ones(6, dtype=bool), _core.StaticOptions())


def test_an_error_names_its_source_once() -> None:
    with pytest.raises(BadInputError) as info, error_source("outer.json"):
        with error_source("inner.json"):
            raise BadInputError("'M' must be finite")
    assert str(info.value) == "inner.json: 'M' must be finite"  # the first source stays
    assert info.value.source == "inner.json"
    read = ReadError("rec.csv", "holds no samples", line=3)
    assert read.source == "rec.csv" and str(read) == "rec.csv, line 3: holds no samples"
    with pytest.raises(BadInputError) as none:
        with error_source(None):
            raise BadInputError("no source")
    assert str(none.value) == "no source" and none.value.source is None


def test_a_calibration_file_names_itself_in_any_refusal(
    made: dict[str, Path], tmp_path: Path
) -> None:
    text = made["cal"].read_text()
    bad = tmp_path / "bad.json"
    bad.write_text(text.replace('"M": [', '"M": ["x", ', 1))
    r = runner.invoke(app, ["budget", str(bad)])
    assert r.exit_code == 2 and str(bad) in r.output, r.output
    assert r.output.count(str(bad)) == 1, r.output


def test_api_messages_give_keywords_and_the_cli_shows_flags() -> None:
    assert as_flags("give accel_unit= to override") == "give --accel-unit to override"
    assert as_flags("pass uneven='resample'") == "pass --uneven resample"
    assert as_flags("threshold_factor=30 (require_initial_rest=False)") == (
        "--threshold-factor 30 (--no-initial-rest)"
    )
    assert as_flags("give the magnetometer unit (uT)") == "give --mag-unit (uT)"
    assert as_flags("pass degrees=True, or t=") == "pass degrees=True, or t="
    for keyword, flag in FLAGS.items():
        assert flag == "--" + keyword.replace("_", "-")


_MIXED = re.compile(r"[a-z_]+= ?/ ?--|--[a-z-]+; [a-z_]+= in Python|[a-z_]+=\S* \(--")


def test_no_message_gives_both_a_keyword_and_a_flag() -> None:
    """A message is written once, for the API; the command line rewrites it."""
    found = []
    for path in (ROOT / "python" / "imukit").rglob("*.py"):
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if _MIXED.search(line):
                found.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert found == []


@pytest.mark.parametrize(
    "flag", ["--g", "--latitude", "--height", "--rate", "--imus", "--accel-unit", "--gyro-unit"]
)
def test_a_shared_option_is_declared_once(flag: str) -> None:
    cli = ROOT / "python" / "imukit" / "cli"
    pattern = re.compile(r'typer\.Option\(\s*"' + re.escape(flag) + r'"')
    where = [
        p.name
        for p in sorted(cli.glob("*.py"))
        for _ in pattern.finditer(p.read_text(encoding="utf-8"))
    ]
    assert len(where) == 1, where


def _rate_help(words: tuple[str, ...]) -> str:
    import typer.main

    cmd = typer.main.get_command(app)
    for w in words:
        cmd = cmd.commands[w]  # type: ignore[attr-defined]
    (opt,) = [p for p in cmd.params if "--rate" in p.opts]
    return str(opt.help)


_READS = [("allan",), ("apply",), ("calibrate", "field"), ("validate",), ("rezero",)]
_MAKES = [("simulate", "thermal"), ("simulate", "handheld"), ("simulate", "device"), ("record",)]


@pytest.mark.parametrize("words", _READS + _MAKES, ids=" ".join)
def test_the_one_rate_option_says_what_the_rate_is_to_each_command(
    words: tuple[str, ...],
) -> None:
    """One declaration of ``--rate`` (above), its help in the command's context: a
    rate that replaces a recording's time column, or the rate of the samples made.
    """
    text = _rate_help(words)
    assert ("replaces the time column" in text) == (words in _READS), text
    assert ("to generate" in text) == (words in _MAKES), text


def test_no_flag_name_carries_its_unit() -> None:
    """``--rest`` [s], not ``--rest-s``: the unit is in the help, the value in SI."""
    cli = ROOT / "python" / "imukit" / "cli"
    names = re.compile(r'"(--[a-z][a-z-]*-(?:s|ms|hz|deg|deg-s|m|rad|rad-s))"')
    found = [m for p in cli.glob("*.py") for m in names.findall(p.read_text(encoding="utf-8"))]
    assert found == []


def test_budget_takes_the_default_latitude_from_one_place(made: dict[str, Path]) -> None:
    from imukit.earth import DEFAULT_LATITUDE

    plain = runner.invoke(app, ["budget", str(made["cal"]), "--duration", "10"])
    given = runner.invoke(
        app, ["budget", str(made["cal"]), "--duration", "10", "--latitude", f"{DEFAULT_LATITUDE}"]
    )
    assert plain.exit_code == 0 and given.exit_code == 0, plain.output + given.output
    assert plain.output == given.output
    help_text = " ".join(runner.invoke(app, ["budget", "--help"]).output.split())
    assert f"default: {DEFAULT_LATITUDE:g} where a command needs a latitude" in help_text


def test_a_gyro_only_thermal_export_says_what_is_true(tmp_path: Path) -> None:
    th, cal, out = tmp_path / "th.csv", tmp_path / "thg.json", tmp_path / "thg.params"
    for args in (
        ["simulate", "thermal", "-o", str(th), "--duration", "300"],
        ["calibrate", "thermal", str(th), "--kind", "gyroscope", "-o", str(cal)],
    ):
        r = runner.invoke(app, args)
        assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["export", str(cal), "--to", "px4", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "error up to 0 " not in r.output  # M_0 = I: nothing dropped, nothing said
    assert "no accelerometer calibration: nothing is exported for the accelerometer" in (
        " ".join(r.output.split())
    )
