"""Atomic outputs: temporary names within 255 bytes, stale ones removed, SIGTERM/SIGHUP cleanup."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from imukit.cli import app
from imukit.io.atomic import NAME_MAX, atomic_text, remove_stale, temporary_name

runner = CliRunner()


@pytest.mark.parametrize("length", [1, 100, 249, 255])
def test_temporary_names_stay_within_the_limit(tmp_path: Path, length: int) -> None:
    target = tmp_path / ("é" * (length // 2) + "x" * (length % 2))
    assert len(os.fsencode(target.name)) <= NAME_MAX
    tmp = temporary_name(target)
    assert len(os.fsencode(tmp.name)) <= NAME_MAX and tmp.parent == tmp_path
    with atomic_text(target) as f:
        f.write("whole\n")
    assert target.read_text() == "whole\n"
    assert os.listdir(tmp_path) == [target.name]


def test_two_long_names_sharing_a_prefix_get_different_temporaries(tmp_path: Path) -> None:
    a, b = tmp_path / ("a" * 250 + "1"), tmp_path / ("a" * 250 + "2")
    assert temporary_name(a).name.split(".")[1] != temporary_name(b).name.split(".")[1]


def test_the_next_write_removes_temporaries_of_dead_processes(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = temporary_name(target).name.replace(f".{os.getpid()}-", f".{dead.pid}-")
    (tmp_path / stale).write_text("half")
    live = tmp_path / temporary_name(target).name.replace(f".{os.getpid()}-", f".{os.getppid()}-")
    live.write_text("someone else's write in progress")
    with atomic_text(target) as f:
        f.write("x")
    assert sorted(os.listdir(tmp_path)) == sorted(["out.csv", live.name])
    assert remove_stale(target) == []


def test_an_output_name_of_249_characters_is_written(tmp_path: Path) -> None:
    out = tmp_path / ("o" * 245 + ".csv")
    r = runner.invoke(
        app, ["simulate", "tumble", "-o", str(out), "--truth", str(tmp_path / "t.json")]
    )
    assert r.exit_code == 0, r.output
    assert out.is_file()


def test_plots_are_created_like_other_outputs(tmp_path: Path) -> None:
    from imukit.io.atomic import save_figure

    matplotlib = pytest.importorskip("matplotlib.figure")
    fig = matplotlib.Figure()
    fig.add_subplot().plot([0, 1])
    save_figure(fig, tmp_path / "p.png")
    with atomic_text(tmp_path / "t.txt") as f:
        f.write("x")
    mode = (tmp_path / "p.png").stat().st_mode & 0o777
    assert mode == (tmp_path / "t.txt").stat().st_mode & 0o777
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_apply_killed_by_sigterm_or_sighup_leaves_nothing(tmp_path: Path, sig: int) -> None:
    raw, cal, pairs = tmp_path / "raw.csv", tmp_path / "cal.json", tmp_path / "pairs.csv"
    for args in (
        [
            "simulate",
            "tumble",
            "-o",
            str(raw),
            "--positions",
            "6",
            "--duration",
            "5",
            "--pairs",
            str(pairs),
        ],
        ["calibrate", "pairs", str(pairs), "-o", str(cal)],
    ):
        r = runner.invoke(app, args)
        assert r.exit_code == 0, r.output
    lines = raw.read_text().splitlines(keepends=True)
    head = next(i for i, ln in enumerate(lines) if ln[:1].isdigit())
    big = tmp_path / "big.csv"
    # 300k rows, the time running on across the copies (a time that runs back ends the
    # run with exit 2 after a few chunks, which a fast writer finishes before the signal)
    stamps = [ln.split(",", 1) for ln in lines[head:]]
    t0 = [float(t) for t, _ in stamps]
    span = t0[-1] - t0[0] + (t0[1] - t0[0])
    rows = "".join(
        f"{t + k * span!r},{rest}"
        for k in range(100)
        for t, (_, rest) in zip(t0, stamps, strict=True)
    )
    big.write_text("".join(lines[:head]) + rows)
    out = tmp_path / "out.csv"
    code = "import sys; from imukit.cli import main; sys.argv[0] = 'imukit'; main()"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            code,
            "apply",
            str(cal),
            str(big),
            "-o",
            str(out),
            "--chunk-rows",
            "500",
            "--no-progress",
            "--kind",
            "accelerometer",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        # a run under nohup ignores SIGHUP, and so would the child (imukit respects that):
        # the child gets the default disposition a terminal session gives it
        preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60

    def writing() -> bool:  # the temporary holds rows (not the output check's empty probe)
        tmps = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
        try:
            return any(p.stat().st_size > 0 for p in tmps)
        except FileNotFoundError:
            return False

    while not writing():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.005)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert not out.exists()
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
    assert b"Traceback" not in err


def test_a_fifo_or_device_output_is_written_to_not_replaced(tmp_path: Path) -> None:
    """`-o /dev/null` renamed a temporary file over /dev/null, replacing the device with
    a regular file (as root). A FIFO stands in for the device here: the output is written
    into it, and it is still a FIFO afterwards."""
    import os
    import stat
    import threading

    from imukit.io.atomic import atomic_text

    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    with atomic_text(fifo) as f:
        f.write("calibrated\n")
    reader.join(timeout=10)
    assert got == [b"calibrated\n"]
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.fifo"]
