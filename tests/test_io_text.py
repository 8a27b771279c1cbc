"""The core's delimited text: floats spelt as Python's repr and read back bit for bit,
``%.Ng`` digits, and the reader's rules across chunk boundaries."""

from __future__ import annotations

import contextlib
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import imukit.io as io
from imukit._core import TextError, TextLayout, format_text, parse_text

FLOATS = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=2000, deadline=None)
@given(x=FLOATS)
def test_shortest_text_is_python_repr_and_reads_back(x: float) -> None:
    text = format_text([np.array([x])]).tobytes().decode()
    assert text == repr(x) + "\n"  # an independent reference: CPython's shortest repr
    back = parse_text(text.encode(), TextLayout(["float"], ["x"], ","), 1, 10, True)
    assert back.floats[0, 0] == x and math.copysign(1, back.floats[0, 0]) == math.copysign(1, x)


@settings(max_examples=1000, deadline=None)
@given(x=FLOATS, digits=st.integers(1, 16))
def test_significant_digits_are_c_g_format(x: float, digits: int) -> None:
    text = format_text([np.array([x])], precision=digits).tobytes().decode()
    assert text == f"%.{digits}g\n" % x


@settings(max_examples=500, deadline=None)
@given(
    values=st.lists(st.tuples(st.integers(-(2**63), 2**63 - 1), FLOATS), min_size=1, max_size=30),
    cut=st.integers(0, 2000),
)
def test_rows_split_anywhere_read_as_written(values: list[tuple[int, float]], cut: int) -> None:
    ints = np.array([v[0] for v in values], dtype=np.int64)
    floats = np.array([v[1] for v in values])
    data = format_text([ints, floats], ";").tobytes()
    layout = TextLayout(["int", "float"], ["t", "x"], ";")
    cut = min(cut, len(data))
    a = parse_text(data[:cut], layout, 1, 10**6, False)
    b = parse_text(data[a.consumed :], layout, 1 + a.lines, 10**6, True)
    np.testing.assert_array_equal(np.concatenate([a.ints[:, 0], b.ints[:, 0]]), ints)
    np.testing.assert_array_equal(np.concatenate([a.floats[:, 0], b.floats[:, 0]]), floats)


def test_parse_errors_name_line_and_column() -> None:
    layout = TextLayout(["int", "float", "text", "skip"], ["t", "ax", "label", "_"], ",")
    with pytest.raises(TextError) as e:
        parse_text(b"1,2,a,x\n2,oops,b,y\n", layout, 5, 10, True)
    assert e.value.args == ("column 'ax': 'oops' is not a number", 6, None)
    with pytest.raises(ValueError, match="float, int, text or skip"):
        TextLayout(["number"], ["x"])
    with pytest.raises(ValueError, match="one ASCII character"):
        TextLayout(["float"], ["x"], "::")


def _session(path: Path, t: list[float], extra: str = "") -> Path:
    rows = [f"{v!r},0,0,9.81{extra}" for v in t]
    path.write_text("t,ax,ay,az\n" + "\n".join(rows) + "\n")
    return path


def test_backwards_time_across_a_chunk_boundary_is_refused(tmp_path: Path) -> None:
    t = [k / 100 for k in range(10)]
    t[5] = 0.01  # the first sample of the second chunk of 5 goes back in time
    p = _session(tmp_path / "b.csv", t)
    with pytest.raises(io.ReadError, match=r"time runs backwards at sample 6 \(t = 0.04 s, then"):
        list(io.iter_chunks(p, chunk_rows=5))
    with pytest.raises(io.ReadError, match="time runs backwards at sample 6"):
        list(io.iter_chunks(p, chunk_rows=3))  # inside a chunk: the same answer
    ok = _session(tmp_path / "ok.csv", [k / 100 for k in range(10)])
    assert sum(len(c) for c in io.iter_chunks(ok, chunk_rows=5)) == 10


def test_a_long_row_in_a_later_chunk_is_refused_with_its_line(tmp_path: Path) -> None:
    p = _session(tmp_path / "long.csv", [k / 100 for k in range(50)])
    lines = p.read_text().splitlines()
    lines[40] += ",7"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(io.ReadError, match=r"line 41: expected 4 fields \(as in the header\)"):
        list(io.iter_chunks(p, chunk_rows=7))


def test_non_numeric_extra_columns_are_carried_as_text(tmp_path: Path) -> None:
    # the one rule of iter_csv: an extra column whose first value is text is a text column,
    # read as str and written back as it is; a numeric extra column stays float64
    p = tmp_path / "x.csv"
    p.write_text("t,ax,ay,az,label,n\n" + "".join(f"{k / 10},0,0,9.8,s{k},{k}\n" for k in range(9)))
    r = io.read(p, accel_unit="m/s^2")
    assert list(r.extra["label"]) == [f"s{k}" for k in range(9)]
    assert r.extra["n"].dtype == np.float64
    out = tmp_path / "y.csv"
    io.write_csv(out, r)
    back = io.read(out)
    assert list(back.extra["label"]) == list(r.extra["label"])
    np.testing.assert_array_equal(back.extra["n"], r.extra["n"])


def test_writer_refuses_text_that_would_shift_fields(tmp_path: Path) -> None:
    r = io.Recording(
        t=np.arange(2.0), accel=np.zeros((2, 3)), extra={"label": np.array(["a,b", "c"])}
    )
    with pytest.raises(ValueError, match="holds the delimiter"):
        io.write_csv(tmp_path / "z.csv", r)
    assert not (tmp_path / "z.csv").exists()


def test_crlf_and_a_byte_order_mark_before_headerless_rows(tmp_path: Path) -> None:
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbf0,0,0,9.8,0,0,0\r\n0.01,0,0,9.8,0,0,0\r\n0.02,0,0,9.8,0,0,0")
    r = io.read(p, accel_unit="m/s^2", gyro_unit="rad/s")
    assert r.t is not None
    np.testing.assert_array_equal(r.t, [0.0, 0.01, 0.02])


def test_rows_written_in_chunks_on_the_worker_are_all_there_in_order(tmp_path: Path) -> None:
    """The writer thread changes when bytes reach the file, never which or in what order."""
    from imukit.io.csv.write import CsvWriter

    rng = np.random.default_rng(5)
    chunks = [
        io.Recording(t=np.arange(k, k + 500) / 100.0, accel=rng.normal(size=(500, 3)))
        for k in range(0, 5000, 500)
    ]
    out = tmp_path / "chunks.csv"
    with out.open("w", encoding="utf-8") as f, CsvWriter(f) as w:
        for c in chunks:
            w.write(c)
    back = io.read(out, accel_unit="m/s^2")
    np.testing.assert_array_equal(back.accel, np.vstack([c.accel for c in chunks]))
    assert w.rows == 5000


def test_a_failed_write_on_the_worker_is_raised_to_the_caller() -> None:
    """A full disk (``/dev/full``) is an OSError at the writer's close, not lost rows."""
    from imukit.io.csv.write import CsvWriter

    full = Path("/dev/full")
    if not full.exists():
        pytest.skip("no /dev/full on this system")
    r = io.Recording(t=np.arange(20000) / 100.0, accel=np.zeros((20000, 3)))
    f = full.open("w", encoding="utf-8")
    w = CsvWriter(f)
    with pytest.raises(OSError):
        w.write(r)
        w.close()
    w.close()  # idempotent after the error
    with contextlib.suppress(OSError):  # the text layer's own buffer fails alike
        f.close()
